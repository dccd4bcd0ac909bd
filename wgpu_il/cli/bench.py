"""`wgpu-il bench`: benchmark runs over scenes × sizes × settings, or a report from results
(wgpu_il/bench/ holds the measurement, provenance and report)."""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

from .. import settings as settings_module
from ..bench.options import (
    DEFAULT_DEPTH,
    DEFAULT_FRAMES,
    DEFAULT_PIPELINED,
    DEFAULT_SIZES,
    DEFAULT_WARMUP,
    DEFAULTS,
    BenchOptions,
    once,
    parse_floats,
    parse_ints,
    parse_set,
    parse_shadows,
    parse_sizes,
    split_items,
)
from ..bench.provenance import write_json
from ..bench.report import make_report
from ..bench.run import run_bench
from ..errors import SettingsError, WgpuIlError
from ..output.files import check_writable, make_folder
from ..output.writers import partial_path
from .common import run_alone
from .options import builtin_scene_names, output_path


def options_from_args(args) -> BenchOptions:
    return BenchOptions(
        scenes=list(args.scenes) or ["cornell"],
        sizes=parse_sizes(args.sizes),
        kernels=parse_ints(args.kernel, "--kernel"),
        shadows=parse_shadows(args.shadows),
        rsm_sizes=parse_ints(args.rsm_size, "--rsm-size"),
        il=once(split_items(args.il, "--il")),
        il_scales=parse_floats(args.il_scale, "--il-scale"),
        extra=parse_set(args.set),
        frames=args.frames, warmup=args.warmup, pipelined=args.pipelined, depth=args.depth)


def run(args):
    if args.report:
        if args.scenes:
            raise SettingsError("bench --report turns result files into a report; give either "
                                "SCENE... (to run) or --report RESULTS.json... (not both)")
        if args.out:  # else silently not written: a report run writes no results file
            raise SettingsError(f"bench --report writes REPORT.md and plots, not a results file: "
                                f"leave out --out {args.out} (--report-dir DIR says where the "
                                "report goes)")
        make_report(args.report, args.report_dir)
        return
    options = options_from_args(args)
    out = Path(args.out) if args.out else Path("results") / (
        "bench-" + datetime.datetime.now().strftime("%Y%m%d-%H%M%S") + ".json")
    if out.suffix.lower() != ".json":
        raise SettingsError(f"--out {out}: the results file must end in .json")
    if out.is_dir():
        raise SettingsError(f"--out {out} is a directory")
    make_folder(out.parent, f"--out {out}")  # before the run, whose results are written there
    check_writable(out)
    command = ["wgpu-il", "bench", *options.scenes, "--sizes", args.sizes, "--kernel", args.kernel,
               "--shadows", args.shadows, "--rsm-size", args.rsm_size, "--il", args.il,
               "--il-scale", args.il_scale, *(a for s in args.set for a in ("--set", s)),
               "--frames", str(args.frames), "--warmup", str(args.warmup),
               "--pipelined", str(args.pipelined), "--depth", str(args.depth), "--out", str(out)]
    # an existing results file is replaced by a finished run only: until then the results are
    # kept after every configuration beside it (NAME.partial.json), where they went onto --out
    # itself, so Ctrl-C in a rerun left 1 of its N results there, and "interrupted" said nothing
    checkpoint = partial_path(out) if out.exists() else out
    try:
        doc = run_bench(options, out=checkpoint, command=command)
    except KeyboardInterrupt as e:
        kept = (f"the configurations measured so far are in {checkpoint}"
                if checkpoint.exists() else "no configuration was measured")
        untouched = f" ({out} untouched)" if checkpoint != out and out.exists() else ""
        interrupt = KeyboardInterrupt(f"interrupted: {kept}{untouched}")
        interrupt.signum = getattr(e, "signum", None)  # SIGTERM/SIGHUP: its exit status
        raise interrupt from None
    write_json(doc, out)
    if checkpoint != out:
        checkpoint.unlink(missing_ok=True)
    print(f"wrote {out} ({len(doc['results'])} configurations on {doc['device']['adapter']})")
    failed = [r for r in doc["results"] if "error" in r]
    if args.report_dir:
        make_report([out], args.report_dir)
    if failed:
        raise WgpuIlError(f"{len(failed)} of {len(doc['results'])} configurations failed "
                          f"(see 'error' in {out})")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `bench` on the CLI's subparsers (handler: `run`, as `args.func`)."""
    p = subparsers.add_parser(
        "bench", help="benchmark the renderer over scenes × sizes × kernels × shadow modes "
        "(JSON results), or turn results into a report (--report)",
        description="Warm up, render N frames per configuration and record per-pass GPU time "
        "(median and spread), FPS, CPU time, VPL evaluations/s, traced segments/s and GPU memory; "
        "or, with --report, turn result files into REPORT.md and plots.")
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help=f"a built-in scene: {builtin_scene_names()}, atrium@100k (~100k "
                   "triangles), or a .gltf/.glb/.obj file (default: cornell)")
    p.add_argument("--sizes", default=DEFAULT_SIZES, help="WxH list (default %(default)s)")
    p.add_argument("--kernel", default=str(DEFAULTS.kernel), help="kernel sizes K, odd (default %(default)s)")
    p.add_argument("--shadows", default="off",
                   help="indirect-shadow modes, 'all' or 'on' (default %(default)s; this build: "
                   f"{', '.join(settings_module.choices('shadows'))})")
    p.add_argument("--rsm-size", default=str(DEFAULTS.rsm_size), help="RSM sizes R (default %(default)s)")
    p.add_argument("--il", default=DEFAULTS.il, help="IL modes (default %(default)s)")
    p.add_argument("--il-scale", default=str(DEFAULTS.il_scale), help="IL resolution scales (default %(default)s)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=V1[,V2...]",
                   help="sweep any other render setting, e.g. --set pcf_radius=0,2 (repeatable)")
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES,
                   help="timed frames per configuration (default %(default)s)")
    p.add_argument("--warmup", type=int, default=DEFAULT_WARMUP, help="untimed frames first (default %(default)s)")
    p.add_argument("--pipelined", type=int, default=DEFAULT_PIPELINED,
                   help="then this many frames with --depth in flight, for the wall-clock "
                        "('real') FPS; 0: none (default %(default)s)")
    p.add_argument("--depth", type=int, default=DEFAULT_DEPTH,
                   help="frames in flight of the pipelined frames (default %(default)s)")
    p.add_argument("--out", type=output_path, help="results file (.json); default results/bench-DATE-TIME.json")
    p.add_argument("--report", nargs="+", metavar="RESULTS.json",
                   help="write a markdown table and plots from result files instead of running")
    p.add_argument("--report-dir", metavar="DIR",
                   help="where REPORT.md and the plots go (default: the first results file's folder); "
                   "with a run, also report its results there")
    p.set_defaults(func=run)
    return p


def main(argv=None) -> int:
    """`python -m wgpu_il.bench ARGS` = `wgpu-il bench ARGS`."""
    return run_alone(add_parser, "bench", argv)
