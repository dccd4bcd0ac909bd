"""Stable LSD radix sort of (u32 key, u32 value) pairs on the GPU (wgsl/radix_sort.wgsl): 4-bit
digits, 8 passes for 32-bit keys, ping-ponging two buffer pairs so that the result lands back in
the first pair. Used by the BVH build (passes/structures/bvh.py) to sort Morton codes; any pass
that sorts keys can record it into its own compute pass."""

from __future__ import annotations

import numpy as np
import wgpu

from ..bindings import Group, Storage, Uniform, compute_pipelines
from ..errors import DeviceLimitError
from ..layouts import RADIX_PARAMS

#: 4-bit digits, 8 passes for 32-bit keys, blocks of 2048 keys (radix_sort.wgsl: 128 threads ×
#: 16 keys per workgroup)
RADIX_BITS, RADIX_PASSES, RADIX_BLOCK = 4, 8, 2048
DIGITS = 1 << RADIX_BITS

RADIX_BINDINGS = Group((Uniform("radix", RADIX_PARAMS), Storage("keys_in"), Storage("values_in"),
                        Storage("keys_out", rw=True), Storage("values_out", rw=True),
                        Storage("counts", rw=True)), "radix sort")


def sort_blocks(count: int) -> int:
    return max(1, -(-count // RADIX_BLOCK))


def counts_bytes(count: int) -> int:
    """Size of the digit-count scratch buffer for `count` keys (its length bounds the scan)."""
    return 4 * DIGITS * sort_blocks(count)


class RadixSort:
    """The sort's pipelines and per-pass uniforms; `bind` names the buffers, `record` sorts."""

    def __init__(self, gpu):
        self.gpu = gpu
        self.device = d = gpu.device
        self.pipelines = compute_pipelines(d, "radix_sort.wgsl", {0: RADIX_BINDINGS},
                                           ["count", "scan", "scatter"])
        self.params = [d.create_buffer(
            label=f"radix pass {i}", size=RADIX_PARAMS.size,
            usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
            for i in range(RADIX_PASSES)]
        self.count = 0
        self.groups = None

    def bind(self, count: int, keys, values, keys_swap, values_swap, counts):
        """Sort `count` pairs in (keys, values), through (keys_swap, values_swap) and `counts`
        (counts_bytes(count) bytes)."""
        blocks = sort_blocks(count)
        top = self.gpu.limit("max-compute-workgroups-per-dimension")
        if blocks > top:
            raise DeviceLimitError(f"radix sort: {count} keys need {blocks} workgroups, beyond "
                                   f"this GPU's {top} per dispatch")
        if count != self.count:
            for i, buf in enumerate(self.params):
                self.device.queue.write_buffer(buf, 0, RADIX_PARAMS.pack(
                    digit=np.array([RADIX_BITS * i, count, blocks, 0], np.uint32)))
            self.count = count
        pairs = [(keys, values), (keys_swap, values_swap)]
        self.groups = [RADIX_BINDINGS.bind_group(self.device, {
            "radix": self.params[i], "keys_in": pairs[i % 2][0], "values_in": pairs[i % 2][1],
            "keys_out": pairs[1 - i % 2][0], "values_out": pairs[1 - i % 2][1], "counts": counts})
            for i in range(RADIX_PASSES)]

    def record(self, cp):
        """Record the 8 passes into compute pass `cp` (an even count: the result is back in
        keys/values)."""
        blocks = sort_blocks(self.count)
        for group in self.groups:
            cp.set_bind_group(0, group)
            cp.set_pipeline(self.pipelines["count"])
            cp.dispatch_workgroups(blocks, 1, 1)
            cp.set_pipeline(self.pipelines["scan"])
            cp.dispatch_workgroups(1, 1, 1)
            cp.set_pipeline(self.pipelines["scatter"])
            cp.dispatch_workgroups(blocks, 1, 1)

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in self.params)
