"""The `wgpu-il` command line: one module per subcommand in this package, registered here."""

from __future__ import annotations

import argparse
import sys

from ..core.messages import OneLineParser
from . import animate, batch, bench, compare_shadows, export_scene, info, reference, render, view
from .common import load_plugins_safely, run_parsed

#: in `wgpu-il --help` order
SUBCOMMANDS = (info, render, export_scene, bench, compare_shadows, view, animate, batch, reference)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="wgpu-il", description="One-bounce indirect illumination from Reflective Shadow "
        "Maps with indirect shadows, on WebGPU. Set WGPU_IL_ADAPTER=<name> to pick a GPU.")
    from .. import __version__

    # the installed version (pyproject reads it from wgpu_il.__version__): what a bug report names
    parser.add_argument("--version", action="version", version=f"wgpu-il {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in SUBCOMMANDS:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    # the installed light kinds first: --light's help lists their forms
    return load_plugins_safely() or run_parsed(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
