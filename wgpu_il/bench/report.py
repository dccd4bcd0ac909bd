"""`wgpu-il bench --report`: result files → REPORT.md (a table per result, the talk's figures
side by side) and PNG plots of time per pass against resolution, kernel size and triangles."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ..errors import SettingsError, WgpuIlError
from ..output.files import atomic_path, make_folder
from ..settings import RenderSettings

SCHEMA = "wgpu_il.bench/1"
#: The talk's reported figures (Gruen & Thibieroz, "OIT and Indirect Illumination using DX11
#: Linked Lists", GDC 2010; AMD Radeon HD 5970, 1280×1024, 15×15 kernel).
TALK = {
    "source": "Gruen & Thibieroz, GDC 2010",
    "gpu": "AMD Radeon HD 5970",
    "width": 1280, "height": 1024, "kernel": 15,
    "fps": 280.0,                  # without indirect shadows
    "il_upsample_ms": 2.5,         # IL pass + bilateral upsampling
    "fps_shadows": 70.0,           # with indirect shadows
    "ray_cast_ms": 9.0,            # indirect-shadow ray casting
    "rays_per_s": 300e6,
}
#: passes that make up "IL + upsampling" (summed where present)
IL_PASSES = ("vpl_map", "indirect", "upsample", "far_vpl_map", "far_field", "far_upsample")
#: the report flags results whose passes add up to less than (1 − this) of the frame time
GAP_WARNING = 0.25
BENCH_EXTRA_HINT = "pip install 'wgpu_il[bench]'"

def load_results(paths) -> list[dict]:
    docs = []
    for p in paths:
        p = Path(p)
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SettingsError(f"--report: {p} does not exist") from None
        except (OSError, ValueError) as e:
            raise SettingsError(f"--report: {p} is not a readable JSON file: {e}") from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
            raise SettingsError(f"--report: {p} is not a wgpu-il bench result (schema "
                                f"{doc.get('schema') if isinstance(doc, dict) else None!r}, "
                                f"expected {SCHEMA!r})")
        doc["_path"] = str(p)
        docs.append(doc)
    return docs


def _rows(docs) -> list[dict]:
    rows = []
    for doc in docs:
        dev = doc.get("device", {})
        device = f"{dev.get('adapter', '?')} ({dev.get('backend', '?')})"
        for r in doc.get("results", []):
            if "error" in r:
                continue
            s = r["settings"]
            rows.append({**r, "device": device, "file": Path(doc["_path"]).name,
                         "size": (r["width"], r["height"]), "pixels": r["width"] * r["height"],
                         "kernel": s.get("kernel"), "shadows": s.get("shadows"),
                         "rsm": s.get("rsm_size"),
                         "other": tuple(sorted((k, v) for k, v in s.items() if k not in (
                             "width", "height", "kernel", "shadows", "rsm_size")))})
    return rows


def _fmt_load(host) -> str:
    start, end = host.get("load_average"), host.get("load_average_end")
    if not start:
        return "unknown"
    return f"{start[0]:g}" + (f" → {end[0]:g}" if end else "") + " (1 min)"


def _fmt_ms(v) -> str:
    if v is None:
        return "–"
    return f"{v:.3f}" if v < 10 else f"{v:.1f}" if v < 1000 else f"{v:.0f}"


def fmt_rate(v) -> str:
    """A rate with an SI prefix: 3.1e12 → "3.1 T"."""
    if not v:
        return "–"
    for scale, prefix in ((1e12, "T"), (1e9, "G"), (1e6, "M"), (1e3, "k")):
        if v >= scale:
            return f"{v / scale:.3g} {prefix}"
    return f"{v:.3g}"


def _pass_order(rows) -> list[str]:
    return list(dict.fromkeys(n for r in rows for n in r["passes"]))


def _il_ms(r) -> float | None:
    vals = [r["passes"][n]["median"] for n in IL_PASSES if r["passes"].get(n)]
    return sum(vals) if vals else None


def _varying_settings(rows) -> list[str]:
    keys = sorted({k for r in rows for k, _ in r["other"]})
    return [k for k in keys if len({dict(r["other"]).get(k) for r in rows}) > 1]


def _unreliable(r) -> bool:
    """The passes of this result add up to much less than its frame: per-pass times (and rates
    derived from them) are not trustworthy on its device."""
    return bool(r.get("passes_sum_ms") and r.get("frame_ms")
                and r["passes_sum_ms"]["median"] < (1 - GAP_WARNING) * r["frame_ms"]["median"])


def _mark(text: str, r) -> str:
    return text + DAGGER if text != "–" and _unreliable(r) else text

DAGGER = "†"

def _real_fps(r) -> str:
    """Frames in flight per wall second, with its share of the GPU-time FPS ("–" for results
    made before the pipelined measurement)."""
    piped = r.get("pipelined")
    if not piped or not piped.get("wall_fps"):
        return "–"
    ratio = piped.get("wall_over_gpu_fps")
    return f"{piped['wall_fps']:.1f}" + (f" ({ratio:.2f})" if ratio else "")


def _table(rows) -> list[str]:
    passes = _pass_order(rows)
    varying = _varying_settings(rows)
    head = (["device", "scene", "triangles", "size", "K", "RSM", "shadows"] + varying
            + [f"{p} ms" for p in passes]
            + ["frame ms (p10–p90)", "FPS", "real FPS", "CPU ms", "wall ms", "VPL evals/s",
               "segments/s", "GPU MiB"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        other = dict(r["other"])
        f = r["frame_ms"]
        frame = f"{_fmt_ms(f['median'])} ({_fmt_ms(f['p10'])}–{_fmt_ms(f['p90'])})" if f else "–"
        cells = ([r["device"], r["scene_spec"], f"{r['triangles']:,}", f"{r['width']}×{r['height']}",
                  str(r["kernel"]), str(r["rsm"]), str(r["shadows"])]
                 + [str(other.get(k)) for k in varying]
                 + [_mark(_fmt_ms(r["passes"][p]["median"]), r) if r["passes"].get(p) else "–"
                    for p in passes]
                 + [frame, f"{r['fps']:.1f}" if r.get("fps") else "–", _real_fps(r),
                    _fmt_ms(r["cpu_ms"]["median"]),
                    _fmt_ms(r["wall_ms"]["median"]),
                    _mark(fmt_rate(r.get("vpl_evaluations_per_s")), r),
                    _mark(fmt_rate(r.get("segments_traced_per_s")), r),
                    f"{r['gpu_memory']['peak_bytes'] / 2**20:.1f}"])
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _nearest(rows, width, height, kernel):
    """Rows at (width×height, K) if any; else those of the nearest size and kernel."""
    def distance(r):
        return (abs(math.log(r["pixels"] / (width * height))), abs(r["kernel"] - kernel))

    if not rows:
        return [], False
    best = min(map(distance, rows))
    return [r for r in rows if distance(r) == best], best == (0.0, 0)


def _talk_section(rows) -> list[str]:
    t = TALK
    lines = [f"## Side by side with the talk ({t['source']}, {t['gpu']}, {t['width']}×{t['height']}, "
             f"K = {t['kernel']})", "",
             "The talk's figures are as reported; ours are medians of GPU timestamps. The talk "
             "traces far fewer rays per frame than ½ res × K² (≈ 2.7 M rays a frame at its "
             "figures), so our segment rates count what we trace. IL + upsampling sums the "
             f"passes {', '.join(IL_PASSES)} where present.", "",
             "| source | config | FPS | IL + upsampling ms | FPS with indirect shadows "
             "| ray casting ms | rays (segments)/s |", "|---|---|---|---|---|---|---|",
             f"| talk: {t['gpu']} | {t['width']}×{t['height']}, K={t['kernel']} | ~{t['fps']:.0f} "
             f"| ~{t['il_upsample_ms']} | ~{t['fps_shadows']:.0f} | ~{t['ray_cast_ms']:.0f} "
             f"| ~{t['rays_per_s'] / 1e6:.0f} M |"]
    groups = {}
    for r in rows:
        groups.setdefault((r["device"], r["scene_spec"]), []).append(r)
    defaults = dataclasses.asdict(RenderSettings())

    def changed(r):  # settings off their defaults: a sweep's other points (grid=4, …) come last
        return sum(defaults.get(k, v) != v for k, v in r["other"])

    for (device, spec), rs in groups.items():
        rs = sorted(rs, key=changed)  # stable: the order of the files within equals
        base = [r for r in rs if r["shadows"] == "off" and dict(r["other"]).get("il") != "off"]
        shadowed = [r for r in rs if r["shadows"] != "off"]
        near, exact = _nearest(base or rs, t["width"], t["height"], t["kernel"])
        if not near:
            continue
        r = near[0]
        config = f"{r['width']}×{r['height']}, K={r['kernel']}" + ("" if exact else " (nearest measured)")
        il = _il_ms(r)
        srow = None
        if shadowed:
            same = [s for s in shadowed if s["size"] == r["size"] and s["kernel"] == r["kernel"]]
            srow = (same or _nearest(shadowed, t["width"], t["height"], t["kernel"])[0] or [None])[0]
        trace = None
        if srow and srow.get("segments_pass") and srow["passes"].get(srow["segments_pass"]):
            trace = srow["passes"][srow["segments_pass"]]["median"]
        fps = f"{r['fps']:.1f}" if r.get("fps") else "–"
        sfps = f"{srow['fps']:.1f} ({srow['shadows']})" if srow and srow.get("fps") else "–"
        rate = trace_ms = "–"
        if srow:
            rate = _mark(fmt_rate(srow.get("segments_traced_per_s")), srow)
            trace_ms = _mark(_fmt_ms(trace), srow)
            segments = srow.get("stats", {}).get("segments_traced")
            if _unreliable(srow) and segments and srow.get("frame_ms"):
                # a bound that needs no per-pass attribution: every segment within the frame
                floor = segments / (srow["frame_ms"]["median"] * 1e-3)
                rate += f" (≥ {fmt_rate(floor)} over the whole frame)"
        lines.append(f"| {device} / {spec} ({r['triangles']:,} triangles) | {config} | {fps} "
                     f"| {_mark(_fmt_ms(il), r)} | {sfps} | {trace_ms} | {rate} |")
    if any(_unreliable(r) for r in rows):
        lines += ["", f"{DAGGER} per-pass time (or a rate derived from it) of a result whose passes "
                  f"add up to less than {1 - GAP_WARNING:.0%} of its frame time: not reliable on "
                  "that device (see the note above)."]
    return lines


def _require_matplotlib():
    try:
        import matplotlib
    except ImportError:
        raise WgpuIlError(f"the benchmark report's plots need matplotlib: {BENCH_EXTRA_HINT}") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt

#: preferred reference values when a plot fixes the other axes (the talk's configuration)
_PREFERRED = {"size": (1280, 1024), "kernel": 15, "rsm": 256}

def _reference(rows, field):
    values = [r[field] for r in rows]
    preferred = _PREFERRED.get(field)
    if preferred in values:
        return preferred
    counts = {}
    for v in values:
        counts[v] = counts.get(v, 0) + 1
    return max(counts, key=lambda v: (counts[v], str(v)))


def _sweep_panels(rows, x_field, panel_fields, fixed_fields):
    panels = {}
    for r in rows:
        panels.setdefault(tuple(r[f] for f in panel_fields), []).append(r)
    out = []
    for key, rs in panels.items():
        for f in fixed_fields:
            # hold f at the value with the widest sweep of x (ties: the preferred or commonest
            # value), so that one configuration measured at another size cannot hide a sweep
            ref = _reference(rs, f)
            widest = max(len({r[x_field] for r in rs if r[f] == v}) for v in {r[f] for r in rs})
            if len({r[x_field] for r in rs if r[f] == ref}) < widest:
                ref = _reference([r for r in rs if len({q[x_field] for q in rs if q[f] == r[f]})
                                  == widest], f)
            rs = [r for r in rs if r[f] == ref]
        xs = {}
        for r in rs:
            xs.setdefault(r[x_field], r)
        if len(xs) >= 2:
            fixed = {f: rs[0][f] for f in fixed_fields}
            out.append((key, fixed, sorted(xs.items())))
    return out


def _plot(plt, panels, x_of, x_label, title, path, xlog=False, tick=lambda x, r: f"{x:g}"):
    n = len(panels)
    cols = min(n, 3)
    rows_n = -(-n // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(max(5.2 * cols, 8.0), 3.8 * rows_n + 0.8),
                             squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    every_pass = list(dict.fromkeys(p for _, _, points in panels for _, r in points for p in r["passes"]))
    palette = list(plt.get_cmap("tab10").colors) + list(plt.get_cmap("Dark2").colors)
    colour = {p: palette[i % len(palette)] for i, p in enumerate(every_pass)}  # same in every panel
    for ax, (key, fixed, points) in zip(axes.flat, panels):
        passes = list(dict.fromkeys(p for _, r in points for p in r["passes"]))
        xs = [x_of(x) for x, _ in points]
        ymin, ymax = math.inf, 0.0
        for p in passes:
            ys = [r["passes"][p]["median"] if r["passes"].get(p) else math.nan for _, r in points]
            ax.plot(xs, ys, marker="o", label=p, color=colour[p])
            finite = [y for y in ys if y == y and y > 0]
            if finite:
                ymin, ymax = min(ymin, *finite), max(ymax, *finite)
        frame = [r["frame_ms"]["median"] if r["frame_ms"] else math.nan for _, r in points]
        ax.plot(xs, frame, "k--", marker="s", label="frame")
        ymax = max([ymax] + [f for f in frame if f == f])
        if ymax > 0 and ymin < math.inf and ymax / ymin > 30:
            ax.set_yscale("log")
        if xlog:
            ax.set_xscale("log")
        else:
            ax.set_xticks(xs, [tick(x, r) for x, r in points], fontsize=7, rotation=30 if len(xs) > 3 else 0)
        fixed_txt = ", ".join(f"{k}={_fmt_value(v)}" for k, v in fixed.items() if k != "other")
        ax.set_title("\n".join([" / ".join(str(k) for k in key), fixed_txt]), fontsize=8)
        ax.set_xlabel(x_label)
        ax.set_ylabel("GPU ms (median)")
        ax.grid(True, alpha=0.3)
    handles = {}
    for ax in axes.flat[:n]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    ncol = min(len(handles), 5 if cols == 1 else 7)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol, fontsize=8)
    fig.suptitle(title)
    legend_in = 0.22 * -(-len(handles) // ncol) + 0.15  # legend height, inches
    fig.tight_layout(rect=(0, legend_in / fig.get_figheight(), 1, 0.96))
    # staged and renamed like REPORT.md: savefig wrote straight onto the plot, so a failure
    # or Ctrl-C mid-write left a cut-short PNG in place of the last report's, and a folder in
    # its place was an "internal error: IsADirectoryError"
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    finally:
        plt.close(fig)


def _fmt_value(v):
    if isinstance(v, tuple) and len(v) == 2 and all(isinstance(x, int) for x in v):
        return f"{v[0]}×{v[1]}"
    return str(v)


def make_report(paths, out_dir=None, log=print) -> Path:
    """Write out_dir/REPORT.md and PNG plots from result files; returns the report's path."""
    docs = load_results(paths)
    out_dir = Path(out_dir) if out_dir else Path(docs[0]["_path"]).parent
    # a file on the way is one line naming it (it was an "internal error: FileExistsError")
    make_folder(out_dir, f"--report-dir {out_dir}")
    rows = _rows(docs)
    failed = [(Path(d["_path"]).name, r) for d in docs for r in d.get("results", []) if "error" in r]
    plt = _require_matplotlib()
    plots = []
    specs = [
        ("time_vs_resolution.png", "pixels", lambda x: x / 1e6, "image size (axis: megapixels)",
         ("device", "scene_spec", "shadows"), ("kernel", "rsm", "other"),
         "GPU time per pass vs resolution", False),
        ("time_vs_kernel.png", "kernel", lambda x: x, "kernel size K",
         ("device", "scene_spec", "shadows"), ("size", "rsm", "other"),
         "GPU time per pass vs kernel size", False),
        ("time_vs_triangles.png", "triangles", lambda x: x, "triangles",
         ("device", "scene", "shadows"), ("size", "kernel", "rsm", "other"),
         "GPU time per pass vs triangle count", True),
    ]
    for name, x_field, x_of, x_label, panel_fields, fixed_fields, title, xlog in specs:
        panels = _sweep_panels(rows, x_field, panel_fields, fixed_fields)
        if panels:
            _plot(plt, panels, x_of, x_label, title, out_dir / name, xlog,
                  tick=(lambda x, r: f"{r['width']}×{r['height']}") if x_field == "pixels"
                  else (lambda x, r: f"{x:g}"))
            plots.append((name, title))
    md = ["# wgpu_il benchmark report", ""]
    md += ["Generated by `wgpu-il bench --report` from:", ""]
    for d in docs:
        dev = d.get("device", {})
        host = d.get("host", {})
        md.append(f"- `{Path(d['_path']).name}`: {dev.get('adapter')} ({dev.get('backend')}, "
                  f"driver {dev.get('driver')}), git {d.get('git', {}).get('revision')}, "
                  f"{d.get('created')}, Python {host.get('python')}, wgpu {host.get('wgpu')}, "
                  f"{host.get('cpu_count')} CPUs, load average {_fmt_load(host)}; "
                  f"{d.get('options', {}).get('frames')} frames after "
                  f"{d.get('options', {}).get('warmup')} warm-up per configuration")
    md += ["", "GPU times are medians over the timed frames of timestamp queries (ms), per pass "
           "and for the whole frame; FPS = 1000 / median frame ms. Real FPS: frames per wall second "
           "over the pipelined frames (frames in flight, first submit to last frame done), and in "
           "brackets its ratio to the GPU-time FPS of the same frames. CPU ms is the Python time to "
           "record and submit a frame; wall ms the whole `render(read_image=False)` call, including "
           "waiting for the GPU (results older than revision b0e8196 also read the image back, "
           "which let a fast GPU idle and lower its clocks). VPL evals/s = VPL evaluations of the IL pass / "
           "its GPU time; segments/s = traced shadow segments / the trace pass's GPU time. GPU "
           "MiB: peak of the buffers and textures the renderer holds.", ""]
    md += ["## Results", ""] + (_table(rows) if rows else ["(no successful results)"]) + [""]
    gaps = [r for r in rows if _unreliable(r)]
    if gaps:
        devices = sorted({r["device"] for r in gaps})
        md += [f"**Note:** in {len(gaps)} of {len(rows)} results the passes' GPU times add up to "
               f"less than {1 - GAP_WARNING:.0%} of the frame's ({', '.join(devices)}). Timestamps "
               "there either leave idle gaps between passes or are not attributed to the pass that "
               "did the work (CPU drivers such as lavapipe run work asynchronously to the "
               "timestamps); trust the frame times and treat per-pass times and the rates derived "
               f"from them (VPL evals/s, segments/s; marked {DAGGER}) as indicative only.", ""]
    if failed:
        md += ["## Failed configurations", ""]
        md += [f"- `{f}` {r.get('scene_spec')} {r.get('width')}×{r.get('height')}: {r['error']}"
               for f, r in failed] + [""]
    md += _talk_section(rows) + [""]
    if plots:
        md += ["## Plots", ""]
        md += [f"### {title}\n\n![{title}]({name})\n" for name, title in plots]
    else:
        md += ["## Plots", "", "No sweep in these results has two or more resolutions, kernel "
               "sizes or triangle counts with everything else fixed, so there is nothing to plot.", ""]
    path = out_dir / "REPORT.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(md) + "\n", encoding="utf-8")
    log(f"wrote {path}" + (f" and {', '.join(n for n, _ in plots)}" if plots else ""))
    return path
