"""Markdown tables from a folder of gpu_targets.sh results (the unpacked results.tar.gz), so a
GPU run's figures can be read against the issues' targets the minute they come back.

    python benchmarks/targets_report.py DIR [> report.md]

Bench files (`python -m wgpu_il.bench ... --out`) give one row per configuration: GPU frame ms
(median of the timestamp sums), GPU-time FPS, the pipelined loop's wall-clock FPS and its ratio
to GPU FPS (issue 14's ≥ 0.85), Python CPU ms per frame (≤ 0.7), and the passes that the
issues' targets name. Other benchmark files (light_cost, structure_views, viewer_present,
batch_throughput) print their rows' scalar fields as they are.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

# passes the open issues' targets name (issue 13: IL + upsampling, the direct shadow map;
# issue 16: the BVH build and the traced direct shadows)
NAMED_PASSES = ("shadow_map", "indirect", "far_field", "upsample", "far_upsample", "bvh_build",
                "bvh_refit", "grid_build", "blocked", "direct_traced")


def median(stat) -> float | None:
    return stat.get("median") if isinstance(stat, dict) else stat


def fmt(value, digits=3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}" if abs(value) < 1000 else f"{value:,.0f}"
    return str(value)


def varied_settings(rows) -> list[str]:
    """Settings that differ between the rows (what each row is)."""
    keys = sorted({k for r in rows for k in r.get("settings", {})})
    return [k for k in keys if k not in ("width", "height") and
            len({json.dumps(r.get("settings", {}).get(k)) for r in rows}) > 1]


def bench_table(doc) -> list[str]:
    rows = doc["results"]
    varied = varied_settings(rows)
    passes = [p for p in NAMED_PASSES if any(p in r.get("passes", {}) for r in rows)]
    head = (["scene", "size"] + varied + ["GPU ms", "GPU FPS", "piped GPU FPS", "real FPS",
                                          "real/GPU", "CPU ms"]
            + [f"{p} ms" for p in passes] + ["G seg/s"])
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        # the bench's own figures: frame_ms (first to last timestamp of a frame) and, in the
        # pipelined loop, its GPU FPS, wall-clock FPS and their ratio (measure.py)
        gpu_ms = median(r.get("frame_ms"))
        piped = r.get("pipelined") or {}
        real = piped.get("wall_fps")
        seg = r.get("segments_traced_per_s")
        cells = ([r.get("scene_spec", r.get("scene")), f"{r.get('width')}×{r.get('height')}"]
                 + [fmt(r.get("settings", {}).get(k)) for k in varied]
                 + [fmt(gpu_ms), fmt(r.get("fps"), 0), fmt(piped.get("gpu_fps"), 0),
                    fmt(real, 0), fmt(piped.get("wall_over_gpu_fps"), 2),
                    fmt(median(piped.get("cpu_ms") or r.get("cpu_ms")), 2)]
                 + [fmt(median(r.get("passes", {}).get(p))) for p in passes]
                 + [fmt(seg / 1e9 if seg else None, 2)])
        out.append("| " + " | ".join(cells) + " |")
    return out


def scalar_rows(rows) -> list[str]:
    keys = [k for k in dict.fromkeys(k for r in rows for k in r)
            if all(not isinstance(r.get(k), (dict, list)) for r in rows)]
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(fmt(r.get(k)) for k in keys) + " |" for r in rows]
    return out


def report(folder: Path) -> str:
    lines = [f"# GPU targets: {folder}", ""]
    for path in sorted(folder.glob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            lines += [f"## {path.name}", "", f"unreadable: {error}", ""]
            continue
        device = doc.get("device", {})
        if isinstance(device, dict):
            device = f"{device.get('adapter', '?')} ({device.get('backend', '?')})"
        revision = doc.get("git", doc.get("revision", "?"))
        if isinstance(revision, dict):
            revision = revision.get("commit", revision.get("revision", revision))
        lines += [f"## {path.name}", "", f"device: {device}; revision {revision}", ""]
        if isinstance(doc.get("results"), list) and doc["results"] and "passes" in doc["results"][0]:
            lines += bench_table(doc)
        elif isinstance(doc.get("rows"), list) and doc["rows"]:
            lines += scalar_rows(doc["rows"])
        else:
            scalars = {k: v for k, v in doc.items() if not isinstance(v, (dict, list))}
            lines += [f"- {k}: {fmt(v)}" for k, v in scalars.items()]
        lines.append("")
    for log in sorted(folder.glob("log-*.txt")):
        steps = [x for x in log.read_text().splitlines() if x.startswith("=== ")]
        lines += [f"## {log.name} (steps)", "", "```", *steps, "```", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: python benchmarks/targets_report.py RESULTS_DIR", file=sys.stderr)
        return 1
    print(report(Path(argv[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
