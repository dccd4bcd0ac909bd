"""The radix sort alone (passes/radix_sort.py), as the BVH build uses it: random 30-bit keys
(Morton codes' width) and their indices, sorted in one compute pass, submitted `repeat` times;
each submission first copies fresh unsorted keys in (so that every sort sees the same random
input), and the copies alone, submitted as often, are subtracted (benchmarks/isolated_timing.py:
medians of wall and process CPU ms; lavapipe's worker threads are this process's). Whichever
wgpu_il PYTHONPATH imports is measured, so run it once per revision, interleaved (A B A B):

    [WGPU_IL_RADIX_LOCAL=0|1] PYTHONPATH=TREE python benchmarks/radix_sort_ab.py
        [--sizes 100000,1000000] [--repeat 15] [--timestamps auto|on|off]

(WGPU_IL_RADIX_LOCAL=1: the scatter through workgroup memory, passes/radix_sort.py
LOCAL_SCATTER.)

Prints one JSON line (revision, load, per size: wall_ms, cpu_ms, and on a GPU with timestamps
gpu_ms, the sort's compute pass by the GPU's clock, median of `repeat`; passes, dispatches). The
result of the last sort is checked against numpy's stable argsort first: no timing of a wrong
sort. A tree from before key_bits (rev a1ddc85 and older) is sorted with its own 8 × 4 bits."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from isolated_timing import isolated_ms  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100000,1000000")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--key-bits", type=int, default=30)
    ap.add_argument("--timestamps", choices=("auto", "on", "off"), default="auto",
                    help="gpu_ms from timestamp queries (auto: on a GPU, not on a CPU adapter)")
    a = ap.parse_args(argv)

    import numpy as np
    import wgpu

    import wgpu_il
    try:
        from wgpu_il.gpu.device import get_gpu
        from wgpu_il.gpu.resources import GpuTimer
    except ImportError:  # a PYTHONPATH tree from before the modules moved into folders
        from wgpu_il.device import get_gpu
        from wgpu_il.gpu import GpuTimer
    from wgpu_il.passes import radix_sort as rs

    gpu = get_gpu()
    d = gpu.device
    # lavapipe's timestamps inside one pass are unreliable: host timing alone there
    timestamps = bool(gpu.has_timestamps) and (
        a.timestamps == "on" or (a.timestamps == "auto" and gpu.info.get("adapter_type") != "CPU"))
    timer = GpuTimer(gpu) if timestamps else None
    usage = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST
    try:
        sort = rs.RadixSort(gpu, key_bits=a.key_bits)
        counts = sort.counts_bytes
        shape = {"passes": sort.passes, "dispatches": sort.dispatches, "bits": sort.bits,
                 "local_scatter": getattr(sort, "local", False)}
    except TypeError:  # before key_bits: 8 passes of 4 bits whatever the keys
        sort = rs.RadixSort(gpu)
        counts = rs.counts_bytes
        shape = {"passes": rs.RADIX_PASSES, "dispatches": 3 * rs.RADIX_PASSES,
                 "bits": rs.RADIX_BITS}
    root = os.path.dirname(os.path.dirname(os.path.abspath(wgpu_il.__file__)))
    rev = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True).stdout.strip()
    out = {"revision": rev or root, "tree": root, "key_bits": a.key_bits, "repeat": a.repeat,
           **shape, "load_before": os.getloadavg()[0]}
    def measure(n):
        rng = np.random.default_rng(n)
        keys = rng.integers(0, 1 << a.key_bits, n, dtype=np.uint64).astype(np.uint32)
        values = np.arange(n, dtype=np.uint32)
        fresh_k, fresh_v = (d.create_buffer_with_data(data=x, usage=usage) for x in (keys, values))
        k, v, ks, vs = (d.create_buffer(size=4 * n, usage=usage) for _ in range(4))
        c = d.create_buffer(size=counts(n), usage=usage)
        sort.bind(n, k, v, ks, vs, c)

        def copies(encoder):
            encoder.copy_buffer_to_buffer(fresh_k, 0, k, 0, 4 * n)
            encoder.copy_buffer_to_buffer(fresh_v, 0, v, 0, 4 * n)

        def sorted_(encoder, timer=None):
            copies(encoder)
            cp = encoder.begin_compute_pass(
                timestamp_writes=timer.writes("sort") if timer else None)
            sort.record(cp)
            cp.end()
            if timer:
                timer.resolve(encoder)

        encoder = d.create_command_encoder()
        sorted_(encoder)
        d.queue.submit([encoder.finish()])
        order = np.argsort(keys, kind="stable")
        got = np.frombuffer(d.queue.read_buffer(v), np.uint32)
        if not np.array_equal(got, order):
            raise SystemExit(f"radix_sort_ab: {n} keys sorted wrong")
        # isolated_ms subtracts an empty submission: subtract the copies' time instead
        copy_wall, copy_cpu = isolated_ms(d, copies, c, a.repeat)
        wall, cpu = isolated_ms(d, sorted_, c, a.repeat)
        result = {"wall_ms": round(wall - copy_wall, 3), "cpu_ms": round(cpu - copy_cpu, 3),
                  "copy_wall_ms": round(copy_wall, 3)}
        if timestamps:  # a GPU's own clock: the sort's compute pass, begin to end
            ms = []
            for _ in range(a.repeat):
                timer.begin_frame()
                encoder = d.create_command_encoder()
                sorted_(encoder, timer)
                d.queue.submit([encoder.finish()])
                ms.append(timer.read()["sort"])
            result["gpu_ms"] = round(float(np.median(ms)), 4)
        return result

    for n in (int(x) for x in a.sizes.split(",")):
        out[str(n)] = measure(n)
    out["load_after"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
