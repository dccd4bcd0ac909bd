"""Stable LSD radix sort of (u32 key, u32 value) pairs on the GPU (wgsl/radix_sort.wgsl):
`bits`-bit digits (5 by default), ⌈key_bits / bits⌉ passes of three dispatches (count, scan,
scatter), ping-ponging two buffer pairs so that the result lands back in the first pair (an odd
pass count ends with one copy dispatch from the swap pair). Used by the BVH build
(passes/structures/bvh.py) to sort its 30-bit Morton codes: 6 passes, 18 dispatches (4-bit
digits over 32 bits took 8 passes, 24 dispatches, the last sorting bits 28-29 of keys whose bits
30-31 are zero; lavapipe: 0.73× the CPU time at 1M keys, 0.76× at 100k,
benchmarks/results/radix-sort-lavapipe-2026-12-17.md). Any pass that sorts keys can record it
into its own compute pass."""

from __future__ import annotations

import os

import numpy as np
import wgpu

from ..errors import DeviceLimitError
from ..gpu.bindings import Group, Storage, Uniform, compute_pipelines
from ..gpu.layouts import RADIX_PARAMS

#: digit width by default, and the widest radix_sort.wgsl holds (its workgroup arrays: 32 digits'
#: histogram, a 16 × 128-word rank table of u16 pairs); blocks of 2048 keys (128 threads × 16)
RADIX_BITS, MAX_RADIX_BITS, RADIX_BLOCK = 5, 5, 2048
#: the scan: one workgroup of SCAN_THREADS invocations per digit, each two loops of ⌈blocks /
#: SCAN_THREADS⌉ iterations and 2 · 6 Hillis–Steele steps, below lavapipe's 65,535 loop
#: iterations per invocation up to ~2.1M blocks (radix_sort.wgsl's header): the 65,535
#: workgroups of one dispatch bind first
SCAN_THREADS, LOOP_LIMIT = 64, 65535
#: on a CPU adapter the scan is one workgroup (all digits' rows, 64 / DIGITS threads a row):
#: lavapipe's fixed cost per workgroup made the 32 workgroups' scan 0.4-0.6 ms a pass more (1M
#: keys: 1.13-1.54 ms against 0.70-0.97; 100k: 0.83-1.16 against 0.39-0.63), and the 6-pass
#: sort of 34 keys 1.9-2.8× the 8-pass one's time. A GPU runs the 32 at once and keeps them.
#: Up to one_scan_max(bits) blocks (its loop budget); past it, one workgroup per digit.


def one_scan_max(bits: int) -> int:
    """The most blocks the one-workgroup scan walks within lavapipe's loop budget: each thread
    2 · ⌈blocks / lanes⌉ iterations and log2(lanes) steps (65,518 at 5 bits)."""
    lanes = SCAN_THREADS >> bits
    return (LOOP_LIMIT - 16) // 2 * lanes


#: the scatter: False (the default) each thread writes its own keys where they go
#: (radix_sort.wgsl scatter); True (WGPU_IL_RADIX_LOCAL=1) each block is sorted in workgroup
#: memory first and consecutive threads write consecutive keys (scatter_local): on a GPU a
#: digit's run is then written in whole sectors, not one 32-byte sector per key, but on
#: lavapipe it took 1.7× the direct scatter's time (128-130 ms against 75-78 a pass at 1M keys:
#: its four more barriers); not yet measured on a GPU, hence off
LOCAL_SCATTER = os.environ.get("WGPU_IL_RADIX_LOCAL", "") not in ("", "0")
RADIX_BINDINGS = Group((Uniform("radix", RADIX_PARAMS), Storage("keys_in"), Storage("values_in"),
                        Storage("keys_out", rw=True), Storage("values_out", rw=True),
                        Storage("counts", rw=True)), "radix sort")


def sort_blocks(count: int) -> int:
    return max(1, -(-count // RADIX_BLOCK))


def counts_bytes(count: int, bits: int = RADIX_BITS) -> int:
    """Size of the digit-count scratch buffer for `count` keys: per digit a count per block,
    then the digits' totals (its length bounds the scan)."""
    return 4 * (1 << bits) * (sort_blocks(count) + 1)


def passes_for(key_bits: int, bits: int = RADIX_BITS) -> int:
    return -(-key_bits // bits)


def max_keys(bits: int, max_groups: int) -> int:
    """The most keys one sort takes: the count and scatter dispatches' workgroups (one per block,
    at most `max_groups`: 65,535 are 134,215,680 keys) and the scan's loop budget (~2.1M blocks,
    never the first)."""
    scan_blocks = (LOOP_LIMIT - 12) // 2 * SCAN_THREADS
    return min(max_groups, scan_blocks) * RADIX_BLOCK


class RadixSort:
    """The sort's pipelines and per-pass uniforms; `bind` names the buffers, `record` sorts.
    `key_bits`: the keys' width (bits at and above it must be zero: they are not sorted);
    `bits`: the digit width, 1 … 5; `local`: the scatter through workgroup memory (None:
    LOCAL_SCATTER); `one_scan_blocks`: up to how many blocks the scan is one workgroup (None:
    one_scan_max(bits) on a CPU adapter, 0 on a GPU; at most one_scan_max(bits))."""

    def __init__(self, gpu, key_bits: int = 32, bits: int = RADIX_BITS, local=None,
                 one_scan_blocks=None):
        if not 1 <= key_bits <= 32:
            raise ValueError(f"radix sort: key_bits {key_bits} is not in 1 … 32")
        if not 1 <= bits <= MAX_RADIX_BITS:
            raise ValueError(f"radix sort: digit bits {bits} is not in 1 … {MAX_RADIX_BITS}")
        self.gpu = gpu
        self.device = d = gpu.device
        self.key_bits, self.bits = key_bits, bits
        self.passes = passes_for(key_bits, bits)
        self.digits = 1 << bits
        self.local = LOCAL_SCATTER if local is None else bool(local)
        self.pipelines = compute_pipelines(d, "radix_sort.wgsl", {0: RADIX_BINDINGS},
                                           ["count", "scan", "scatter", "scatter_local", "copy"],
                                           DIGIT_BITS=bits)
        # every digit's row in one scan workgroup (on a CPU adapter)
        self.scan_one = compute_pipelines(d, "radix_sort.wgsl", {0: RADIX_BINDINGS}, ["scan"],
                                          DIGIT_BITS=bits, SCAN_ROWS=self.digits)["scan"]
        cpu = getattr(gpu, "info", {}).get("adapter_type") == "CPU"
        self.one_scan_blocks = min(
            one_scan_max(bits) if one_scan_blocks is None and cpu else int(one_scan_blocks or 0),
            one_scan_max(bits))
        self.params = [d.create_buffer(
            label=f"radix pass {i}", size=RADIX_PARAMS.size,
            usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
            for i in range(self.passes)]
        self.count = 0
        self.groups = None
        self.copy_group = None

    def counts_bytes(self, count: int) -> int:
        return counts_bytes(count, self.bits)

    @property
    def dispatches(self) -> int:
        return 3 * self.passes + self.passes % 2

    def bind(self, count: int, keys, values, keys_swap, values_swap, counts):
        """Sort `count` pairs in (keys, values), through (keys_swap, values_swap) and `counts`
        (self.counts_bytes(count) bytes)."""
        blocks = sort_blocks(count)
        top = self.gpu.limit("max-compute-workgroups-per-dimension")
        if count > max_keys(self.bits, top):
            raise DeviceLimitError(
                f"radix sort: {count} keys need {blocks} workgroups, beyond the "
                f"{max_keys(self.bits, top)} keys one sort takes on this GPU ({top} workgroups "
                f"per dispatch)")
        if count != self.count:
            for i, buf in enumerate(self.params):
                self.device.queue.write_buffer(buf, 0, RADIX_PARAMS.pack(
                    digit=np.array([self.bits * i, count, blocks, 0], np.uint32)))
            self.count = count
        pairs = [(keys, values), (keys_swap, values_swap)]

        def group(i, source):
            return RADIX_BINDINGS.bind_group(self.device, {
                "radix": self.params[i], "keys_in": pairs[source][0],
                "values_in": pairs[source][1], "keys_out": pairs[1 - source][0],
                "values_out": pairs[1 - source][1], "counts": counts})
        self.groups = [group(i, i % 2) for i in range(self.passes)]
        # an odd count leaves the result in the swap pair: copy reads it from there
        self.copy_group = group(0, 1) if self.passes % 2 else None

    def record(self, cp):
        """Record the passes into compute pass `cp`; the result is back in keys/values."""
        blocks = sort_blocks(self.count)
        for group in self.groups:
            cp.set_bind_group(0, group)
            cp.set_pipeline(self.pipelines["count"])
            cp.dispatch_workgroups(blocks, 1, 1)
            if blocks <= self.one_scan_blocks:
                cp.set_pipeline(self.scan_one)
                cp.dispatch_workgroups(1, 1, 1)
            else:
                cp.set_pipeline(self.pipelines["scan"])
                cp.dispatch_workgroups(self.digits, 1, 1)
            cp.set_pipeline(self.pipelines["scatter_local" if self.local else "scatter"])
            cp.dispatch_workgroups(blocks, 1, 1)
        if self.copy_group is not None:
            cp.set_bind_group(0, self.copy_group)
            cp.set_pipeline(self.pipelines["copy"])
            cp.dispatch_workgroups(blocks, 1, 1)

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in self.params)
