"""What the shared trace budget (wgpu_il/lights/trace_budget.py) costs in fidelity and saves in
segments: for each of light_cost.py's light sets, the frame traced per light and shared,
against the same frame with every VPL traced (trace_budget per-light, far_shadow_stride 1,
near_shadows "all"): traced segments, each view's thinning, and the indirect image's relative
RMSE and energy against that exact trace.

    python benchmarks/trace_budget_fidelity.py [--size 128x128] [--variants spot,...]
        [--out benchmarks/results/trace-budget.json]

Segments are counted, not timed: run it on any adapter (lavapipe included); the time they take
is light_cost.py's (--trace-budget shared,per-light) on a GPU.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from light_cost import light_variants  # noqa: E402

from wgpu_il.bench.options import parse_sizes  # noqa: E402
from wgpu_il.bench.provenance import device_info, git_revision, host_info, write_json  # noqa: E402

#: every VPL traced: what the thinned traces estimate
EXACT = dict(trace_budget="per-light", far_shadow_stride=1, near_shadows="all")


def frame(scene, size, **settings):
    from wgpu_il import Renderer

    r = Renderer(*size, il="hybrid", shadows="grid", **settings)
    f = r.render(scene, buffers=("indirect",))
    return f, [c.trace_thinning for c in r._frame_lights]


def compare(ours, truth) -> dict:
    a, b = ours.buffers["indirect"][..., :3], truth.buffers["indirect"][..., :3]
    return {"segments": int(ours.stats["segments_traced"]),
            "indirect_rel_rmse": float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2))),
            "indirect_energy": float(a.sum() / b.sum())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="128x128")
    parser.add_argument("--variants", default="spot,spot+spot,point,cornell4")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "trace-budget.json"))
    args = parser.parse_args(argv)
    size, = parse_sizes(args.size)
    variants = light_variants()
    rows = []
    for name in args.variants.split(","):
        scene = variants[name]
        exact, _ = frame(scene, size, **EXACT)
        row = {"variant": name, "exact_segments": int(exact.stats["segments_traced"])}
        for budget in ("per-light", "shared"):
            ours, thinning = frame(scene, size, trace_budget=budget)
            row[budget] = {**compare(ours, exact), "thinning": thinning}
        rows.append(row)
        p, s = row["per-light"], row["shared"]
        print(f"{name:<10} exact {row['exact_segments']:>8}  per-light {p['segments']:>8} "
              f"rel {p['indirect_rel_rmse']:.4f} energy {p['indirect_energy']:.4f}  shared "
              f"{s['segments']:>8} ({s['segments'] / p['segments']:.2f}×) rel "
              f"{s['indirect_rel_rmse']:.4f} energy {s['indirect_energy']:.4f} "
              f"thinning {s['thinning']}", flush=True)
    from wgpu_il.gpu.device import get_gpu

    write_json({"benchmark": "trace_budget_fidelity", "argv": sys.argv[1:], **git_revision(),
                "host": host_info(), "device": device_info(get_gpu()), "size": list(size),
                "rows": rows}, args.out)


if __name__ == "__main__":
    main()
