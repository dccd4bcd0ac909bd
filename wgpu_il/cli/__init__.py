"""The `wgpu-il` command line (the console script's entry point is `wgpu_il.cli:main`)."""

from .common import run_parsed
from .parser import build_parser, main

__all__ = ["build_parser", "main", "run_parsed"]
