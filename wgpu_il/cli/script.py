"""The command lines of the example scripts (examples/*.py), with `wgpu-il`'s conventions:
a usage error is one line and exit status 1 (OneLineParser, not argparse's two lines and 2),
and so is every WgpuIlError of the run (run_safely), never a traceback. Shared here so that
each example keeps its `__main__` to a line or two: they are documentation."""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

from ..core.messages import OneLineParser
from .safety import run_safely


def whole(low: int, high: int | None = None):
    """An argparse `type`: a whole number in low..high (`--grid abc`, `WIDTH 0` were a
    ValueError's traceback, or one from the renderer after the GPU had started)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < low or (high is not None and value > high):
            bounds = f"in {low}..{high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {value}")
        return value
    return parse


def comma_list(kind):
    """An argparse `type`: comma-separated values, each read by `kind` ("16,32,64")."""
    return lambda text: [kind(part) for part in text.split(",")]


def script_parser(description: str | None = None) -> OneLineParser:
    """The parser of `python examples/NAME.py`, named after the script in its messages."""
    return OneLineParser(prog=Path(sys.argv[0]).name, description=description)


def run_script(main, argv=None) -> None:
    """Run `main(argv)` as `wgpu-il` runs a subcommand; exit with its status unless it is 0
    (a script that returns goes on, as when a test runs its `__main__`)."""
    status = run_safely(lambda: main(argv))
    if status:
        sys.exit(status)


def run_with_arguments(main, *types) -> None:
    """`python examples/NAME.py [A [B ...]]`: main's first len(types) parameters from the
    command line, each read by its `type`, every one left out at main's default."""
    parser = script_parser()
    for param, kind in zip(inspect.signature(main).parameters.values(), types):
        parser.add_argument(param.name, nargs="?", default=param.default, type=kind,
                            metavar=param.name.upper())
    run_script(lambda argv: main(**vars(parser.parse_args(argv))))
