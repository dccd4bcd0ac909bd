"""`wgpu-il compare-shadows`: the indirect-shadow structures side by side (wgpu_il/bench/compare.py
documents every column)."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from .. import settings as settings_module
from ..bench.compare import SCENE_SETTINGS, SCENES, STRUCTURES, markdown_table, run_compare
from ..bench.options import parse_sizes, parse_value
from ..errors import SettingsError
from ..output.files import check_writable, make_folder, publish
from ..output.writers import partial_path
from ..settings import RenderSettings
from .common import run_alone
from .options import output_path

#: the settings compare-shadows takes as options of their own, which --set refuses
OWN_OPTIONS = {"kernel": "--kernel", "rsm_size": "--rsm-size", "il": "--il"}


def parse_assignment(text: str, option: str) -> tuple[str, object]:
    """`NAME=VALUE` → (field, value typed by the RenderSettings field's annotation)."""
    fields = {f.name: f for f in dataclasses.fields(RenderSettings)}
    name, sep, value = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or not value:
        raise SettingsError(f"{option} {text!r}: expected NAME=VALUE")
    # --set is for "any other render setting": one with an option of its own replaced that
    # option's value without a word (--kernel 9 --set kernel=5 compared K = 5); --scene-set
    # SCENE:kernel=5 still sets one scene's (the occluder's il and rsm_size are set so)
    own = OWN_OPTIONS if option == "--set" else {}
    if name in own:
        raise SettingsError(f"{option} {name}: use its own option, {own[name]} (or --scene-set "
                            f"SCENE:{name}=VALUE for one scene)")
    if name not in fields or name in ("width", "height", "shadows"):
        raise SettingsError(f"{option}: {name!r} is not a setting this command varies; known: "
                            f"{sorted(set(fields) - {'width', 'height', 'shadows'} - set(own))}")
    annotation = fields[name].type
    if not isinstance(annotation, str):
        annotation = getattr(annotation, "__name__", str(annotation))
    return name, parse_value(value.strip(), annotation, name)


def _parse_scene_set(items) -> dict:
    out: dict[str, dict] = {}
    for item in items:
        spec, sep, rest = item.rpartition(":")  # the scene spec may hold a colon (atrium:5)
        if not sep or not spec:
            raise SettingsError(f"--scene-set {item!r}: expected SCENE:NAME=VALUE")
        name, value = parse_assignment(rest, "--scene-set")
        out.setdefault(spec, {})[name] = value
    return out


def check_counts(args) -> None:
    """The frame and repeat counts, before any work: --frames 0 was an internal error after
    the first scene's set-up, --repeat 0 left the wall-clock columns empty (a median of
    nothing), a negative --warmup was taken for 0."""
    for option, value, low in (("--frames", args.frames, 1), ("--warmup", args.warmup, 0),
                               ("--repeat", args.repeat, 1)):
        if value < low:
            raise SettingsError(f"{option} must be at least {low}, got {value}")


def run(args):
    check_counts(args)
    sizes = parse_sizes(args.size, "--size")
    if len(sizes) != 1:
        raise SettingsError("--size: one WIDTHxHEIGHT")
    (width, height), = sizes
    structures = [s.strip() for s in args.structures.split(",") if s.strip()]
    known = [m for m in settings_module.choices("shadows") if m != "off"]
    unknown = [s for s in structures if s not in known]
    if unknown:
        raise SettingsError(f"--structures: unknown {unknown}; this build has {known}")
    if not structures:  # else an empty table after the baseline's frames
        raise SettingsError(f"--structures: none given; name one or more of {known}")
    twice = sorted({s for s in structures if structures.count(s) > 1})
    if twice:  # each was measured again, its rows repeated in the table
        raise SettingsError(f"--structures: {', '.join(twice)} named twice; name each once")
    settings = {"kernel": args.kernel, "rsm_size": args.rsm_size, "il": args.il}
    settings.update(parse_assignment(item, "--set") for item in args.set)
    scene_settings = {k: dict(v) for k, v in SCENE_SETTINGS.items()}
    scenes = list(args.scenes) or list(SCENES)
    for spec, values in _parse_scene_set(args.scene_set).items():
        if spec not in scenes:  # else dropped without a word (a typo, or atrium for atrium:5)
            raise SettingsError(f"--scene-set {spec}:...: {spec!r} is not one of the scenes "
                                f"compared ({' '.join(scenes)}); name one of them")
        scene_settings.setdefault(spec, {}).update(values)
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise SettingsError(f"--out {out}: the results file must end in .json")
    markdown = Path(args.markdown) if args.markdown else out.with_suffix(".md")
    for option, path in (("--out", out), ("--markdown", markdown)):
        # both found before the scenes are measured (after, the results were lost)
        if path.is_dir():
            raise SettingsError(f"{option} {path} is a directory: name a file in it")
        make_folder(path.parent, f"{option} {path}")
        check_writable(path)
    if markdown.resolve() == out.resolve():
        raise SettingsError(f"--markdown {markdown} is the results file (--out): name another "
                            "file, or leave --markdown out (--out with .md)")
    command = ["wgpu-il", "compare-shadows", *scenes, "--size", args.size,
               "--structures", args.structures, "--kernel", str(args.kernel),
               "--rsm-size", str(args.rsm_size), "--il", args.il,
               *(a for s in args.scene_set for a in ("--scene-set", s)),
               *(a for s in args.set for a in ("--set", s)), "--frames", str(args.frames),
               "--warmup", str(args.warmup), "--repeat", str(args.repeat), "--out", str(out)]
    t0 = time.perf_counter()
    # as for bench: an existing results file and table are replaced by a finished run only;
    # until then each scene's results go beside them (NAME.partial.json/.md): written onto
    # --out itself, Ctrl-C in a rerun left the first scene's results in place of every scene's
    now = {path: partial_path(path) if path.exists() else path for path in (out, markdown)}
    try:
        doc = run_compare(scenes, width, height, structures, settings, scene_settings,
                          args.frames, args.warmup, args.repeat, now[out], now[markdown],
                          command)
    except KeyboardInterrupt as e:
        kept = [str(p) for p in now.values() if p.exists()]
        untouched = [str(p) for p, partial in now.items() if partial != p and p.exists()]
        interrupt = KeyboardInterrupt(
            "interrupted: " + (f"the scenes measured so far are in {' and '.join(kept)}"
                               if kept else "no scene was measured")
            + (f" ({' and '.join(untouched)} untouched)" if untouched else ""))
        interrupt.signum = getattr(e, "signum", None)  # SIGTERM/SIGHUP: its exit status
        raise interrupt from None
    for path, partial in now.items():
        if partial != path:
            publish(partial, path)  # whole already: renamed into place
    print("\n".join(markdown_table(doc)))
    print(f"wrote {out} and {markdown} ({time.perf_counter() - t0:.0f} s on "
          f"{doc['device']['adapter']})")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `compare-shadows` on the CLI's subparsers (handler: `run`, args.func)."""
    defaults = RenderSettings()
    p = subparsers.add_parser(
        "compare-shadows", help="compare the indirect-shadow structures (build, trace, memory, "
        "image error against brute force) in one markdown table + JSON",
        description="For each scene and structure: build and trace time (GPU timestamps and "
        "isolated wall clock), frame time over shadows off, segments/s, structure memory and "
        "the final frame's relative RMSE against brute force.")
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help=f"scenes (default: {' '.join(SCENES)}); as for `bench`")
    p.add_argument("--size", default="1280x1024", help="WIDTHxHEIGHT (default %(default)s)")
    p.add_argument("--structures", default=",".join(STRUCTURES),
                   help="comma-separated shadow modes (default %(default)s)")
    p.add_argument("--kernel", type=int, default=defaults.kernel, help="K (default %(default)s)")
    p.add_argument("--rsm-size", type=int, default=defaults.rsm_size, help="R (default %(default)s)")
    p.add_argument("--il", default=defaults.il, help="IL mode (default %(default)s; the occluder "
                   "uses full with a 64² RSM unless --scene-set says otherwise)")
    p.add_argument("--scene-set", action="append", default=[], metavar="SCENE:NAME=VALUE",
                   help="a setting for one scene, e.g. occluder:rsm_size=32 (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="any other render setting for every run, e.g. grid=64 (repeatable)")
    p.add_argument("--frames", type=int, default=5, help="timed frames (default %(default)s)")
    p.add_argument("--warmup", type=int, default=2, help="untimed frames first (default %(default)s)")
    p.add_argument("--repeat", type=int, default=5,
                   help="isolated submissions per pass (default %(default)s)")
    p.add_argument("--out", default="results/shadow_structures.json", type=output_path,
                   help="results file (.json; default %(default)s)")
    p.add_argument("--markdown", type=output_path, help="table file (default: --out with .md)")
    p.set_defaults(func=run)
    return p


def main(argv=None) -> int:
    """`python -m wgpu_il.bench.compare ARGS` = `wgpu-il compare-shadows ARGS`."""
    return run_alone(add_parser, "compare-shadows", argv)
