"""`wgpu-il info`: the GPU adapter, backend, features and limits."""

from __future__ import annotations

from ..core.messages import report


def add_parser(subparsers):
    p = subparsers.add_parser("info", help="print the GPU adapter, backend, features and limits")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..gpu.device import describe

    report(describe())
