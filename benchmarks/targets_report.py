"""Verdicts and tables from a folder of gpu_targets.sh results (the unpacked results.tar.gz), so
a GPU run's figures can be read against the issues' targets the minute they come back.

    python benchmarks/targets_report.py DIR [> report.md]

First a verdict per target of issues 13-17 (PASS, FAIL, or MISSING when the figure is not in the
folder: a target never passes without its figure), each with the figure, the limit and the file
and row it was read from; a verdict whose figure was measured off the target's conditions (not
an H100, not 1280×1024, fewer than 300 pipelined frames) says so. Then a table per file:
bench files (`python -m wgpu_il.bench ... --out`) one row per configuration (GPU frame ms,
GPU-time FPS, the pipelined loop's wall-clock FPS and its ratio to GPU FPS, Python CPU ms per
frame, the passes the targets name), light_cost.py's rows and derived ratios per shadow mode,
viewer_present.py's FPS per present path, batch_throughput.py's rates, and the scalar fields of
any other file's rows.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

#: passes the open issues' targets name (issue 13: IL + upsampling, the direct shadow map;
#: issue 16: the BVH build, whose timestamp also times a refit, and the (traced) direct light)
NAMED_PASSES = ("shadow_map", "direct", "indirect", "far_field", "upsample", "far_upsample",
                "bvh_build", "grid_build", "blocked")
#: the passes that make up "IL + upsampling" (wgpu_il.bench.report.IL_PASSES, summed where present)
IL_PASSES = ("vpl_map", "indirect", "upsample", "far_vpl_map", "far_field", "far_upsample")
TARGET_SIZE = (1280, 1024)
TARGET_DEVICE = "H100"
#: issue 14: the wall-clock FPS is measured over at least this many pipelined frames
MIN_PIPELINED = 300
#: issue 16: "the Cornell box no slower than with today's grid", within the run-to-run spread
#: of two configurations' medians
NO_SLOWER = 1.05
#: issue 13: "today's kernel + grid frame" when the folder has none of that scene (H100,
#: 1280×1024, K = 15: benchmarks/results/h100-final.json, the run the issue quotes)
FILED_KERNEL_GRID_MS = {"cornell": 1.996, "occluder": 1.441, "atrium@100k": 11.974}


def median(stat) -> float | None:
    return stat.get("median") if isinstance(stat, dict) else stat


def fmt(value, digits=3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.{digits}f}" if abs(value) < 1000 else f"{value:,.0f}"
    return str(value)


# ----------------------------------------------------------------------------- verdicts


@dataclass
class Verdict:
    """One target: `figure` against `limit` (at most with kind "max", at least with "min")."""

    issue: int
    target: str
    source: str
    figure: float | None
    limit: float
    kind: str = "max"
    #: what differs from the target's conditions ("" if nothing): such a verdict is indicative
    off_target: str = ""

    @property
    def status(self) -> str:
        if self.figure is None or not math.isfinite(self.figure):
            return "MISSING"
        ok = self.figure <= self.limit if self.kind == "max" else self.figure >= self.limit
        return "PASS" if ok else "FAIL"

    def row(self) -> str:
        status = f"**{self.status}**"
        if self.off_target and self.status != "MISSING":
            status += f" (off target: {self.off_target})"
        sign = "≤" if self.kind == "max" else "≥"
        return (f"| {self.issue} | {self.target} | {fmt(self.figure)} | {sign} {fmt(self.limit)} "
                f"| {status} | {self.source} |")


def adapter(doc) -> str:
    device = doc.get("device", {}) if isinstance(doc, dict) else {}
    return str(device.get("adapter", device)) if isinstance(device, dict) else str(device)


def conditions(doc, size=None, pipelined=None, frames_are="pipelined frames") -> str:
    """What of the target's conditions (an H100, 1280×1024, ≥ 300 pipelined frames) the
    measurement lacks: "" when it has them all."""
    off = []
    name = adapter(doc)
    if TARGET_DEVICE not in name:
        off.append(name or "unknown device")
    if size is not None and tuple(size) != TARGET_SIZE:
        off.append(f"{size[0]}×{size[1]}")
    if pipelined is not None and pipelined < MIN_PIPELINED:
        off.append(f"{pipelined} {frames_are}")
    return ", ".join(off)


def bench_rows(doc, scene=None, **settings) -> list[dict]:
    """The successful results of a bench file for `scene` whose settings have these values."""
    if not isinstance(doc, dict) or not isinstance(doc.get("results"), list):
        return []
    return [r for r in doc["results"] if "error" not in r
            and (scene is None or r.get("scene_spec", r.get("scene")) == scene)
            and all(r.get("settings", {}).get(k) == v for k, v in settings.items())]


def first(rows):
    return rows[0] if rows else None


def pass_ms(row, name) -> float | None:
    return median((row or {}).get("passes", {}).get(name)) if row else None


def frame_ms(row) -> float | None:
    return median(row.get("frame_ms")) if row else None


def ratio(a, b) -> float | None:
    return a / b if a is not None and b else None


def label(file, row, *keys) -> str:
    if row is None:
        return f"{file}: no such row"
    s = row.get("settings", {})
    return f"{file}: {row.get('scene_spec', row.get('scene'))} " + " ".join(
        f"{k}={s.get(k)}" for k in keys)


def row_conditions(doc, row, pipelined=False) -> str:
    if row is None:
        return ""
    frames = (row.get("pipelined") or {}).get("frames") if pipelined else None
    return conditions(doc, (row.get("width"), row.get("height")), frames)


def issue13(docs) -> list[Verdict]:
    out = []
    fl = docs.get("frameloop.json")
    for scene in ("cornell", "atrium@100k"):
        off = first(bench_rows(fl, scene, il="hybrid", shadows="off"))
        il = None
        if off is not None:
            parts = [pass_ms(off, p) for p in IL_PASSES if pass_ms(off, p) is not None]
            il = sum(parts) if parts else None
        out.append(Verdict(13, f"{scene}: the default frame's IL + upsampling, no shadows (ms)",
                           label("frameloop.json", off, "il", "shadows"), il, 0.6,
                           off_target=row_conditions(fl, off)))
        hybrid = first(bench_rows(fl, scene, il="hybrid", shadows="grid"))
        kernel = first(bench_rows(fl, scene, il="kernel", shadows="grid"))
        out.append(Verdict(13, f"{scene}: hybrid + grid frame / kernel + grid frame",
                           label("frameloop.json", hybrid, "il", "shadows") + " / kernel",
                           ratio(frame_ms(hybrid), frame_ms(kernel)), 1.5,
                           off_target=row_conditions(fl, hybrid)))
        if scene == "cornell":
            out.append(Verdict(13, f"{scene}: direct shadow map (ms)",
                               label("frameloop.json", off, "il", "shadows", "shadow_map_size"),
                               pass_ms(off, "shadow_map"), 0.15,
                               off_target=row_conditions(fl, off)))
    # the default frame (shadows auto) at each far-field shadow stride, if measured, against
    # the same run's kernel + grid frame, else the one the issue was filed with
    default = docs.get("issue13-default.json")
    for row in bench_rows(default, shadows="auto"):
        scene = row.get("scene_spec")
        kernel = first(bench_rows(fl, scene, il="kernel", shadows="grid"))
        baseline, against = frame_ms(kernel), "frameloop.json kernel + grid"
        off = row_conditions(default, row)
        if baseline is None and scene in FILED_KERNEL_GRID_MS:
            baseline = FILED_KERNEL_GRID_MS[scene]
            against = f"h100-final.json kernel + grid {baseline} ms"
        out.append(Verdict(13, f"{scene}: default frame (shadows auto) / kernel + grid frame",
                           label("issue13-default.json", row, "far_shadow_stride")
                           + f" / {against}", ratio(frame_ms(row), baseline), 1.5,
                           off_target=off))
    return out


def issue14(docs) -> list[Verdict]:
    out = []
    fl = docs.get("frameloop.json")
    for scene in ("cornell", "atrium@100k"):
        for shadows in ("off", "grid"):
            row = first(bench_rows(fl, scene, il="hybrid", shadows=shadows))
            piped = (row or {}).get("pipelined") or {}
            where = label("frameloop.json", row, "il", "shadows")
            off = row_conditions(fl, row, pipelined=True)
            out.append(Verdict(14, f"{scene}, shadows {shadows}: wall-clock FPS / GPU-time FPS",
                               where, piped.get("wall_over_gpu_fps"), 0.85, "min", off))
            out.append(Verdict(14, f"{scene}, shadows {shadows}: Python CPU ms per frame",
                               where, median(piped.get("cpu_ms")), 0.7, "max", off))
    viewer = docs.get("viewer-present.json")
    size = ((viewer or {}).get("settings") or {}).get("size")
    frames = ((viewer or {}).get("settings") or {}).get("frames")
    results = {r.get("shadows"): r for r in (viewer or {}).get("results", [])
               if isinstance(r, dict)}
    for shadows in ("off", "grid"):
        texture = (results.get(shadows) or {}).get("texture") or {}
        out.append(Verdict(14, f"viewer, shadows {shadows}: present path FPS / bench wall FPS",
                           f"viewer-present.json: shadows={shadows} texture"
                           if texture else "viewer-present.json: no such row",
                           texture.get("over_bench_wall_fps"), 0.8, "min",
                           conditions(viewer, size, frames, "frames") if viewer else ""))
    return out


def issue15(docs) -> list[Verdict]:
    doc = docs.get("light-cost.json")
    results = (doc or {}).get("results")
    results = results if isinstance(results, dict) else {}
    off = conditions(doc, (doc or {}).get("size")) if doc else ""
    out = []
    for shadows in dict.fromkeys(["grid", *results]):
        derived = (results.get(shadows) or {}).get("derived") or {}
        where = (f"light-cost.json: shadows={shadows}" if shadows in results
                 else "light-cost.json: no such row")
        if shadows == "grid":
            out.append(Verdict(15, "cornell4 (2 spots, point, sun), grid shadows: GPU-time FPS",
                               where, derived.get("cornell4_gpu_fps"), 200.0, "min", off))
        out.append(Verdict(15, f"shadows {shadows}: an extra spot's cost / the single spot's, "
                               "above the G-buffer", where,
                           derived.get("extra_spot_over_single"), 0.6, "max", off))
        out.append(Verdict(15, f"shadows {shadows}: a point light's cost / a spot's, above the "
                               "G-buffer", where, derived.get("point_over_spot"), 2.5, "max", off))
    return out


def issue16(docs) -> list[Verdict]:
    out = []
    curve = docs.get("bvh-curve.json")
    for scene, fps in (("atrium@100k", 300.0), ("atrium@1M", 100.0)):
        row = first(bench_rows(curve, scene, shadows="bvh"))
        where = label("bvh-curve.json", row, "il", "shadows")
        off = row_conditions(curve, row)
        out.append(Verdict(16, f"{scene}, BVH indirect shadows: GPU-time FPS", where,
                           (row or {}).get("fps"), fps, "min", off))
        seg = (row or {}).get("segments_traced_per_s")
        out.append(Verdict(16, f"{scene}, BVH: G segments/s", where,
                           seg / 1e9 if seg else None, 2.0, "min", off))
    refit = docs.get("bvh-refit-direct.json")
    build = first(bench_rows(refit, "atrium@1M", shadows="bvh", bvh_refit=False))
    source, build_doc = "bvh-refit-direct.json", refit
    if build is None:  # the curve's BVH row builds in full every frame too
        build = first(bench_rows(curve, "atrium@1M", shadows="bvh", bvh_refit=False))
        source, build_doc = "bvh-curve.json", curve
    out.append(Verdict(16, "atrium@1M: per-frame BVH build (ms)",
                       label(source, build, "bvh_refit"), pass_ms(build, "bvh_build"), 1.0,
                       off_target=row_conditions(build_doc, build)))
    # a refit is timed under the build pass's name (passes/structures/bvh.py BvhStructure.record)
    refit_row = first(bench_rows(refit, "atrium@1M", shadows="bvh", bvh_refit=True))
    out.append(Verdict(16, "atrium@1M: per-frame BVH refit (ms)",
                       label("bvh-refit-direct.json", refit_row, "bvh_refit"),
                       pass_ms(refit_row, "bvh_build"), 0.3,
                       off_target=row_conditions(refit, refit_row)))
    traced = first(bench_rows(refit, "cornell", direct_shadows="traced"))
    out.append(Verdict(16, "cornell: traced direct shadows, the direct pass (ms)",
                       label("bvh-refit-direct.json", traced, "shadows", "direct_shadows"),
                       pass_ms(traced, "direct"), 0.5,
                       off_target=row_conditions(refit, traced)))
    # the Cornell box with the BVH against the grid: one run's rows where there is one
    views = docs.get("structures-cornell.json")
    bvh, grid, where = (first(bench_rows(views, "cornell", shadows="bvh")),
                        first(bench_rows(views, "cornell", shadows="grid")),
                        "structures-cornell.json")
    if bvh is None or grid is None:
        bvh = first(bench_rows(refit, "cornell", shadows="bvh", bvh_refit=False,
                               direct_shadows="map"))
        grid = first(bench_rows(docs.get("frameloop.json"), "cornell",
                                il=(bvh or {}).get("settings", {}).get("il", "kernel"),
                                shadows="grid"))
        where = "bvh-refit-direct.json / frameloop.json"
    out.append(Verdict(16, "cornell: frame with the BVH / frame with the grid",
                       f"{where}: cornell bvh / grid" if bvh and grid else f"{where}: no such rows",
                       ratio(frame_ms(bvh), frame_ms(grid)), NO_SLOWER,
                       off_target=row_conditions(views if where.startswith("structures")
                                                 else refit, bvh)))
    return out


def issue17(docs) -> list[Verdict]:
    doc = docs.get("batch-1000.json")
    single = (doc or {}).get("single_renderer") or {}
    piped = (single.get("pipelined") or {}).get("frames_per_second")
    batch = next((b for b in (doc or {}).get("batch", []) if b.get("workers") == 1), {})
    settings = (doc or {}).get("settings") or {}
    off = ""
    if doc:
        off = conditions({"device": {"adapter": doc.get("device", "")}})
        if (settings.get("width"), settings.get("height")) != (512, 512):
            off = ", ".join(x for x in (off, f"{settings.get('width')}×{settings.get('height')}")
                            if x)
        if doc.get("jobs") != 1000:
            off = ", ".join(x for x in (off, f"{doc.get('jobs')} jobs") if x)
    return [Verdict(17, "batch jobs/s (1 worker, files written) / one renderer's pipelined "
                        "frames/s", "batch-1000.json: workers=1 / single_renderer.pipelined"
                    if batch and piped else "batch-1000.json: no pipelined baseline or batch row",
                    ratio(batch.get("jobs_per_second"), piped), 0.9, "min", off)]


def verdicts(docs) -> list[Verdict]:
    return [v for check in (issue13, issue14, issue15, issue16, issue17) for v in check(docs)]


def verdict_table(found: list[Verdict]) -> list[str]:
    counts = {s: sum(v.status == s for v in found) for s in ("PASS", "FAIL", "MISSING")}
    lines = ["## Verdicts", "", ", ".join(f"{n} {s}" for s, n in counts.items()), "",
             "| issue | target | figure | limit | verdict | from |", "|---|---|---:|---:|---|---|"]
    return lines + [v.row() for v in found] + [""]


# ----------------------------------------------------------------------------- tables


def varied_settings(rows) -> list[str]:
    """Settings that differ between the rows (what each row is)."""
    keys = sorted({k for r in rows for k in r.get("settings", {})})
    return [k for k in keys if k not in ("width", "height") and
            len({json.dumps(r.get("settings", {}).get(k)) for r in rows}) > 1]


def bench_table(doc) -> list[str]:
    rows = [r for r in doc["results"] if "error" not in r]
    failed = [r for r in doc["results"] if "error" in r]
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
    out += [f"- FAILED {r.get('scene_spec')} {r.get('width')}×{r.get('height')}: {r['error']}"
            for r in failed]
    return out


def scalar_rows(rows) -> list[str]:
    keys = [k for k in dict.fromkeys(k for r in rows for k in r)
            if all(not isinstance(r.get(k), (dict, list)) for r in rows)]
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(fmt(r.get(k)) for k in keys) + " |" for r in rows]
    return out


def light_cost_table(doc) -> list[str]:
    """light_cost.py: per shadow mode, each variant's frame and its derived ratios."""
    out = []
    for shadows, part in doc["results"].items():
        rows = [{"shadows": shadows, **{k: v for k, v in r.items() if k != "pipelined"},
                 "wall FPS": (r.get("pipelined") or {}).get("wall_fps")}
                for r in part.get("rows", [])]
        out += scalar_rows(rows) if rows else []
        out += ["", f"derived ({shadows}): " + ", ".join(
            f"{k} {fmt(v)}" for k, v in (part.get("derived") or {}).items()), ""]
    return out


def viewer_table(doc) -> list[str]:
    """viewer_present.py: the bench's wall FPS and each present path's, with their ratio."""
    out = ["| shadows | bench wall FPS | path | wall FPS | / bench | HUD FPS |",
           "|---|---:|---|---:|---:|---:|"]
    for r in doc["results"]:
        bench = (r.get("bench") or {}).get("wall_fps")
        for path, m in r.items():
            if isinstance(m, dict) and path != "bench":
                out.append(f"| {r.get('shadows')} | {fmt(bench, 1)} | {path} | "
                           f"{fmt(m.get('wall_fps'), 1)} | {fmt(m.get('over_bench_wall_fps'), 2)} "
                           f"| {fmt(m.get('hud_fps'), 1)} |")
    return out


def batch_table(doc) -> list[str]:
    """batch_throughput.py: one renderer (render() loop, pipelined loop) and the batch."""
    single = doc.get("single_renderer") or {}
    piped = single.get("pipelined") or {}
    out = [f"- {doc.get('jobs')} jobs, outputs {', '.join(doc.get('outputs', []))}",
           f"- one renderer, render() loop: {fmt(single.get('frames_per_second'), 2)} frames/s",
           f"- one renderer, pipelined loop: {fmt(piped.get('frames_per_second'), 2)} frames/s"]
    for b in doc.get("batch", []):
        out.append(f"- batch, {b.get('workers')} worker(s): {fmt(b.get('jobs_per_second'), 2)} "
                   f"jobs/s ({b.get('done')} done, {b.get('failed')} failed)")
    return out


def file_table(doc) -> list[str]:
    results = doc.get("results")
    if isinstance(results, list) and results and any("passes" in r for r in results):
        return bench_table(doc)
    if doc.get("benchmark") == "light_cost" and isinstance(results, dict):
        return light_cost_table(doc)
    if str(doc.get("schema", "")).startswith("wgpu_il.viewer_present"):
        return viewer_table(doc)
    if str(doc.get("schema", "")).startswith("wgpu_il.batch-benchmark"):
        return batch_table(doc)
    if isinstance(doc.get("rows"), list) and doc["rows"]:
        return scalar_rows(doc["rows"])
    if isinstance(results, list) and results:
        return bench_table(doc)  # a bench file whose every configuration failed
    return [f"- {k}: {fmt(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))]


def load(folder: Path) -> tuple[dict, dict]:
    """name → document of every readable JSON file, and name → error of the others."""
    docs, errors = {}, {}
    for path in sorted(folder.glob("*.json")):
        try:
            docs[path.name] = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            errors[path.name] = str(error)
    return docs, errors


def report(folder: Path) -> str:
    docs, errors = load(folder)
    lines = [f"# GPU targets: {folder}", ""] + verdict_table(verdicts(docs))
    for name in sorted([*docs, *errors]):
        if name in errors:
            lines += [f"## {name}", "", f"unreadable: {errors[name]}", ""]
            continue
        doc = docs[name]
        revision = doc.get("git", doc.get("revision", "?"))
        if isinstance(revision, dict):
            revision = revision.get("commit", revision.get("revision", revision))
        lines += [f"## {name}", "", f"device: {adapter(doc)}; revision {revision}", ""]
        lines += file_table(doc) + [""]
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
