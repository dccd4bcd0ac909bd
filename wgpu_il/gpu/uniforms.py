"""Every per-frame uniform in one buffer: slots at dynamic offsets, one write_buffer a frame.

The camera, each light view's uniforms and every pass's params of a frame are appended to one
byte array (`FrameUniforms.add` returns the slot's offset), which is written into one uniform
buffer with a single `queue.write_buffer` before the frame's submit (`flush`), and skipped
when its bytes equal the last ones written (a still camera and light: no write at all). The
bind groups bind that buffer once, with `Uniform(..., dynamic=True)` declarations
(gpu/bindings.py), and each `set_bind_group` passes the slots' offsets.

Why: with one buffer per pass (and per light view) a frame made one write_buffer per uniform
that changed and one bind group per light view and pass; wgpu-py's Python side is ~10–30 µs
per native call (benchmarks/results/frameloop-profile-lavapipe.md).

Frames in flight share the buffer: a write_buffer is ordered after every submission before it
(WebGPU queue order), so frame i−1, already submitted, still reads its own values.

Identical slots are stored once (keyed by their bytes: a pass's params repeat over light
views), so a slot's offset depends only on the bytes added before it in the frame. The frame's
camera and light views are added first (Renderer.begin_frame): their offsets stay the same
from frame to frame, which the render bundles that bake them (GpuScene.draw_bundled) rely on.

A pass adds its slots before it binds: adding one may outgrow the buffer, and the bind group
made after it then binds the new buffer (`generation`, part of FrameContext.generation). The
commands recorded before a growth bind the old buffer, which `flush` writes as far as it goes.
"""

from __future__ import annotations

import itertools
from collections import Counter
from itertools import compress
from operator import is_not

import numpy as np
import wgpu

#: slots are at least this far apart (WebGPU's default minUniformBufferOffsetAlignment; a device
#: that asks for more gets its own): the same layout on every adapter (lavapipe allows 32)
SLOT_ALIGNMENT = 256
#: initial capacity: 64 slots hold a single-light frame (camera, light, ~12 params) several
#: times over; more lights or the full gather's chunks grow it (doubling)
INITIAL_BYTES = 64 * SLOT_ALIGNMENT


class FrameUniforms:
    """The frame's uniform slots (see the module docstring). `begin()` starts a frame,
    `add(raw)` appends a slot (or finds an identical one), `mark()` / `rewind(mark)` re-record
    from a point (a frame recorded again after a shadow-pool overflow), `flush(queue)` writes
    the frame. Outside a frame (after flush), `add` of bytes already there returns their slot,
    and new bytes are written at once (a tool recording a single pass from the last frame)."""

    def __init__(self, device, initial_bytes: int = INITIAL_BYTES, label: str = "frame uniforms"):
        self.device = device
        self.alignment = max(SLOT_ALIGNMENT,
                             int(device.limits["min-uniform-buffer-offset-alignment"]))
        self.label = label
        self._zeros = bytes(self.alignment)
        self.data = bytearray()
        self._slots: dict[bytes, int] = {}
        self._order: list[bytes] = []  # slots in offset order (rewind drops the tail)
        self._ends: list[int] = []     # len(data) after each of them
        self._written: bytes | None = None  # what the buffer holds
        self._retired: list = []  # (buffer, bytes it must hold) outgrown during this frame
        self._block: _Block | None = None  # what the last add_all of a tuple added (add_all)
        self._seen: tuple | None = None  # the last add_all's tuple
        self._open = False
        #: changes when the buffer is replaced (bind groups on it go stale); unique across
        #: instances, so a renderer given a new FrameUniforms rebuilds its groups too
        self.generation = 0
        self.buffer = self._new_buffer(max(initial_bytes, self.alignment))
        self.writes = 0  # write_buffer calls made (tests, benchmarks)

    _generations = itertools.count(1)

    def _new_buffer(self, size: int):
        self.generation = next(FrameUniforms._generations)
        self._capacity = size
        return self.device.create_buffer(label=self.label, size=size,
                                         usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST
                                         | wgpu.BufferUsage.COPY_SRC  # COPY_SRC: tests read it
                                         # STORAGE: the direct-only lights' batch reads the
                                         # light views' slots as an array (passes/direct_batch.py)
                                         | wgpu.BufferUsage.STORAGE)

    @property
    def capacity(self) -> int:
        return self._capacity

    def begin(self):
        """A new frame: no slots yet."""
        self.data = bytearray()
        self._slots = {}
        self._order = []
        self._ends = []
        self._open = True

    def mark(self) -> int:
        return len(self._order)

    def slots_since(self, mark: int) -> list[tuple[bytes, int]]:
        """(bytes, offset) of each slot added after `mark`, in order (adding them again after a
        rewind to `mark` rebuilds the same frame: frame/replay.py)."""
        return [(raw, self._slots[raw]) for raw in self._order[mark:]]

    def end_of(self, mark: int) -> int:
        """Bytes the first `mark` slots take."""
        return self._ends[mark - 1] if mark else 0

    @property
    def outgrown(self) -> bool:
        """A buffer was outgrown during this frame (its commands bind two buffers)."""
        return bool(self._retired)

    def rewind(self, mark: int):
        """Drop the slots added after `mark` (and reopen the frame): recording again from there
        adds the same slots at the same offsets."""
        for raw in self._order[mark:]:
            del self._slots[raw]
        del self._order[mark:], self._ends[mark:]
        del self.data[self._ends[-1] if self._ends else 0:]
        self._open = True

    def add(self, raw: bytes) -> int:
        """The dynamic offset of a slot holding `raw` (bytes of one uniform struct)."""
        offset = self._slots.get(raw)
        if offset is not None:
            return offset
        data = self.data
        offset = len(data)
        self._slots[raw] = offset
        self._order.append(raw)
        data += raw
        pad = -len(raw) % self.alignment
        if pad:
            data += self._zeros[:pad]
        end = len(data)
        self._ends.append(end)
        self._grow_to(end)
        if not self._open:
            self.flush(self.device.queue)
        return offset

    def _grow_to(self, end: int) -> None:
        """A buffer of at least `end` bytes (doubling). The commands recorded so far bind the
        old buffer with offsets inside it: it is written too at flush (its part), and a new
        bind-group generation binds the new one."""
        if end > self._capacity:
            self._retired.append(self.buffer)
            size = self._capacity
            while size < end:
                size *= 2
            self.buffer = self._new_buffer(size)

    def add_all(self, raws) -> list[int]:
        """add() of each of `raws` in order, their offsets: the same slots, with one growth of
        the buffer at the end (nothing is recorded between them to bind the one outgrown).
        Why: a frame's light views are added one slot each, and add() one by one cost ~1.5 µs
        a view on lavapipe (2 ms of a frame of 1,500 views, benchmarks/many_lights.py).

        The same tuple of `raws` as an add_all's before (a frame's light views after its
        camera, ViewUniforms.light_slots; kept from its second time on), where it lands as
        then (_Block.fits): the block of bytes and slots it added then, added again at once (a
        tuple's bytes cannot have changed): the loop below still cost ~0.7 ms of every frame of
        1,500 views. A tuple of as many `raws`, a few of them others (a light moved: its views'
        slots), where the block can take them in place (_Block.patched): the block with those
        slots' bytes put in, added at once."""
        block = self._block
        if block is not None and block.fits(self):
            if raws is block.raws or block.patched(raws, self._slots):
                self._seen = raws
                return self._add_block(block)
        data, found, order, ends = self.data, self._slots, self._order, self._ends
        # the block is kept from the second time the same tuple comes on, or a tuple of as
        # many raws where no block of as many is kept (a light moving from the first frame
        # on: patched from the third): not every frame for raws it then cannot take
        seen, self._seen = self._seen, raws if type(raws) is tuple else None
        again = seen is not None and (raws is seen or len(raws) == len(seen) and (
            block is None or len(block.raws) != len(raws)))
        before = order[:] if again and type(raws) is tuple else None
        alignment, zeros, offsets, start = self.alignment, self._zeros, [], len(data)
        mark = len(order)
        for raw in raws:
            offset = found.get(raw)
            if offset is None:
                offset = found[raw] = len(data)
                order.append(raw)
                data += raw
                pad = -len(raw) % alignment
                if pad:
                    data += zeros[:pad]
                ends.append(len(data))
            offsets.append(offset)
        end = len(data)
        if before is not None:
            self._block = _Block(self, raws, before, start, mark, offsets)
        self._grow_to(end)
        if not self._open and end > start:  # as add(): new bytes outside a frame, written
            self.flush(self.device.queue)
        return offsets

    def _add_block(self, block) -> list[int]:
        """add_all of the block it made last (see there): the same bytes, slots and offsets."""
        start = len(self.data)
        self.data += block.blob
        self._slots.update(block.slots)
        self._order.extend(block.added)
        self._ends.extend(block.ends)
        end = len(self.data)
        self._grow_to(end)
        if not self._open and end > start:
            self.flush(self.device.queue)
        return block.offsets[:]

    def add_slots(self, slots) -> bool:
        """add() of each of `slots` ((bytes, offset) in order, as slots_since gave them for a
        frame recorded before) at once, when each would land at its recorded offset: the first
        where the frame's bytes end now, none of them a slot already (add would find it
        there), all inside the buffer. Else False, and nothing added. A replayed frame adds
        ~10 slots: one by one ~1.5 µs each on lavapipe."""
        if not slots:
            return True
        data, found = self.data, self._slots
        if slots[0][1] != len(data) or any(raw in found for raw, _ in slots):
            return False
        ends, blob = [], bytearray()
        for raw, offset in slots:
            if offset != len(data) + len(blob):
                return False
            blob += raw
            pad = -len(raw) % self.alignment
            if pad:
                blob += self._zeros[:pad]
            ends.append(len(data) + len(blob))
        if ends[-1] > self._capacity or not self._open:
            return False
        data += blob
        found.update(slots)
        self._order.extend(raw for raw, _ in slots)
        self._ends.extend(ends)
        return True

    def pack(self, struct, **values) -> int:
        """add() of `struct` packed from `values` (not cached: prefer a pass's Packed)."""
        return self.add(struct.pack(**values).tobytes())

    def flush(self, queue):
        """Write the frame's slots with one write_buffer (none when unchanged); closes it."""
        self._open = False
        raw = bytes(self.data)
        for old in self._retired:
            queue.write_buffer(old, 0, raw[:old.size])
            self.writes += 1
        if self._retired:
            self._retired = []
            self._written = None
        if raw and raw != self._written:
            queue.write_buffer(self.buffer, 0, raw)
            self.writes += 1
            self._written = raw


class _Block:
    """What an add_all of a tuple of raws added (FrameUniforms.add_all, from slot `mark`, byte
    `start` on, after the slots `before`): the raws, the bytes, the slots it added in order
    and their ends, {slot bytes: offset}, every raw's offset, and {the index of a raw that
    alone refers to the slot it added: that slot's index in the added ones}."""

    __slots__ = ("raws", "before", "start", "blob", "added", "ends", "slots", "offsets",
                 "alone", "inside")

    def __init__(self, uniforms, raws, before, start: int, mark: int, offsets: list):
        found, added = uniforms._slots, uniforms._order[mark:]
        self.raws, self.before, self.start, self.offsets = raws, before, start, offsets[:]
        self.blob, self.added, self.ends = bytes(uniforms.data[start:]), added, uniforms._ends[mark:]
        self.slots = dict(zip(added, (found[raw] for raw in added)))
        index = {offset: k for k, offset in enumerate(self.slots.values())}
        refs = Counter(offsets)
        self.alone = {i: index[offset] for i, offset in enumerate(offsets)
                      if refs[offset] == 1 and offset in index}
        #: every raw at a slot of its own block's (none was found among the slots before it)
        self.inside = not offsets or min(offsets) >= start

    def fits(self, uniforms) -> bool:
        """Added now, every raw lands where it did: after the same slots; or, where it found
        none of those, after slots of the same length none of which is one of its own (a
        camera moved: its slot's bytes change every frame, the block's offsets do not)."""
        order = uniforms._order
        if order == self.before:
            return True
        return (self.inside and len(uniforms.data) == self.start
                and not any(raw in self.slots for raw in order))

    def patched(self, raws, found) -> bool:
        """Made the block of `raws` (a tuple of as many as its raws, those not the same objects
        at most a quarter, `found` the frame's slots before it), when each raw that differs
        (by its bytes) has the length of the one it replaces, was the only raw at its slot
        and is now (no slot before it, nor of the block's `before`, no raw of the block, nor
        another new raw, equals it):
        each takes its slot's place in the bytes, every offset as it was. Else False, and the
        block as it was. Why: a frame of 1,000 lights with one moving added its 1,500 views'
        slots one by one, ~0.85 ms on lavapipe; this ~0.2 ms
        (benchmarks/results/many-lights-lavapipe-2026-12-18d.md)."""
        old = self.raws
        if type(raws) is not tuple or len(raws) != len(old):
            return False
        at = list(compress(range(len(raws)), map(is_not, raws, old)))
        if len(at) > len(raws) // 4 + 1:
            return False
        slots, new_ones, moves = self.slots, set(), []
        for i in at:
            new, was = raws[i], old[i]
            if new == was:
                continue
            k = self.alone.get(i)
            # `before` too, not only this frame's `found`: a block patched after other slots
            # (a camera moved) is added again after its own `before` (fits), where a raw equal
            # to one of those must find that slot, as add() would (its offset, not the block's)
            if (k is None or len(new) != len(was) or new in found or new in slots
                    or new in new_ones or new in self.before):
                return False
            new_ones.add(new)
            moves.append((k, new, was))
        if moves and type(self.blob) is not bytearray:
            self.blob = bytearray(self.blob)
        blob, start = self.blob, self.start
        for k, new, was in moves:
            offset = slots.pop(was)
            slots[new] = offset
            self.added[k] = new
            blob[offset - start:offset - start + len(new)] = new
        self.raws = raws
        return True


class Packed:
    """One uniform struct's bytes, packed again only when its inputs (`key`) change: packing
    through numpy costs ~25 µs a struct, comparing a small tuple well under 1 µs. The key must
    hold every input of `make` (numbers, tuples, bytes; no numpy arrays)."""

    __slots__ = ("key", "raw")

    _UNSET = object()

    def __init__(self):
        self.key = Packed._UNSET
        self.raw = b""

    def __call__(self, key, make) -> bytes:
        if key != self.key:
            self.raw = np.asarray(make()).tobytes()
            self.key = key
        return self.raw
