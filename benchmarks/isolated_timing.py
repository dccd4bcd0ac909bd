"""A pass recorded alone and timed from the host (benchmarks/bvh_wide_ab.py, bvh_refit_ab.py)."""

from __future__ import annotations

import time

import numpy as np


def isolated_ms(device, record, sync, repeat: int) -> tuple[float, float]:
    """(wall ms, process CPU ms): medians of `repeat` submissions of what `record(encoder)`
    records, each waited for by reading 4 bytes of `sync`, less an empty submission's. The CPU
    time (lavapipe's worker threads are this process's) is the steadier figure on a machine
    shared with other work."""
    def once(rec):
        encoder = device.create_command_encoder()
        rec(encoder)
        t, c = time.perf_counter(), time.process_time()
        device.queue.submit([encoder.finish()])
        device.queue.read_buffer(sync, 0, 4)
        return (time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3
    empty = [once(lambda e: None) for _ in range(repeat)]
    full = [once(record) for _ in range(repeat)]
    return tuple(max(float(np.median([f[k] for f in full]) - np.median([e[k] for e in empty])),
                     0.0) for k in (0, 1))
