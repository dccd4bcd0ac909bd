"""Seeded mutation fuzzing of the scene loaders and of `wgpu-il render`'s options.

    python -m hostile.fuzz [--seed S] [--count N] [--batches B] [--out results.json]   (from tests/)

Inputs: the built-in scenes exported as .gltf and .glb (cornell, cornell_lamp, occluder), a
Draco-compressed GLB of the Cornell box when DracoPy is installed, and the OBJ box of
cases.py. Each case takes one of them and applies a few random mutations: JSON values swapped
for other types or extreme numbers (huge counts, negative offsets, NaN, ±inf, 1e39), NaN/inf
written into accessor data and node transforms, cycles and deep chains in the node graph,
byte flips, insertions and truncations of the serialised file; OBJ lines likewise. Then
every `render` option is given out-of-range and odd values (option_fuzz_cases).

The cases run through the CLI's main() in driver subprocesses (hostile/driver.py: one wgpu
start per batch, an address-space limit, a time limit per case) and are judged by
hostile/check.py: one error line and exit 1, or exit 0 with a finite output (renders go to
.npy, so a NaN pixel is seen); a traceback, a raw warning, another exit status or a hang is a
defect. A handful of file-system oddities (an empty file, a folder named like a scene, a file
without read permission, a non-UTF-8 file name) run as real `python -m wgpu_il` processes,
since a file name that cannot be encoded only fails when printed to a real stderr.

`python -m hostile.fuzz` prints and writes every defect found (and every case's outcome) to
--out; tests/hostile/FUZZ.md records the runs and what they found. tests/test_hostile.py runs
48 seeded cases of it.
"""

from __future__ import annotations

import argparse
import base64
import copy
import json
import math
import os
import random
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

from hostile.cases import _OBJ_BOX, _OBJ_OPTS, Case, _glb, _png_header_only, base_doc

#: address space of a driver batch (test_hostile.BATCH_ADDRESS_SPACE's reason)
ADDRESS_SPACE = 6 << 30
TINY = ["--width", "16", "--height", "12", "--rsm-size", "32", "--kernel", "3"]
#: values a mutated JSON field takes: other types, and numbers at and past every limit
ODD_VALUES = [None, True, False, "x", "", [], {}, [[1]], {"a": 1}, -1, 0, 1, 2, 3, 7, 2**31,
              2**32 + 1, 2**63, 10**30, -(10**30), -0.0, 0.5, 1e-320, 1e39, -1e39, 1e308,
              math.inf, -math.inf, math.nan, "NaN", [math.nan] * 4, [0] * 16, [1e39] * 3,
              "x" * 300 + ".bin", "a\u0000b", ".", "sub/"]
EXTREME_NUMBERS = [math.nan, math.inf, -math.inf, 1e39, -1e39, 3.4e38, 1e-45, 0.0, -0.0, 1e20]


def _sources() -> dict:
    """name → (kind, payload): 'json' payloads are glTF documents (data: URI buffer), 'obj'
    bytes; 'draco' a glTF document whose one mesh is Draco-compressed."""
    import tempfile as tf

    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.scenes.export import export_gltf

    sources = {"cornell": ("json", base_doc())}
    with tf.TemporaryDirectory() as d:
        for name in ("cornell_lamp", "occluder"):
            path = Path(d) / f"{name}.gltf"
            export_gltf(builtin_scene(name), path)
            sources[name] = ("json", json.loads(path.read_text()))
    sources["obj-box"] = ("obj", {"s.obj": _OBJ_BOX})
    sources["obj-mtl"] = ("obj", {"s.obj": _OBJ_TEXTURED, "m.mtl": _MTL, "t.png": _tiny_png()})
    draco = _draco_doc(sources["cornell"][1])
    if draco is not None:
        sources["cornell-draco"] = ("json", draco)
    return sources


_OBJ_TEXTURED = (b"mtllib m.mtl\no box\nusemtl red\n" + _OBJ_BOX.split(b"f ")[0]
                 + b"vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 -1\nvn 0 0 1\n"
                 + b"f 1/1/1 3/3/1 2/2/1\nf 1/1/1 4/4/1 3/3/1\nusemtl lamp\nf 5/1/2 6/2/2 7/3/2\n"
                 + b"f 5/1/2 7/3/2 8/4/2\ng rest\nf 1 2 6\nf 1 6 5\nf 4 8 7\nf 4 7 3\n")
_MTL = (b"newmtl red\nKd 0.8 0.2 0.2\nmap_Kd t.png\nnewmtl lamp\nKd 1 1 1\nKe 2 2 2\n"
        b"d 1\nNs 10\n")


def _tiny_png() -> bytes:
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (2, 2), (200, 120, 40)).save(out, "PNG")
    return out.getvalue()


def _buffer(doc) -> bytearray:
    uri = doc["buffers"][0]["uri"]
    return bytearray(base64.b64decode(uri.split(",", 1)[1]))


def _set_buffer(doc, blob: bytes):
    doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                + base64.b64encode(bytes(blob)).decode())
    doc["buffers"][0]["byteLength"] = len(blob)


def _draco_doc(doc):
    """The Cornell box with its first mesh's first primitive Draco-compressed (POSITION,
    NORMAL); None without DracoPy."""
    try:
        import DracoPy
        import numpy as np
    except ImportError:
        return None
    doc = copy.deepcopy(doc)
    blob = _buffer(doc)

    def read(index):
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc["componentType"]]
        n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        return np.frombuffer(bytes(blob), dtype, acc["count"] * n, start).reshape(acc["count"], n)

    prim = doc["meshes"][0]["primitives"][0]
    attrs = prim["attributes"]
    positions, indices = read(attrs["POSITION"]), read(prim["indices"]).reshape(-1, 3)
    normals = read(attrs["NORMAL"]) if "NORMAL" in attrs else None
    encoded = DracoPy.encode(positions.astype(np.float64), indices.astype(np.int64),
                             preserve_order=True, normals=None if normals is None else normals.astype(np.float64))
    decoded = DracoPy.decode(encoded)
    ids = {"POSITION": decoded.get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"]}
    if normals is not None:
        ids["NORMAL"] = decoded.get_attribute_by_type(DracoPy.AttributeType.NORMAL)["unique_id"]
    blob += b"\0" * (-len(blob) % 4)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(encoded)})
    blob += encoded
    _set_buffer(doc, blob)
    prim["extensions"] = {"KHR_draco_mesh_compression": {"bufferView": len(doc["bufferViews"]) - 1,
                                                         "attributes": ids}}
    for key in ("POSITION", "NORMAL"):
        if key in attrs:  # accessors of a Draco primitive describe the decoded data only
            doc["accessors"][attrs[key]] = {k: v for k, v in doc["accessors"][attrs[key]].items()
                                            if k not in ("bufferView", "byteOffset")}
    doc["accessors"][prim["indices"]] = {k: v for k, v in doc["accessors"][prim["indices"]].items()
                                         if k not in ("bufferView", "byteOffset")}
    doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | {"KHR_draco_mesh_compression"})
    return doc


def _paths(value, max_depth=60):
    """Every (container, key) in a JSON value down to `max_depth`, the buffer's data URI
    left out (iterative: a deep-json mutation nests thousands of levels)."""
    found, stack = [], [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > max_depth:
            continue
        pairs = item.items() if isinstance(item, dict) else enumerate(item) if isinstance(item, list) else ()
        for k, v in pairs:
            if k == "uri" and isinstance(v, str) and v.startswith("data:"):
                continue
            found.append((item, k))
            stack.append((v, depth + 1))
    return found


# --- document mutations: each takes (doc, rng) and changes doc in place; returns a label


def m_type_swap(doc, rng):
    container, key = rng.choice(_paths(doc))
    container[key] = copy.deepcopy(rng.choice(ODD_VALUES))
    return f"swap[{key!r}]"


def m_count(doc, rng):
    acc = rng.choice(doc["accessors"])
    acc["count"] = rng.choice([0, 1, 2, 10**6, 10**9, 2**31, 2**53, -1, -(2**31)])
    return "count"


def m_offset(doc, rng):
    target = rng.choice(doc["accessors"] + doc["bufferViews"])
    key = rng.choice(["byteOffset", "byteLength", "byteStride"])
    target[key] = rng.choice([-1, -4, -(2**31), 2**31, 2**62, 3, 1, 255, 256])
    return f"offset[{key}]"


def m_accessor_data(doc, rng):
    """NaN, inf or 1e39 (inf as float32) written into a float accessor's bytes."""
    floats = [a for a in doc["accessors"] if a.get("componentType") == 5126 and "bufferView" in a]
    if not floats:
        return "accessor-data(none)"
    acc = rng.choice(floats)
    view = doc["bufferViews"][acc["bufferView"]]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}.get(acc.get("type"), 1)
    blob = _buffer(doc)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    for _ in range(rng.randint(1, 3)):
        at = start + 4 * rng.randrange(max(1, acc.get("count", 1) * n))
        if at + 4 <= len(blob):
            value = rng.choice(EXTREME_NUMBERS[:8])  # 1e39: the float32 pattern of inf's neighbour
            struct.pack_into("<f", blob, at, value if abs(value) < 3.5e38 else
                             math.copysign(3.4028235e38, value))
    _set_buffer(doc, blob)
    return "accessor-data"


def m_transform(doc, rng):
    node = rng.choice(doc["nodes"])
    key = rng.choice(["translation", "rotation", "scale", "matrix"])
    size = {"translation": 3, "rotation": 4, "scale": 3, "matrix": 16}[key]
    value = [rng.choice([0.0, 1.0, *EXTREME_NUMBERS]) for _ in range(size)]
    if key == "matrix" and rng.random() < 0.5:
        value = [1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
        value[rng.randrange(16)] = rng.choice(EXTREME_NUMBERS)
    node[key] = value
    return f"transform[{key}]"


def m_cycle(doc, rng):
    nodes = doc["nodes"]
    i = rng.randrange(len(nodes))
    j = rng.choice([i, rng.randrange(len(nodes))])
    nodes[i].setdefault("children", []).append(j)
    if rng.random() < 0.3 and doc.get("scenes"):  # a root listed twice
        doc["scenes"][0]["nodes"] = doc["scenes"][0]["nodes"] * 2
    return "cycle"


def m_deep_chain(doc, rng):
    """The first mesh node under a chain of thousands of empty nodes."""
    depth = rng.choice([500, 5000, 50000])
    start = len(doc["nodes"])
    doc["nodes"] += [{"children": [start + k + 1]} for k in range(depth - 1)]
    mesh_node = next(i for i, n in enumerate(doc["nodes"]) if "mesh" in n)
    doc["nodes"].append({"children": [mesh_node]})
    scene = doc["scenes"][doc.get("scene", 0)]
    scene["nodes"] = [n for n in scene["nodes"] if n != mesh_node] + [start]
    return f"deep-chain[{depth}]"


def m_deep_json(doc, rng):
    depth = rng.choice([100, 900, 5000])
    value = 1
    for _ in range(depth):
        value = [value] if rng.random() < 0.5 else {"a": value}
    rng.choice(doc["nodes"])["extras"] = value
    return f"deep-json[{depth}]"


def m_sparse(doc, rng):
    acc = rng.choice(doc["accessors"])
    acc["sparse"] = {"count": rng.choice([1, 3, 10**9, 0, -1]),
                     "indices": {"bufferView": rng.randrange(len(doc["bufferViews"]) + 1),
                                 "componentType": rng.choice([5121, 5123, 5125, 5126, 0])},
                     "values": {"bufferView": rng.randrange(len(doc["bufferViews"]) + 1),
                                "byteOffset": rng.choice([0, 4, -4])}}
    return "sparse"


def m_extension(doc, rng):
    """Junk in the extensions we read: lights, texture transform, emissive strength, Draco."""
    choice = rng.randrange(4)
    if choice == 0:
        lights = doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})
        lights["lights"] = [{"type": rng.choice(["spot", "point", "directional", "area", 3]),
                             "intensity": rng.choice(EXTREME_NUMBERS + [1.0, "x"]),
                             "color": rng.choice([[1, 1, 1], [math.nan] * 3, "red", [1e39] * 3]),
                             "range": rng.choice([None, 0, -1, math.inf, 1.0]),
                             "spot": rng.choice([{}, {"innerConeAngle": 2, "outerConeAngle": 1},
                                                 {"outerConeAngle": math.nan}, 5])}]
        rng.choice(doc["nodes"]).setdefault("extensions", {})["KHR_lights_punctual"] = {
            "light": rng.choice([0, 1, -1, "0", None])}
        return "ext-light"
    if choice == 1 and doc.get("materials"):
        mat = rng.choice(doc["materials"])
        mat.setdefault("extensions", {})["KHR_materials_emissive_strength"] = {
            "emissiveStrength": rng.choice(EXTREME_NUMBERS + ["1", None, -1])}
        mat["emissiveFactor"] = rng.choice([[1, 1, 1], [math.nan, 0, 0], [1e39, 0, 0], [-1, 0, 0]])
        return "ext-emissive"
    if choice == 2 and doc.get("materials"):
        mat = rng.choice(doc["materials"])
        mat.setdefault("pbrMetallicRoughness", {})["baseColorTexture"] = {
            "index": rng.choice([0, 5, -1]), "texCoord": rng.choice([0, 1, 2**40, -1]),
            "extensions": {"KHR_texture_transform": {
                "offset": rng.choice([[0, 0], [math.nan, 0], "x", [1]]),
                "rotation": rng.choice(EXTREME_NUMBERS), "scale": [1, rng.choice(EXTREME_NUMBERS)]}}}
        return "ext-texture-transform"
    prim = rng.choice(rng.choice(doc["meshes"])["primitives"])
    prim.setdefault("extensions", {})["KHR_draco_mesh_compression"] = {
        "bufferView": rng.choice([0, 10**9, -1, None]),
        "attributes": rng.choice([{"POSITION": 0}, {"POSITION": 99}, {"POSITION": "0"}, [], None])}
    return "ext-draco"


def m_animation(doc, rng):
    accessors = len(doc["accessors"])
    doc["animations"] = [{"channels": [{"sampler": rng.choice([0, 1, -1]),
                                        "target": {"node": rng.randrange(len(doc["nodes"]) + 1),
                                                   "path": rng.choice(["translation", "rotation",
                                                                       "scale", "weights", "x"])}}],
                          "samplers": [{"input": rng.randrange(accessors + 1),
                                        "output": rng.randrange(accessors + 1),
                                        "interpolation": rng.choice(["LINEAR", "STEP",
                                                                     "CUBICSPLINE", "nope"])}]}]
    return "animation"


def m_skin(doc, rng):
    node = next((n for n in doc["nodes"] if "mesh" in n), None)
    if node is None:
        return "skin(none)"
    node["skin"] = 0
    doc["skins"] = [{"joints": rng.choice([[0], [0, 0], [], [10**6], [0, 1, 2]]),
                     "inverseBindMatrices": rng.choice([None, 0, 10**6])}]
    if doc["skins"][0]["inverseBindMatrices"] is None:
        del doc["skins"][0]["inverseBindMatrices"]
    return "skin"


DOC_MUTATIONS = [m_type_swap, m_type_swap, m_type_swap, m_count, m_offset, m_accessor_data,
                 m_accessor_data, m_transform, m_transform, m_cycle, m_deep_chain, m_deep_json,
                 m_sparse, m_extension, m_extension, m_animation, m_skin]


def _to_glb(doc) -> bytes:
    """The document as GLB, its data: URI buffer moved into the BIN chunk."""
    doc = copy.deepcopy(doc)
    uri = doc["buffers"][0].get("uri") if doc.get("buffers") and isinstance(doc["buffers"][0], dict) else None
    if isinstance(uri, str) and uri.startswith("data:"):
        blob = base64.b64decode(uri.split(",", 1)[1])
        del doc["buffers"][0]["uri"]
        return _glb(doc, blob)
    return _glb(doc)


def _byte_mutations(data: bytes, rng) -> tuple[bytes, str]:
    data = bytearray(data)
    how = rng.choice(["flip", "flip", "truncate", "insert", "zero-run"])
    if how == "flip":
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    elif how == "truncate":
        data = data[:rng.randrange(len(data))]
    elif how == "insert":
        at = rng.randrange(len(data) + 1)
        data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    else:
        at = rng.randrange(len(data))
        data[at:at + rng.randint(4, 64)] = b"\0" * 64
    return bytes(data), how


#: OBJ and MTL statements of unusual forms (the mutation inserts one of them into either)
_ODD_OBJ_LINES = [
    b"v 1 2 3 4", b"v 1 2 3 0.5 0.5 0.5", b"v 1 2", b"v", b"vt 0.5", b"vt 0 0 0", b"vn 1 0",
    b"vn 0 0 0", b"f 1", b"f 1 2", b"f", b"f 1/1/1/1 2 3", b"f 1// 2// 3//", b"f //1 //2 //3",
    b"f 1/ 2/ 3/", b"f -1 -2 -3", b"f 1 1 1", b"o", b"g", b"s off", b"s 1", b"usemtl",
    b"usemtl nope", b"usemtl red lamp", b"mtllib", b"mtllib m.mtl m.mtl", b"mtllib nope.mtl",
    b"mtllib /etc/passwd", b"mtllib ../m.mtl", b"mtllib .", b"mtllib http://x/m.mtl",
    b"newmtl", b"newmtl red", b"Kd 0.5", b"Kd 1 2", b"Kd -1 -1 -1", b"Ke 1e39 0 0",
    b"Ke -5 0 0", b"d 2", b"d -1", b"d nan", b"Tr 0.5", b"map_Kd", b"map_Kd -s 2 2 1 t.png",
    b"map_Kd -clamp on t.png", b"map_Kd nope.png", b"map_Kd .", b"map_Kd ../t.png",
    b"map_Ke t.png", b"bump t.png", b"illum 99", b"Ns -1", b"curv 0 1 1 2", b"cstype bspline",
    b"\\", b"v 1 2 3 \\", b"#\xff\xfe", b"\x00\x00", b"f 1 2 3 # comment", b"l 1 2 3",
    b"p 1", b"mtllib " + b"x" * 300 + b".mtl", b"map_Kd " + b"y" * 300 + b".png"]


def _obj_mutation(data: bytes, rng) -> tuple[bytes, str]:
    lines = data.split(b"\n")
    how = rng.choice(["bytes", "line-swap", "extreme", "index", "polygon", "dup", "odd-line",
                      "odd-line"])
    if how == "bytes":
        return _byte_mutations(data, rng)
    if how == "line-swap":
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    elif how == "extreme":
        numbers = [b"nan", b"inf", b"-inf", b"1e39", b"1e-320", b"-0", b"1e308", b"0x10", b"1_0"]
        vs = [k for k, ln in enumerate(lines) if ln.startswith((b"v ", b"vn ", b"vt ", b"Kd ",
                                                                   b"Ke ", b"d ", b"Ns "))] or [0]
        k = rng.choice(vs)
        words = lines[k].split()
        if len(words) > 1:
            words[rng.randrange(1, len(words))] = rng.choice(numbers)
        lines[k] = b" ".join(words)
    elif how == "index":
        fs = [k for k, ln in enumerate(lines) if ln.startswith(b"f ")] or [0]
        k = rng.choice(fs)
        words = lines[k].split()
        if len(words) > 1:
            words[rng.randrange(1, len(words))] = rng.choice(
                [b"0", b"-1", b"-999", b"99999999999", b"1/2/3/4", b"1//", b"//1", b"a", b"1.5"])
        lines[k] = b" ".join(words)
    elif how == "odd-line":  # a statement of an unusual form, anywhere
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(_ODD_OBJ_LINES))
    elif how == "polygon":
        n = rng.choice([3, 200, 20000])
        lines.append(b"f " + b" ".join(str(1 + k % 8).encode() for k in range(n)))
    else:
        lines = lines * rng.choice([2, 50])
    return b"\n".join(lines), how


def loader_fuzz_cases(seed: int, count: int) -> list[Case]:
    """`count` mutated scene files, deterministic in `seed`."""
    rng = random.Random(seed)
    sources = _sources()
    names = sorted(sources)
    cases = []
    for k in range(count):
        name = rng.choice(names)
        kind, payload = sources[name]
        if kind == "obj":
            files = dict(payload)
            # the OBJ mostly, its MTL or texture now and then
            target = rng.choice(["s.obj"] * 4 + [f for f in files if f != "s.obj"])
            if target == "t.png":
                files[target], how = rng.choice([
                    (_png_header_only(rng.choice([0, 1, 70000]), rng.choice([1, 70000])), "png-header"),
                    _byte_mutations(files[target], rng)])
            else:
                files[target], how = _obj_mutation(files[target], rng)
                for _ in range(rng.randint(0, 2)):
                    files[target], more = _obj_mutation(files[target], rng)
                    how += "+" + more
            cases.append(Case("fuzz", f"{seed}#{k} {name} {target}:{how}",
                              ["render", "{d}/s.obj", "-o", "{d}/out.npy", *TINY, *_OBJ_OPTS],
                              files, "any", output="out.npy"))
            continue
        doc = copy.deepcopy(payload)
        labels = []
        for _ in range(rng.randint(1, 3)):
            try:
                labels.append(rng.choice(DOC_MUTATIONS)(doc, rng))
            except (KeyError, IndexError, TypeError, ValueError, AttributeError, StopIteration,
                    OverflowError):
                labels.append("skip")  # an earlier mutation removed what this one edits
        as_glb = rng.random() < 0.5
        try:
            data = _to_glb(doc) if as_glb else json.dumps(doc).encode()
        except (TypeError, ValueError, RecursionError):
            data = json.dumps(payload).encode()
        if rng.random() < 0.35:
            data, more = _byte_mutations(data, rng)
            labels.append(more)
        how = "+".join(labels)
        file = "s.glb" if as_glb else "s.gltf"
        cases.append(Case("fuzz", f"{seed}#{k} {name} {how}", ["render", "{d}/" + file, "-o",
                                                               "{d}/out.npy", *TINY],
                          {file: data}, "any", output="out.npy"))
    return cases


# --- options


#: every `render` option that takes a value, with the odd values each is given
_NUMBER_VALUES = ["0", "-1", "1", "3", "2", "-0", "1e3", "1.5", "nan", "inf", "-inf", "1e308",
                  "99999999999999999999", "2147483648", "", "abc", " 3", "+3", "0x10", "1_000",
                  "\u0663", "3.0", "1e-320"]
_OPTIONS = ["--width", "--height", "--exposure", "--rsm-size", "--pcf", "--shadow-map-size",
            "--kernel", "--far-vpls", "--d-min", "--far-shadow-stride", "--grid",
            "--lightmap-size", "--lightmap-buckets", "--occupancy-skip", "--temporal",
            "--max-il-lights", "--max-shadowed-lights", "--emissive-vpls", "--bounces",
            "--bounce2-grid", "--lights"]
_CHOICES = ["--tonemap", "--il", "--il-scale", "--shadows", "--near-shadows", "--shadow-scale",
            "--structure-builds", "--direct-shadows", "--shadow-proxies", "--trace-budget",
            "--emissive-shadow-scale"]
_TEXT = {"--buffer": ["", "gbuffer", "gbuffer.normal.x", "rsm.flux", "il.lowres", "direct",
                      "x" * 5000, "../x", "gbuffer.normal"],
         "--shadow-blockers": ["", ",", "nope", "a,,b", "*", "x" * 5000, "Floor"],
         "--camera": ["1,2", "0,0,1:0,0,0:1e-40", "0,0,1:0,0,1", "1e300,0,0:0,0,0",
                      "0,0,1:0,0,0:179.9999", "0,0,1:0,0,0:-45", "0,1,0:0,0,0"],
         "--light": ["spot:0,1,0:0,0,0:1e-40", "point:0,1,0:-0", "point:nan,0,0:1",
                     "directional:0,0,0:1", "spot:0,1,0:0,1,0:10", "bogus:1", "point:0,1,0:1:-1",
                     "point:0,1,0:1:1e-300"]}


def option_fuzz_cases() -> list[Case]:
    """Every `render` option with out-of-range and odd values, one case each."""
    cases = []

    def add(name, *opts):
        cases.append(Case("fuzz-options", f"render {name}", ["render", "cornell", "-o",
                                                              "{d}/out.npy", *TINY, *opts],
                          {}, "any", output="out.npy"))

    for opt in _OPTIONS:
        for v in _NUMBER_VALUES:
            add(f"{opt}={v!r}", f"{opt}={v}")
    for opt in _CHOICES:
        for v in ("", "bogus", "AUTO", "1", "0.5"):
            add(f"{opt}={v!r}", f"{opt}={v}")
    for opt, values in _TEXT.items():
        for v in values:
            add(f"{opt}={v[:40]!r}", f"{opt}={v}")
    for scene in ("", ":", "cornell:", "Cornell", "atrium:0", "atrium:-1", "atrium:1e9",
                  "atrium:nan", "atrium:99", "cornell:1", "occluder:x", "{d}", "{d}/"):
        cases.append(Case("fuzz-options", f"render scene {scene!r}", ["render", scene, "-o",
                                                                      "{d}/out.npy", *TINY],
                          {}, "any", output="out.npy"))
    for out in ("", "{d}/.png", "{d}/out.PNG", "{d}/out.npy/", "{d}/" + "x" * 300 + ".png",
                "/dev/full", "/dev/null", "{d}/out", "{d}/out.png.tmp", "-"):
        cases.append(Case("fuzz-options", f"render -o {out[-40:]!r}", ["render", "cornell",
                                                                       "-o", out, *TINY],
                          {}, "any", output=None))
    return cases


# --- file-system oddities, as real processes


def filesystem_cases(folder: Path) -> list[tuple[str, list, str]]:
    """(name, argv after `python -m wgpu_il`, expect) with the files made in `folder`."""
    box = _OBJ_BOX
    (folder / "empty.gltf").write_bytes(b"")
    (folder / "empty.glb").write_bytes(b"")
    (folder / "empty.obj").write_bytes(b"")
    (folder / "dir.gltf").mkdir()
    (folder / "dir.obj").mkdir()
    (folder / "noread.obj").write_bytes(box)
    os.chmod(folder / "noread.obj", 0)
    (folder / "noread.gltf").write_text(json.dumps(base_doc()))
    os.chmod(folder / "noread.gltf", 0)
    odd = os.fsdecode(b"caf\xe9-\xff.obj")  # a Latin-1 name: not UTF-8
    (folder / odd).write_bytes(box)
    odd_gltf = os.fsdecode(b"\xfe\xff.gltf")
    (folder / odd_gltf).write_bytes(b"{not json")
    (folder / "mtl-dir").mkdir()
    (folder / "mtl-dir" / "s.obj").write_bytes(b"mtllib sub\n" + box)
    (folder / "mtl-dir" / "sub").mkdir()
    odd_glb = os.fsdecode(b"sc\xe8ne.glb")
    (folder / odd_glb).write_bytes(_to_glb(base_doc()))
    f = str(folder)
    out = ["-o", f"{f}/out.npy", *TINY, *_OBJ_OPTS]
    cases = [(n, ["render", f"{f}/{n}", *out], "error") for n in
             ("empty.gltf", "empty.glb", "empty.obj", "dir.gltf", "dir.obj", odd_gltf)]
    cases.append(("noread.obj", ["render", f"{f}/noread.obj", *out],
                  "error" if os.geteuid() else "ok"))  # root reads a file of mode 000
    cases.append(("noread.gltf", ["render", f"{f}/noread.gltf", *out],
                  "error" if os.geteuid() else "ok"))
    cases.append((f"non-UTF-8 {odd!a}", ["render", f"{f}/{odd}", *out], "ok"))
    cases.append((f"non-UTF-8 {odd_glb!a}", ["render", f"{f}/{odd_glb}", *out], "ok"))
    cases.append(("mtllib names a folder", ["render", f"{f}/mtl-dir/s.obj", *out], "any"))
    cases.append(("-o non-UTF-8 name", ["render", "cornell", "-o", f"{f}/" + os.fsdecode(b"\xff.npy"),
                                        *TINY], "ok"))
    cases.append(("-o a folder named .npy", ["render", "cornell", "-o", f"{f}/dir.gltf", *TINY],
                  "error"))
    return cases


def run_filesystem_cases(env=None) -> list[dict]:
    from hostile.check import ERROR_LINE, WARNING_LINE

    found = []
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        for name, argv, expect in filesystem_cases(folder):
            proc = subprocess.run([sys.executable, "-m", "wgpu_il", *argv], capture_output=True,
                                  timeout=120, env=env)
            err = proc.stderr.decode("utf-8", "replace")
            lines = [ln for ln in err.splitlines() if ln.strip()]
            others = [ln for ln in lines if not WARNING_LINE.match(ln)]
            wrong = []
            if "Traceback" in err:
                wrong.append("traceback")
            if proc.returncode not in (0, 1):
                wrong.append(f"exit {proc.returncode}")
            if expect == "error" and (proc.returncode != 1 or len(others) != 1
                                      or not ERROR_LINE.match(others[0])):
                wrong.append(f"not one error line and exit 1: {proc.returncode} {lines[:3]}")
            if expect == "ok" and (proc.returncode != 0 or others):
                wrong.append(f"expected to render: {proc.returncode} {lines[:3]}")
            found.append({"name": name, "code": proc.returncode, "stderr": err[:400],
                          "problems": wrong})
        for p in folder.iterdir():  # mode 000 files: let the temporary folder go
            if p.is_file():
                os.chmod(p, 0o600)
    return found


# --- running


def run_cases(source: str, count_cases: int, batches: int, work: Path, env=None,
              batch_seconds=1200) -> list[dict]:
    """Run the cases of `source` ('fuzz:SEED:COUNT' or 'options') in `batches` driver
    subprocesses; returns the records (driver.run_case's) in case order."""
    import resource

    import numpy as np

    def limit():  # as test_hostile's batches: a declared huge allocation must be refused
        resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))

    bounds = np.linspace(0, count_cases, batches + 1).astype(int)
    running = []
    tests = Path(__file__).resolve().parent.parent
    for b, (start, end) in enumerate(zip(bounds[:-1], bounds[1:])):
        results = work / f"{source.replace(':', '_')}-{b}.json"
        proc = subprocess.Popen([sys.executable, "-m", "hostile.driver", str(start), str(end),
                                 str(work / f"{source.replace(':', '_')}-b{b}"), str(results),
                                 source], cwd=tests, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, preexec_fn=limit)
        running.append((b, start, end, results, proc))
    records = []
    for b, start, end, results, proc in running:
        try:
            _, stderr = proc.communicate(timeout=batch_seconds)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, stderr = proc.communicate()
        got = json.loads(results.read_text()) if results.exists() else []
        if len(got) < end - start:  # the batch died (a crash in native code, a hang, memory)
            got.append(dict(cls="fuzz", name=f"(batch {b} died at case {start + len(got)})",
                            code=proc.returncode, stdout="", stderr=stderr[-2000:], seconds=0,
                            escaped="batch died", leftovers=[], registered=[], output="n/a"))
        elif stderr.strip():
            got[-1] = dict(got[-1], process_stderr=stderr[-2000:])
        records += got
    return records


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--count", type=int, default=300)
    parser.add_argument("--batches", type=int, default=2)
    parser.add_argument("--no-options", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("fuzz-results.json"))
    args = parser.parse_args(argv)
    from hostile.check import problems

    summary = {}
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        runs = [(f"fuzz:{args.seed}:{args.count}", loader_fuzz_cases(args.seed, args.count))]
        if not args.no_options:
            runs.append(("options", option_fuzz_cases()))
        defects, outcomes = [], []
        for source, cases in runs:
            records = run_cases(source, len(cases), args.batches, work)
            by_name = {c.name: c for c in cases}
            for r in records:
                case = by_name.get(r["name"])
                found = problems(case, r) if case else ["the batch died here"]
                if r.get("process_stderr"):
                    found.append("output on the process's stderr")
                outcomes.append({"case": r["name"], "code": r["code"], "seconds": round(r["seconds"], 2),
                                 "said": (r["stderr"].strip().splitlines() or [""])[-1][:200]})
                if found:
                    defects.append({"case": r["name"], "problems": found, "code": r["code"],
                                    "stderr": r["stderr"][:500]})
            summary[source] = {"cases": len(cases), "ran": len(records),
                               "codes": {str(k): sum(r["code"] == k for r in records)
                                         for k in sorted({r["code"] for r in records})}}
        fs = run_filesystem_cases()
        summary["filesystem"] = {"cases": len(fs)}
        defects += [{"case": f["name"], "problems": f["problems"], "code": f["code"],
                     "stderr": f["stderr"]} for f in fs if f["problems"]]
    args.out.write_text(json.dumps({"summary": summary, "defects": defects, "outcomes": outcomes},
                                   indent=1))
    print(json.dumps(summary))
    for dfc in defects:
        print(f"DEFECT {dfc['case']}: {dfc['problems']} :: {dfc['stderr'][:300]!r}")
    print(f"{len(defects)} defect(s); details in {args.out}")
    return 1 if defects else 0


if __name__ == "__main__":
    sys.exit(main())
