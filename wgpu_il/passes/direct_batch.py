"""The direct light of every direct-only light of a built-in kind in a few dispatches: the lights
beyond both budgets (`max_il_lights`, `max_shadowed_lights`), lit with visibility 1, summed per
pixel in one loop over the lights (wgsl/direct_batch.wgsl), one pipeline per light kind (its
`<light>` radiometry as it is).

Why: each such light view recorded two dispatches of its own (UnshadowedDirectPass and its
light sum; a point light twelve, one pair per cube face), so 1,000 lights recorded ~3,000
dispatches a frame, ~15 ms of wgpu-native's CPU and most of lavapipe's GPU time
(benchmarks/results/many-lights-lavapipe-2026-12-18.md). Batched: one dispatch and one light
sum per kind and LIGHTS_PER_DISPATCH lights.

What it reads: the light views' own uniform slots (the frame's uniform buffer, bound as a
storage array of 256-byte slots), so a light edited between frames is read as its views are
written (Renderer.begin_frame, before any pass, replayed frames too), and a buffer of each
light's slot index (`lights.direct_batch`, one u32 a light: a point light's first face, whose
`whole_light` picks the face per pixel, so the whole sphere is one record). Those indices are
the views' slots, which frame/replay.py's views_key holds, so a replayed frame's buffer is
what its recording wrote. Its output is `direct`, added into the frame's sum by
LightSumPass.add_light as a light view's direct light is: Frame.buffers["direct"] is the sum
of every light as before.

Only the built-in kinds (BATCHED_KINDS): a kind added from outside the package keeps the
per-view path (its WGSL has no `whole_light`, and its struct could need more than one view);
so does every frame with light-view hooks (they copy out each view's own textures)."""

from __future__ import annotations

import numpy as np

from ..gpu.bindings import Storage, StorageTexture, Uniform
from ..gpu.layouts import DIRECT_BATCH_PARAMS
from ..gpu.uniforms import SLOT_ALIGNMENT
from ..lights.kinds import DIRECTIONAL, POINT, SPOT
from .base import ComputePass, Output

#: how many lights one dispatch sums at most: lavapipe ends an invocation's loops after 65,535
#: iterations in all, so the batch is split into dispatches of at most this many (each with
#: its own light sum). A module constant so that a test can lower it (the split with few lights)
LIGHTS_PER_DISPATCH = 4096
#: False: every direct-only light records its own views' passes (the per-view path), as before
#: the batch; tests compare the two
ENABLED = True
#: the kinds whose WGSL defines `whole_light` (wgsl/lights/*.wgsl)
BATCHED_KINDS = (SPOT, POINT, DIRECTIONAL)
_BATCHED_IDS = frozenset(map(id, BATCHED_KINDS))
#: the storage buffer of the lights' slot indices (Textures.buffer)
RECORDS = "lights.direct_batch"
#: the shader's LightSlot is 256 bytes (@size(256)): the slots' spacing, a multiple of it
assert SLOT_ALIGNMENT == 256


def batching(renderer, contexts) -> bool:
    """The batch may light views of the frame of `contexts`: it is on (ENABLED), the frame has
    no light-view hooks and several views, and its uniform buffer fits a storage binding."""
    if not ENABLED or renderer.light_view_hooks or len(contexts) < 2:
        return False
    first = contexts[0]
    # ~500,000 views past it: the per-view path, which binds one slot at a time
    return first.uniforms.buffer.size <= first.gpu.limit("max-storage-buffer-binding-size")


def batches(kind, il, shadowed, emissive) -> bool:
    """A view of `kind` with these flags (FrameContext's light_il, light_shadowed, emissive_view)
    is the batch's, in a frame it is batching: beyond both budgets, of a built-in kind."""
    return not (il or shadowed or emissive) and id(kind) in _BATCHED_IDS


def batched_views(renderer, contexts) -> list:
    """The light views of `contexts` the batch lights (in order): those beyond both budgets, of
    a built-in kind, with no light-view hooks, while the frame's uniform buffer fits a storage
    binding. [] when the batch is off (ENABLED)."""
    if not batching(renderer, contexts):
        return []
    kinds = _BATCHED_IDS  # by identity, a set: twice a frame over every view (1,500 at 1,000 lights)
    return [c for c in contexts if not (c.light_il or c.light_shadowed or c.emissive_view)
            and id(c.light_kind) in kinds]


def batch_kinds(views) -> list:
    """The light kinds of the batched `views`, each once, in BATCHED_KINDS' order."""
    return [kind for kind in BATCHED_KINDS if any(c.light_kind is kind for c in views)]


class DirectBatchPass(ComputePass):
    name = "direct_batch"
    shader = "direct_batch.wgsl"
    light_dependent = True
    bindings = (Uniform("batch", DIRECT_BATCH_PARAMS, dynamic=True),
                Storage("slots", "array<LightSlot>"), Storage("records", "array<u32>"),
                StorageTexture("direct_out"))
    outputs = (Output("direct", "rgba32float", "full"),)

    @staticmethod
    def key(settings):
        return "batch"

    def record_lights(self, encoder, ctx, records, first: int, count: int, light_sum):
        """Records [first, first + count) of the `records` buffer (this pass's kind), in
        dispatches of at most LIGHTS_PER_DISPATCH lights, each added to the frame's direct sum."""
        t = ctx.textures
        for start in range(first, first + count, LIGHTS_PER_DISPATCH):
            n = min(LIGHTS_PER_DISPATCH, first + count - start)
            slot = self.param_slot(ctx, (start, n), lambda start=start, n=n: DIRECT_BATCH_PARAMS.pack(
                lights=[start, n, 0, 0]), name=f"batch{start}")
            # bound after the slot is added: a slot that grew the buffer binds the new one
            bg = self.bind(ctx.generation, {"batch": ctx.uniforms, "slots": _slots(ctx),
                                            "records": records, "direct_out": t["direct"]})
            self.dispatch(encoder, ctx, bg, *ctx.full, (slot,))
            light_sum.add_light(encoder, ctx, il=False, blocked=False)


def _slots(ctx):
    """The frame's uniform buffer as the `slots` binding: whole, or its first
    max-storage-buffer-binding-size bytes where the batch's own params (added after
    batched_views checked the buffer's size) grew it past that limit by doubling; every light
    view's slot lies below the size checked. Bound whole, such a buffer was a validation error
    on a device at its limit."""
    buffer = ctx.uniforms.buffer
    limit = ctx.gpu.limit("max-storage-buffer-binding-size")
    if buffer.size <= limit:
        return buffer  # the bind groups' cache keys it by identity: one group a buffer
    return {"buffer": buffer, "offset": 0, "size": limit // SLOT_ALIGNMENT * SLOT_ALIGNMENT}


def record_batch(renderer, encoder, ctx, views, light_sum):
    """The batched `views` (batched_views) of the frame of `ctx` (its first view): their slot
    indices into the RECORDS buffer, a light's first view each (a point light: face 0), by
    kind; then each kind's dispatches."""
    lights = [c for c in views if c.projection.face <= 0]
    kinds = batch_kinds(lights)
    order = [[c.light_offset // SLOT_ALIGNMENT for c in lights if c.light_kind is kind]
             for kind in kinds]
    indices = np.array([i for part in order for i in part] or [0], np.uint32)
    records = ctx.textures.buffer(RECORDS, max(indices.nbytes, 16))
    # written where the frame is recorded: the indices are the views' slots, which a replay's
    # key holds (frame/replay.py views_key), so a replayed frame's are what its recording wrote
    renderer.device.queue.write_buffer(records, 0, indices.tobytes())
    saved, first = renderer._light_kind, 0
    try:
        for kind, part in zip(kinds, order):
            renderer._light_kind = kind
            renderer._instance(DirectBatchPass).record_lights(encoder, ctx, records, first,
                                                             len(part), light_sum)
            first += len(part)
    finally:
        renderer._light_kind = saved
