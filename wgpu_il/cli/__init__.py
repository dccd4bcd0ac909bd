"""The `wgpu-il` command line (the console script's entry point is `wgpu_il.cli:main`)."""

from .parser import build_parser, main, run_parsed

__all__ = ["build_parser", "main", "run_parsed"]
