"""A frame's counters: the small GPU buffers (a structure's state block, the blocked pass's trace
counters, the traced direct shadows' cut-trace counter, the second bounce's VPL count) a frame
reads back besides its textures and timestamps.

Each pass declares its own (`Pass.frame_counters(ctx)`: `Counter`s), and `CounterLayout` is the
one place that says which a frame carries and where each lies in the "small" region of its
read-back: the pipelined loop (frame/loop.py) copies them all, after the timestamps, into the
frame's ring slot inside the frame's own command buffer, so that one map per frame carries
them, each the value of its own frame however many frames are in flight. The buffers themselves
are shared by the frames in flight (the queue runs them in order): by the time a frame is
collected they hold a later frame's values, so nothing may be read from them then.

A counter read into Frame.stats carries its `stats(words)`; render() reads those from the
frame just submitted (`read_counter_stats`), the loop from the frame's own copy
(`CounterLayout.stats`). The others are read by the late checks that know them (frame/loop.py:
the structures', the blocked pass's, the traced direct shadows')."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import wgpu

#: bytes of a structure build's state block (passes/structures/base.py StructureBuild.state,
#: the BVH's), of the blocked pass's counters (passes/blocked.py BINDINGS "stats") and of the
#: traced direct shadows' (passes/direct_traced.py BINDINGS "stats")
STATE_BYTES = 16
BLOCKED_STATS_BYTES = 48
DIRECT_STATS_BYTES = 16


class Counter(NamedTuple):
    """`nbytes` from the start of `buffer` (COPY_SRC), read back with the frame under `key`.
    A key declared twice in one frame is carried once (the BVH's state block when the direct
    and the indirect shadows trace the same BVH). `stats`: (uint32 words) → the Frame.stats
    the frame's copy gives, for a counter reported rather than checked. (A named tuple, not a
    frozen dataclass: made by every frame's passes, 0.3 µs instead of 1.5 µs a counter.)"""

    key: object
    buffer: object
    nbytes: int
    stats: Callable[[np.ndarray], dict] | None = None


def state_key(structure) -> tuple:
    """The key of `structure`'s state block (one per instance: a light-space structure has one
    per light view)."""
    return ("state", id(structure))


def frame_counters(passes, ctx) -> list[Counter]:
    """The counters the frame of `ctx` carries: every pass's own, in frame order (each pass
    once; `passes` may list a pass twice for frames of several light kinds). Passes that keep
    none (their class has the base Pass.frame_counters, which returns none) are not asked."""
    global _NONE
    if _NONE is None:
        from ..passes.base import Pass  # (here: the passes import this module)

        _NONE = Pass.frame_counters
    return [c for p in dict.fromkeys(passes) if type(p).frame_counters is not _NONE
            for c in p.frame_counters(ctx)]


_NONE = None  # Pass.frame_counters, which declares none


class CounterLayout:
    """Where each of a frame's counters lies in its read-back: from byte `start` on (what comes
    before them: the timestamps), 4-byte aligned, each key once, declaration order."""

    def __init__(self, counters, start: int = 0):
        self.counters: dict[object, Counter] = {}
        self.offsets: dict[object, int] = {}
        self.start, self._declared = start, list(counters)
        offset = start
        for c in self._declared:
            if c.key in self.counters:
                continue
            if c.nbytes % 4:
                raise ValueError(f"counter {c.key!r}: {c.nbytes} bytes is not whole words")
            self.counters[c.key] = c
            self.offsets[c.key] = offset
            offset += c.nbytes
        #: bytes of the region: `start` and every counter
        self.end = offset

    def same(self, counters, start: int) -> bool:
        """This layout is the one of `counters` from `start` (a frame of the same counters as
        the frame before it reuses its layout)."""
        return (start == self.start and len(counters) == len(self._declared)
                and all(a == b for a, b in zip(counters, self._declared)))

    def __contains__(self, key) -> bool:
        return key in self.offsets

    def copy(self, encoder, buffer):
        """Record the copy of every counter into `buffer` at its offset."""
        for key, c in self.counters.items():
            encoder.copy_buffer_to_buffer(c.buffer, 0, buffer, self.offsets[key], c.nbytes)

    def words(self, small: np.ndarray, key) -> np.ndarray:
        """The counter `key`'s uint32 words in `small` (the region's bytes, uint8)."""
        at = self.offsets[key]
        return small[at:at + self.counters[key].nbytes].view(np.uint32)

    def stats(self, small: np.ndarray) -> dict:
        """Frame.stats of the counters that report them, from the frame's copy `small`."""
        out = {}
        for key, c in self.counters.items():
            if c.stats is not None:
                out.update(c.stats(self.words(small, key)))
        return out


def read_counter_stats(device, counters) -> dict:
    """render()'s side: Frame.stats of the reporting counters of the frame just submitted (the
    last on the queue, so their buffers hold its values), copied into one read-back buffer with
    one submit and one map."""
    layout = CounterLayout([c for c in counters if c.stats is not None])
    if not layout.end:
        return {}
    readback = device.create_buffer(label="frame counters read-back", size=layout.end,
                                    usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
    encoder = device.create_command_encoder(label="frame counters read-back")
    layout.copy(encoder, readback)
    device.queue.submit([encoder.finish()])
    readback.map_sync(wgpu.MapMode.READ)
    small = np.frombuffer(readback.read_mapped(0, layout.end), np.uint8).copy()
    readback.unmap()
    readback.destroy()
    return layout.stats(small)
