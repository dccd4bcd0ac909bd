"""The fidelity table of docs/FIDELITY.md: every indirect-light mode and indirect-shadow
structure on the built-in scenes, measured against their committed path-traced references
(wgpu_il/fidelity/references), plus the pictures under docs/fidelity/.

    python examples/fidelity_table.py [--markdown docs/FIDELITY.md] [--pictures docs/fidelity]
                                      [--scenes cornell,occluder] [--json out.json]

Rewrites the part of the markdown file between the `<!-- fidelity-table -->` markers (the
rest is prose) and writes the PNGs: per scene the reference (frame | indirect) and, for the
default (hybrid), the kernel and the full gather, ours (frame | indirect | signed indirect difference: red where
we add light, blue where we miss it, at the reference indirect's 99th-percentile scale).
Rerun after a change to the indirect light; needs no Mitsuba. On lavapipe (2 cores) it takes
several minutes: the full gather with brute-force shadows is most of it.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np

from wgpu_il.cli.script import run_script, script_parser
from wgpu_il.fidelity import compare as fc
from wgpu_il.fidelity.reference import check_reference_matches, load_reference
from wgpu_il.output.files import atomic_path, save
from wgpu_il.output.views import srgb_encode, to_uint8
from wgpu_il.renderer import Renderer
from wgpu_il.scenes.builtins import builtin_scene

#: the full gather reads every RSM texel for every pixel: a 128² RSM (16,384 VPLs) keeps it
#: affordable on lavapipe, as the issue measured it
FULL = {"il": "full", "rsm_size": 128}
#: the default first: hybrid with shadows="auto" (the grid in both scenes); every other row names
#: its shadows, so that "off" rows show the gathers alone
ROWS = ([({"il": "hybrid"}, "auto")]
        + [({"il": mode} if mode != "full" else dict(FULL), "off")
           for mode in ("hybrid", "kernel", "naive4", "full", "off")]
        + [({"il": "hybrid"}, "grid"), ({"il": "hybrid", "far_shadow_stride": 1}, "grid"),
           ({"il": "hybrid", "near_shadows": "all"}, "grid")]
        + [({"il": "kernel"}, s) for s in ("grid", "lightmap", "occupancy", "brute")]
        + [(dict(FULL), s) for s in ("grid", "occupancy", "brute")])
#: rows left out unless --all: the light map under the full gather took 1,009 s on lavapipe for
#: the Cornell box (its 2D walk per segment, 67 M segments) and, being exact, gives the grid's
#: image (the same figures to the last digit when measured)
SLOW_ROWS = [(dict(FULL), "lightmap")]
#: (label, settings) of the rows drawn as pictures
PICTURES = (("hybrid", {"il": "hybrid", "shadows": "auto"}), ("kernel", {"il": "kernel"}),
            ("full-grid", dict(FULL, shadows="grid")))
#: --quick: the default (hybrid), the kernel and the full gather with grid shadows only
QUICK_ROWS = [({"il": "hybrid"}, "auto"), ({"il": "kernel"}, "off"), (dict(FULL), "grid")]
BEGIN, END = "<!-- fidelity-table -->", "<!-- /fidelity-table -->"


def _tonemap(rgb: np.ndarray, scale: float) -> np.ndarray:
    return to_uint8(srgb_encode(rgb / max(scale, 1e-30)))


def _signed(diff: np.ndarray, scale: float, valid: np.ndarray) -> np.ndarray:
    """ours − reference (luminance-ish mean of RGB) → blue (missing) / white (0) / red (excess);
    masked pixels grey."""
    v = np.clip(diff.mean(-1) / max(scale, 1e-30), -1, 1)
    red = np.where(v > 0, 1.0, 1.0 + v)
    blue = np.where(v < 0, 1.0, 1.0 - v)
    green = 1.0 - np.abs(v)
    img = np.stack([red, green, blue], -1)
    img[~valid] = 0.5
    return to_uint8(img)


def _percentile(a: np.ndarray, valid: np.ndarray) -> float:
    values = a[valid]
    return float(np.percentile(values[values > 0], 99)) if (values > 0).any() else 1.0


def _label(settings: dict, shadows: str) -> tuple[str, str]:
    il = settings["il"] + (f" (RSM {settings['rsm_size']}²)" if "rsm_size" in settings else "")
    if "far_shadow_stride" in settings:
        il += ", every far VPL traced" if settings["far_shadow_stride"] == 1 else \
            f", far stride {settings['far_shadow_stride']}"
    if "near_shadows" in settings:
        il += (", every kernel VPL traced" if settings["near_shadows"] == "all"
               else f", kernel VPLs {settings['near_shadows']}")
    if (settings, shadows) == ({"il": "hybrid"}, "auto"):
        il += " (default)"
    return il, shadows


def run(scenes, pictures: Path | None, log=print, rows=ROWS) -> list[dict]:
    results = []
    for name in scenes:
        scene = builtin_scene(name)
        ref = load_reference(name)
        check_reference_matches(ref, scene)
        width, height = ref.size
        frame_scale = _percentile(ref.direct + ref.indirect, ref.valid)
        indirect_scale = _percentile(ref.indirect, ref.valid)
        if pictures is not None:
            save(pictures / f"{name}_reference.png", np.concatenate(
                [_tonemap(ref.direct + ref.indirect, frame_scale),
                 _tonemap(ref.indirect, indirect_scale)], axis=1))
        renderer = Renderer(width, height)
        for settings, shadows in rows:
            t0 = time.perf_counter()
            renderer.configure(**{**_defaults(), **settings, "shadows": shadows})
            direct, indirect, _ = fc.render_buffers(scene, ref, renderer)
            row = fc.measure(direct, indirect, ref, scene)
            il, sh = _label(settings, shadows)
            row.update(scene=name, il=il, shadows=sh, settings={**settings, "shadows": shadows},
                       seconds=round(time.perf_counter() - t0, 1))
            results.append(row)
            log(f"{name:9s} {il:18s} {sh:10s} direct {row['direct_rel_rmse']:.3f}  indirect "
                f"{row['indirect_rel_rmse']:.3f}  share {100 * row['indirect_share']['whole']:.0f} %"
                f"  ({row['seconds']:.0f} s)")
            for label, wanted in PICTURES:
                if pictures is not None and wanted == {**settings, **({"shadows": shadows}
                                                                      if shadows != "off" else {})}:
                    save(pictures / f"{name}_{label}.png", np.concatenate(
                        [_tonemap(direct + indirect, frame_scale),
                         _tonemap(indirect, indirect_scale),
                         _signed(indirect - ref.indirect, indirect_scale, ref.valid)], axis=1))
    return results


def _defaults() -> dict:
    from wgpu_il.settings import RenderSettings

    d = RenderSettings()
    return {"il": d.il, "rsm_size": d.rsm_size, "shadows": d.shadows,
            "far_shadow_stride": d.far_shadow_stride}


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.0f} %"


def markdown(results: list[dict]) -> str:
    named = sorted({k for r in results for k in r["indirect_share"]}
                   - {"whole", *fc.THIRDS}, key=str)
    head = ("| scene | il | indirect shadows | direct rel. RMSE | indirect rel. RMSE | "
            "indirect share | top ⅓ | middle ⅓ | bottom ⅓ | " + " | ".join(named) + " |")
    lines = [head, "|" + "---|" * (9 + len(named))]
    for r in results:
        s = r["indirect_share"]
        lines.append(f"| {r['scene']} | {r['il']} | {r['shadows']} | {r['direct_rel_rmse']:.3f} | "
                     f"{r['indirect_rel_rmse']:.3f} | {_pct(s['whole'])} | {_pct(s['top'])} | "
                     f"{_pct(s['middle'])} | {_pct(s['bottom'])} | "
                     + " | ".join(_pct(s.get(k, float('nan'))) if k in s else "–" for k in named)
                     + " |")
    return "\n".join(lines)


def write_markdown(path: Path, table: str, refs: dict):
    text = path.read_text() if path.exists() else ""
    notes = "; ".join(f"{n}: {i['spp']} spp, {i['variant']}, Mitsuba {i['mitsuba']}, reference "
                      f"noise {i['indirect_noise_rel_rmse']:.3f}" for n, i in refs.items())
    block = f"{BEGIN}\n{table}\n\nReferences: {notes}.\n{END}"
    if BEGIN in text and END in text:
        text = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S)
    else:
        text = text + ("\n" if text else "") + block + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def main(argv=None) -> int:
    p = script_parser(description=__doc__.split("\n\n")[0])
    p.add_argument("--markdown", type=Path, default=Path("docs/FIDELITY.md"))
    p.add_argument("--pictures", type=Path, default=Path("docs/fidelity"))
    p.add_argument("--scenes", default="cornell,occluder")
    p.add_argument("--json", type=Path, help="also write every figure as JSON")
    p.add_argument("--all", action="store_true",
                   help="also the slow rows (SLOW_ROWS: the light map under the full gather)")
    p.add_argument("--quick", action="store_true",
                   help="only QUICK_ROWS (the default, the kernel, the full gather + grid)")
    args = p.parse_args(argv)
    args.pictures.mkdir(parents=True, exist_ok=True)
    scenes = args.scenes.split(",")
    rows = QUICK_ROWS if args.quick else ROWS + (SLOW_ROWS if args.all else [])
    results = run(scenes, args.pictures, rows=rows)
    write_markdown(args.markdown, markdown(results),
                   {n: load_reference(n).info for n in scenes})
    if args.json:
        with atomic_path(args.json) as tmp:
            tmp.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.markdown} and {args.pictures}/*.png")
    return 0


if __name__ == "__main__":
    run_script(main)  # bad input: one line, exit status 1
