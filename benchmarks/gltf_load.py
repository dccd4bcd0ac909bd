"""Seconds `wgpu_il.load_scene(path)` takes for big glTF scenes, on the CPU alone.

    python benchmarks/gltf_load.py [--shapes chain,flat,prims,tree] [--runs 3] [--tree PATH]
        [--profile SHAPE] [--top 30] [--json OUT]

Each shape is generated deterministically into a temporary folder (a .gltf beside one .bin):

- chain: a 50,000-node chain of empty nodes, one mesh at the end: the hostile fuzzer's deep
  chain (tests/hostile/FUZZ.md), a 1 MB glTF;
- flat: 20,000 root nodes, each its own TRS, instancing 100 meshes (a box each): a city block;
- prims: 2,000 meshes of 4 primitives each (their own accessors), 500 materials, a node each:
  a CAD export;
- tree: a tree of 3 children a node, 9 levels deep (9,841 nodes), the leaves instancing 20
  meshes, translation and rotation animations on 1,000 nodes.

Printed per shape: the file's size, the scene's nodes and meshes, and the median wall and
CPU (process) seconds of `load_scene` in this process, then every run's wall seconds (the
first, cold, run is listed but left out of the medians when there are 3 or more). On a shared
machine the CPU seconds are the steadier figure: wall time counts the other jobs' turns.

Loading opens no GPU: `load_scene` imports the wgpu package (lights/kinds.py reaches
gpu/uniforms.py for the uniform layouts) but requests no adapter or device, which the run
checks (`wgpu.gpu.request_adapter_sync` made to fail).

wgpu_il is imported from this checkout; `--tree PATH` imports it from another source tree
(`git archive REV wgpu_il wgsl | tar -x -C PATH`) to time a revision before a change: run
before and after alternately (A B A B) on a shared machine. `--profile SHAPE`: cProfile of
one load of that shape, the top entries by cumulative and by own time.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import pstats
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

SHAPES = ("chain", "flat", "prims", "tree")


class Builder:
    """A glTF document and its one binary buffer, built accessor by accessor."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}],
                    "nodes": [], "meshes": [], "materials": [], "accessors": [],
                    "bufferViews": [], "buffers": []}

    def accessor(self, fmt: str, values: list, ctype: int, atype: str, count: int,
                 minmax: bool = False) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        data = struct.pack(f"<{len(values)}{fmt}", *values)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob),
                                        "byteLength": len(data)})
        self.blob += data
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": ctype,
               "count": count, "type": atype}
        if minmax:
            n = len(values) // count
            acc["min"] = [min(values[i::n]) for i in range(n)]
            acc["max"] = [max(values[i::n]) for i in range(n)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def box_primitive(self, size: float, offset: float, material: int | None) -> dict:
        """An axis-aligned box (8 corners, 12 triangles) with its own accessors."""
        s, o = size, offset
        corners = [(x, y, z) for x in (o - s, o + s) for y in (-s, s) for z in (-s, s)]
        positions = [c for p in corners for c in p]
        normals = []
        for x, y, z in corners:
            n = math.sqrt(x * x + y * y + z * z) or 1.0
            normals += [x / n, y / n, z / n]
        faces = [0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1,
                 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7, 1, 7, 3]
        prim = {"attributes": {
            "POSITION": self.accessor("f", positions, 5126, "VEC3", 8, minmax=True),
            "NORMAL": self.accessor("f", normals, 5126, "VEC3", 8)},
            "indices": self.accessor("H", faces, 5123, "SCALAR", 36)}
        if material is not None:
            prim["material"] = material
        return prim

    def write(self, folder: Path, name: str) -> Path:
        self.doc["buffers"] = [{"uri": f"{name}.bin", "byteLength": len(self.blob)}]
        (folder / f"{name}.bin").write_bytes(bytes(self.blob))
        path = folder / f"{name}.gltf"
        path.write_text(json.dumps(self.doc, separators=(",", ":")))
        return path


def _rotation_z(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


def chain(folder: Path, depth: int = 50_000) -> Path:
    b = Builder()
    b.doc["meshes"].append({"primitives": [b.box_primitive(0.1, 0.0, None)]})
    # as the hostile fuzzer's deep chain (tests/hostile/fuzz.py m_deep_chain): empty nodes
    b.doc["nodes"] = [{"children": [k + 1]} for k in range(depth - 1)] + [{"mesh": 0}]
    b.doc["scenes"][0]["nodes"] = [0]
    return b.write(folder, "chain")


def flat(folder: Path, count: int = 20_000, meshes: int = 100) -> Path:
    b = Builder()
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [k / 10, 0.5, 0.5, 1]}}
                          for k in range(10)]
    for m in range(meshes):
        b.doc["meshes"].append({"name": f"kind{m}",
                                "primitives": [b.box_primitive(0.2 + m * 0.01, 0.0, m % 10)]})
    for k in range(count):
        b.doc["nodes"].append({"mesh": k % meshes, "name": f"building{k}",
                               "translation": [float(k % 141), 0.0, float(k // 141)],
                               "rotation": _rotation_z(0.01 * (k % 13)),
                               "scale": [1.0, 1.0 + (k % 5) * 0.25, 1.0]})
    b.doc["scenes"][0]["nodes"] = list(range(count))
    return b.write(folder, "flat")


def prims(folder: Path, meshes: int = 2_000, per_mesh: int = 4, materials: int = 500) -> Path:
    b = Builder()
    b.doc["materials"] = [{"name": f"m{k}", "doubleSided": k % 2 == 0,
                           "pbrMetallicRoughness": {"baseColorFactor": [
                               (k % 7) / 7, (k % 11) / 11, (k % 13) / 13, 1.0]}}
                          for k in range(materials)]
    for m in range(meshes):
        b.doc["meshes"].append({"name": f"part{m}", "primitives": [
            b.box_primitive(0.1, p * 0.3, (m * per_mesh + p) % materials)
            for p in range(per_mesh)]})
        b.doc["nodes"].append({"mesh": m, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0,
                                                     float(m % 50), float(m // 50), 0.0, 1]})
    b.doc["scenes"][0]["nodes"] = list(range(meshes))
    return b.write(folder, "prims")


def tree(folder: Path, fanout: int = 3, levels: int = 9, meshes: int = 20,
         animated: int = 1_000) -> Path:
    b = Builder()
    for m in range(meshes):
        b.doc["meshes"].append({"primitives": [b.box_primitive(0.05 + 0.002 * m, 0.0, None)]})
    nodes = b.doc["nodes"]
    level = [0]
    nodes.append({"name": "root"})
    for depth in range(1, levels):
        below = []
        for parent in level:
            kids = list(range(len(nodes), len(nodes) + fanout))
            nodes[parent]["children"] = kids
            for j, _ in enumerate(kids):
                nodes.append({"translation": [0.5 ** depth * (j - 1), -0.3, 0.0],
                              "rotation": _rotation_z(0.2 * (j - 1)),
                              "scale": [0.9, 0.9, 0.9]})
            below += kids
        level = below
    for k, leaf in enumerate(level):
        nodes[leaf]["mesh"] = k % meshes
    times = b.accessor("f", [0.0, 0.5, 1.0, 1.5], 5126, "SCALAR", 4, minmax=True)
    channels, samplers = [], []
    step = max(1, len(nodes) // animated)
    for k, node in enumerate(range(1, len(nodes), step)):
        if k == animated:
            break
        a = 0.1 * (k % 9)
        moves = b.accessor("f", [0, 0, 0, a, 0, 0, 0, a, 0, 0, 0, 0], 5126, "VEC3", 4)
        turns = b.accessor("f", [c for t in range(4) for c in _rotation_z(a * t)], 5126,
                           "VEC4", 4)
        for path, output in (("translation", moves), ("rotation", turns)):
            channels.append({"sampler": len(samplers), "target": {"node": node, "path": path}})
            samplers.append({"input": times, "output": output, "interpolation": "LINEAR"})
    b.doc["animations"] = [{"name": "sway", "channels": channels, "samplers": samplers}]
    b.doc["scenes"][0]["nodes"] = [0]
    return b.write(folder, "tree")


GENERATORS = {"chain": chain, "flat": flat, "prims": prims, "tree": tree}


def _no_gpu():
    """Make any adapter request fail: loading a scene must not open the GPU."""
    import wgpu

    def refuse(*_a, **_k):
        raise AssertionError("load_scene requested a GPU adapter")

    wgpu.gpu.request_adapter_sync = refuse
    wgpu.gpu.request_adapter_async = refuse


def _revision(tree_path: str | None) -> str:
    if tree_path:
        return f"tree {tree_path}"
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=Path(__file__).parent, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "wgpu_il"],
                               capture_output=True, text=True, cwd=Path(__file__).parent).stdout
        return out + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--tree", default=None)
    ap.add_argument("--profile", default=None, choices=SHAPES)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    # the tree given, else this checkout's (not an installed copy's: the venv's editable
    # install may point at another worktree)
    sys.path.insert(0, a.tree or str(Path(__file__).resolve().parents[1]))
    import wgpu_il

    _no_gpu()
    print(f"wgpu_il from {Path(wgpu_il.__file__).parent} ({_revision(a.tree)})")
    shapes = [s for s in a.shapes.split(",") if s]
    results = {}
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        for shape in shapes:
            path = GENERATORS[shape](folder)
            size = path.stat().st_size + (folder / f"{shape}.bin").stat().st_size
            times, cpu = [], []
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the files' own warnings are not the point
                for _ in range(a.runs):
                    start, start_cpu = time.perf_counter(), time.process_time()
                    scene = wgpu_il.load_scene(path)
                    times.append(time.perf_counter() - start)
                    cpu.append(time.process_time() - start_cpu)
                    del scene
                scene = wgpu_il.load_scene(path)
            median = statistics.median(times[1:] if len(times) >= 3 else times)
            median_cpu = statistics.median(cpu[1:] if len(cpu) >= 3 else cpu)
            results[shape] = {"bytes": size, "meshes": len(scene.meshes),
                              "nodes": len(scene.nodes), "median_s": median, "runs_s": times,
                              "median_cpu_s": median_cpu, "cpu_s": cpu}
            print(f"{shape:6s} {size / 1e6:6.2f} MB {len(scene.nodes):6d} nodes "
                  f"{len(scene.meshes):6d} meshes  median {median:7.3f} s wall "
                  f"{median_cpu:7.3f} s CPU  runs " + " ".join(f"{t:.3f}" for t in times),
                  flush=True)
            del scene
        if a.profile:
            path = folder / f"{a.profile}.gltf"
            if not path.exists():
                path = GENERATORS[a.profile](folder)
            prof = cProfile.Profile()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prof.enable()
                wgpu_il.load_scene(path)
                prof.disable()
            for key in ("cumulative", "tottime"):
                out = io.StringIO()
                pstats.Stats(prof, stream=out).sort_stats(key).print_stats(a.top)
                print(out.getvalue())
    if a.json:
        Path(a.json).write_text(json.dumps({"revision": _revision(a.tree), "results": results},
                                           indent=1))


if __name__ == "__main__":
    main()
