"""ns per call of a `core.threads.serialized` method, uncontended (render(), configure() and a
FrameLoop's submit/collect each make one such call), of two versions of core/threads.py
interleaved (A B A B, 11 rounds of 200,000 calls, medians):

    git show main:wgpu_il/core/threads.py > /tmp/threads_before.py
    python benchmarks/serialized_overhead.py /tmp/threads_before.py
"""

from __future__ import annotations

import importlib.util
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROUNDS, CALLS = 11, 200_000


def load(path, name):
    sys.path.insert(0, str(ROOT))  # its `from ..errors import` is wgpu_il's
    spec = importlib.util.spec_from_file_location(f"wgpu_il.core.{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def holder(threads):
    class Holder:
        def __init__(self):
            self.lock = threads.RendererLock()

        @threads.serialized
        def call(self):
            return 1

    return Holder()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    versions = {"before": holder(load(argv[0], "threads_before")),
                "after": holder(load(ROOT / "wgpu_il" / "core" / "threads.py", "threads_after"))}
    ns = {name: [] for name in versions}
    for _ in range(ROUNDS):
        for name, obj in versions.items():  # interleaved
            call = obj.call
            t0 = time.perf_counter()
            for _ in range(CALLS):
                call()
            ns[name].append((time.perf_counter() - t0) / CALLS * 1e9)
    for name, values in ns.items():
        print(f"{name}: median {statistics.median(values):.0f} ns/call "
              f"({', '.join(f'{v:.0f}' for v in values)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
