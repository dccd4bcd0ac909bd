"""The `near_shadows` options (how the blocked pass traces the kernel's VPLs, settings.py) on the
built-in scenes at the committed references' size: segments traced (all, and the kernel's own
where its units fill whole VPL chunks), the blocked pass's GPU ms (median over frames) and the
fidelity against the path-traced references (indirect rel. RMSE, energy share per third).

    PYTHONPATH=$PWD python benchmarks/near_shadows.py [--options all,merge2,...]
        [--scenes cornell,occluder] [--shadows grid] [--frames 5] [--rounds 2]
        [--shadow-scale 0.25] [--json OUT]

Rounds interleave the options (A B C, A B C) so that a shared machine's load falls on each.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

from wgpu_il.fidelity import compare as fc
from wgpu_il.fidelity.reference import load_reference
from wgpu_il.gpu import resources as g
from wgpu_il.passes.blocked import NEAR_SHADOW_UNITS
from wgpu_il.renderer import Renderer
from wgpu_il.scenes.builtins import builtin_scene
from wgpu_il.settings import NEAR_SHADOWS


def near_segments(renderer) -> int | None:
    """The kernel's own segments of the last frame's (single light's) trace: the alpha of the
    partial sums of the VPL chunks that hold near units only (None when a chunk mixes them
    with far VPLs)."""
    blocked = renderer.passes["blocked"]
    layout = blocked.recorded
    row = -(-(blocked.kernel_size + 1) // blocked.near_group)
    near = row * row
    if near % layout.used:
        return None
    partial = g.read_buffer(renderer.device, blocked.partial, np.float32).reshape(-1, 4)
    return int(partial[:layout.pixels * (near // layout.used), 3].sum())


def measure(scene_name: str, option: str, shadows: str, frames: int, **settings) -> dict:
    scene, ref = builtin_scene(scene_name), load_reference(scene_name)
    renderer = Renderer(*ref.size, shadows=shadows, near_shadows=option, **settings)
    frame = renderer.render(scene, buffers=["direct", "indirect", "shadow.blocked_lowres"])
    direct, indirect = frame.buffers["direct"][..., :3], frame.buffers["indirect"][..., :3]
    result = fc.measure(direct, indirect, ref, scene)
    near = near_segments(renderer)
    blocked = []
    for _ in range(frames):
        f = renderer.render(scene)
        blocked.append(f.timings["blocked"])
    return {"scene": scene_name, "option": option, "units": NEAR_SHADOW_UNITS[option],
            "_indirect": indirect.astype(np.float64), "_valid": ref.valid,
            "_blocked": frame.buffers["shadow.blocked_lowres"][..., :3].astype(np.float64),
            "segments": int(frame.stats["segments_traced"]), "near_segments": near,
            "blocked_ms": blocked, "indirect_rel_rmse": result["indirect_rel_rmse"],
            "share": {k: result["indirect_share"][k] for k in ("whole", *fc.THIRDS)},
            "regions": {k: v for k, v in result["indirect_share"].items()
                        if k not in ("whole", *fc.THIRDS)}}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--options", default=",".join(NEAR_SHADOWS))
    p.add_argument("--scenes", default="cornell,occluder")
    p.add_argument("--shadows", default="grid")
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--shadow-scale", type=float, default=0.25,
                   help="the blocked IL's resolution (1: 16× the default's segments, for timings "
                        "above lavapipe's noise; the fidelity then is not the default's)")
    p.add_argument("--json")
    a = p.parse_args(argv)
    options, scenes = a.options.split(","), a.scenes.split(",")
    rows: dict[tuple, dict] = {}
    started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    loads = []
    for _ in range(a.rounds):
        for scene_name in scenes:
            for option in options:
                loads.append(open("/proc/loadavg").read().split()[0])
                r = measure(scene_name, option, a.shadows, a.frames, shadow_scale=a.shadow_scale)
                key = (scene_name, option)
                base = rows.get((scene_name, options[0]), r)
                # against the first option (all: every kernel VPL traced): what the option
                # itself changes, free of the reference's noise and the gather's own error
                valid = r["_valid"]
                r["vs_first"] = {
                    "indirect_rel_diff": float(np.sqrt(
                        ((r["_indirect"] - base["_indirect"])[valid] ** 2).sum()
                        / (base["_indirect"][valid] ** 2).sum())),
                    "blocked_ratio": float(r["_blocked"].sum() / base["_blocked"].sum()),
                    "blocked_rel_diff": float(np.sqrt(((r["_blocked"] - base["_blocked"]) ** 2).sum()
                                                      / (base["_blocked"] ** 2).sum()))}
                if key in rows:
                    rows[key]["blocked_ms"] += r["blocked_ms"]
                else:
                    rows[key] = r
                print(f"{scene_name:9s} {option:15s} segments {r['segments']:7d} near "
                      f"{r['near_segments']} blocked ms {statistics.median(r['blocked_ms']):7.2f} "
                      f"rmse {r['indirect_rel_rmse']:.4f} thirds "
                      + " ".join(f"{r['share'][t]:.3f}" for t in fc.THIRDS)
                      + " vs first: image {indirect_rel_diff:.4f} blocked {blocked_ratio:.4f} "
                        "blocked diff {blocked_rel_diff:.4f}".format(**r["vs_first"]), flush=True)
    out = {"started": started, "finished": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
           "revision": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                      text=True).stdout.strip(),
           "dirty": bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                        capture_output=True, text=True).stdout.strip()),
           "machine": platform.node(), "load_1min": loads, "shadows": a.shadows,
           "shadow_scale": a.shadow_scale,
           "frames": a.frames, "rounds": a.rounds,
           "rows": [{**{k: v for k, v in r.items() if not k.startswith("_")},
                     "blocked_ms_median": statistics.median(r["blocked_ms"])}
                    for r in rows.values()]}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
