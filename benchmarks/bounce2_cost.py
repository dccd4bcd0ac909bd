"""What the second bounce (bounces=2, passes/bounce2.py) costs, pass by pass, next to the far
field's gather as a yardstick with known GPU timings; `--compare` runs two source trees
interleaved (A, B, A, B) on the same machine.

    python benchmarks/bounce2_cost.py [--size 640x512] [--grid 16,32] [--repeats 5]
                                      [--out benchmarks/results/bounce2-cost-NAME.json]
    python benchmarks/bounce2_cost.py --compare before=DIR_A after=DIR_B [--rounds 2] ...

Renders the Cornell box once with bounces=2 (hybrid gather, shadows off), then records each of
the second bounce's passes, and the far field's, alone from the frame's context
(`renderer.frame_context`, as compare-shadows does) `--repeats` times each, every record
submitted and waited for: the wall-clock median per pass. The gather's record includes the
VPL list's compaction where the tree has one (Bounce2GatherPass.compact), which is also timed
alone (`bounce2_compact`). Each row has the VPLs of the frame (`secondary_vpls`, of
`vpl_capacity` = 2G² slots) and the VPL slots the gather visits per frame (`gathered_slots`:
¼-res pixels × VPLs with the list, × 2G² without). On lavapipe the timestamp queries say
nothing (they are written when the compute work is queued, not run), so this wall clock is the
lavapipe figure; on a GPU it includes ~0.05 ms of submit and wait per record, so prefer the
frame's timestamps there:

    python -m wgpu_il.bench cornell occluder --sizes 1280x1024 --shadows off,auto \\
        --set bounces=1,2 --set bounce2_grid=16,32 --frames 30 --out benchmarks/results/NAME.json

`--compare NAME=DIR ...`: each round runs every tree once, in a fresh process that imports
wgpu_il from DIR (its shaders too; e.g. `git archive REV | tar -x -C DIR` of the revision
before), and checks that every tree's bounce2.lowres (E2 at ¼ res) is bit for bit the first
tree's. Interleaving matters on a shared machine: its load moves a figure by ±50 % from one
minute to the next, so one A-then-B pair can show a difference that is not there.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--size", default="640x512")
    p.add_argument("--grid", default="16,32")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    p.add_argument("--compare", nargs="+", metavar="NAME=DIR",
                   help="source trees to run interleaved, each in its own process")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--tree", help=argparse.SUPPRESS)  # (child) import wgpu_il from this tree
    p.add_argument("--dump", help=argparse.SUPPRESS)  # (child) save bounce2.lowres per G here
    args = p.parse_args(argv)
    if args.compare:
        result = compare(args)
    else:
        result = {"command": "benchmarks/bounce2_cost.py", "rows": measure(args)}
    if args.out:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
        from wgpu_il.output.files import atomic_path

        with atomic_path(args.out) as tmp:
            tmp.write_text(json.dumps(result, indent=1) + "\n")


def measure(args) -> list[dict]:
    if args.tree:
        # an editable install's finder would shadow the tree: drop it (as before_after.py)
        sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
        sys.path.insert(0, str(Path(args.tree).resolve()))
    width, height = (int(v) for v in args.size.split("x"))

    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.passes.bounce2 import BOUNCE2_PASSES, bounce2_evaluations
    from wgpu_il.passes.far_field import FarFieldPass, far_vpl_evaluations
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    rows = []
    for grid in (int(g) for g in args.grid.split(",")):
        renderer = Renderer(width, height, bounces=2, bounce2_grid=grid, shadows="off")
        frame = renderer.render(scene, buffers=["bounce2.position", "bounce2.lowres"])
        vpls = int(np.count_nonzero(frame.buffers["bounce2.position"][..., 3]))
        if args.dump:
            np.save(Path(args.dump) / f"lowres_g{grid}.npy", frame.buffers["bounce2.lowres"])
        ctx = renderer.frame_context
        device = renderer.device
        timed = [(p.name, p) for p in renderer.active_passes()
                 if isinstance(p, (*BOUNCE2_PASSES, FarFieldPass))]
        listed = any(hasattr(p, "compact") for _, p in timed)
        timed += [("bounce2_compact", p.compact) for _, p in timed if hasattr(p, "compact")]
        if listed:
            assert frame.stats["bounce2_vpls"] == vpls, (frame.stats["bounce2_vpls"], vpls)
        row = {"size": [width, height], "grid": grid, "secondary_vpls": vpls,
               "vpl_capacity": 2 * grid * grid, "vpl_list": listed,
               "gathered_slots": (bounce2_evaluations(renderer.settings, vpls) if listed
                                  else bounce2_evaluations(renderer.settings)),
               "far_field_evaluations": far_vpl_evaluations(renderer.settings),
               "adapter": renderer.gpu.info.get("device", ""), "source": wgpu_il.__file__,
               "ms": {}}
        for name, each in timed:
            times = []
            for _ in range(args.repeats + 1):  # the first: pipelines and bind groups warm
                encoder = device.create_command_encoder()
                renderer.uniforms.rewind(ctx.uniform_mark)
                # the upsampler reads what the first bounce left: re-run its inputs' pass too
                each.record(encoder, ctx.replace(timer=_NoTimer()))
                renderer.uniforms.flush(device.queue)
                t0 = time.perf_counter()
                device.queue.submit([encoder.finish()])
                device.queue.read_buffer(_fence(renderer))
                times.append((time.perf_counter() - t0) * 1e3)
            row["ms"][name] = round(statistics.median(times[1:]), 2)
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def compare(args) -> dict:
    """Every tree once a round, each in a fresh process; the rows, the median per (tree, G)
    over the rounds, and whether each tree's E2 is bit for bit the first tree's."""
    trees = [spec.split("=", 1) for spec in args.compare]
    rows = []
    with tempfile.TemporaryDirectory() as dumps:
        for round_ in range(args.rounds):
            for name, tree in trees:
                dump = Path(dumps) / name
                dump.mkdir(exist_ok=True)
                cmd = [sys.executable, str(Path(__file__).resolve()), "--size", args.size,
                       "--grid", args.grid, "--repeats", str(args.repeats), "--tree", tree,
                       "--dump", str(dump)]
                out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
                for line in out.splitlines():
                    if line.startswith("{"):
                        row = json.loads(line) | {"tree": name, "round": round_}
                        print(json.dumps(row), flush=True)
                        rows.append(row)
        first = trees[0][0]
        identical = {}
        for name, _ in trees[1:]:
            for grid in args.grid.split(","):
                a = np.load(Path(dumps) / first / f"lowres_g{grid}.npy")
                b = np.load(Path(dumps) / name / f"lowres_g{grid}.npy")
                identical[f"{name} G={grid}"] = bool(np.array_equal(a, b))
    summary = {}
    for name, _ in trees:
        for grid in args.grid.split(","):
            mine = [r for r in rows if r["tree"] == name and r["grid"] == int(grid)]
            passes = sorted({k for r in mine for k in r["ms"]})
            summary[f"{name} G={grid}"] = {
                "secondary_vpls": mine[0]["secondary_vpls"],
                "gathered_slots": mine[0]["gathered_slots"],
                "ms": {k: round(statistics.median(r["ms"][k] for r in mine if k in r["ms"]), 2)
                       for k in passes}}
    print(json.dumps({"median over rounds": summary, "bounce2.lowres bit-identical to "
                      f"{first}": identical}, indent=1))
    return {"command": "benchmarks/bounce2_cost.py --compare", "size": args.size,
            "rounds": args.rounds, "repeats": args.repeats, "rows": rows, "summary": summary,
            f"lowres_identical_to_{first}": identical}


class _NoTimer:
    def writes(self, name):
        return None


_FENCES: dict = {}


def _fence(renderer):
    import wgpu

    if id(renderer) not in _FENCES:
        _FENCES[id(renderer)] = renderer.device.create_buffer(size=4,
                                                              usage=wgpu.BufferUsage.COPY_SRC)
    return _FENCES[id(renderer)]


if __name__ == "__main__":
    main()
