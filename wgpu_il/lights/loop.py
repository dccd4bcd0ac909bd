"""The frame of several light views (several lights, a point light's six cube faces, the
emissive meshes' view): which passes run once and which once per view, and their recording
(Renderer.encode_frame calls record_light_views when the frame has more than one view).
docs/ARCHITECTURE.md, "Several lights per frame"."""

from __future__ import annotations

from ..frame.pass_list import after_lights
from ..frame.replay import record_pass
from ..passes.base import shadows_on
from ..passes.blocked import BlockedLightPass, StructureBuildPass
from ..passes.blocked_blur import BlockedBlurPass
from ..passes.direct import DirectLightPass, UnshadowedDirectPass
from ..passes.direct_batch import BATCHED_KINDS, DirectBatchPass, batched_views, batches, batching, record_batch
from ..passes.direct_traced import DirectTracedPass
from ..passes.far_field import FarUpsamplePass, NearUpsamplePass
from ..passes.gbuffer import GBufferPass
from ..passes.light_sum import LightSumPass
from ..passes.shadow_map import ShadowMapPass
from ..passes.upsample import BilateralUpsamplePass
from .view_structures import builds_per_view

#: passes recorded once per frame however many lights there are (before and after the light
#: loop): the G-buffer and the world-space shadow structure's build (a light-space structure's
#: is per light view: lights/view_structures.py); after it, frame.pass_list.after_lights(): the second
#: bounce, temporal filter, composite and tonemap of the light-summed textures, and the passes
#: added by register_pass. Every other pass runs once per light.
ONCE_BEFORE_LIGHTS = (GBufferPass, StructureBuildPass)
#: with several light views, recorded once on the punctual views' low-res sums (light_sum.py)
UPSAMPLING_PASSES = (BilateralUpsamplePass, NearUpsamplePass, FarUpsamplePass, BlockedBlurPass)
#: what a light over the `max_il_lights` budget records: its direct light only
DIRECT_PASSES = (ShadowMapPass, DirectLightPass, DirectTracedPass)
#: what a light over the `max_shadowed_lights` budget does not record: its shadow map (raster),
#: shadowed direct light (UnshadowedDirectPass instead) and its blocked IL
SHADOW_PASSES = (ShadowMapPass, DirectLightPass, DirectTracedPass, BlockedLightPass,
                 BlockedBlurPass, StructureBuildPass)


def record_light_views(renderer, encoder, contexts):
    """Several light views: the G-buffer and the structure's build once (a light-space
    structure's: per view, before its blocked IL); for each punctual view its passes (RSM,
    shadow map, direct, VPL maps, IL, blocked IL), summed after each at low resolution
    (passes/light_sum.py); the sums' upsampling and blur once; the emissive view; then
    the second bounce, temporal, composite and tonemap once."""
    first, emissive = contexts[0], None
    renderer._light_kind = first.light_kind
    before = tuple(cls for cls in ONCE_BEFORE_LIGHTS  # a light map: built per light view
                   if not (cls is StructureBuildPass and builds_per_view(first)))
    after = after_lights()
    once = before + after + UPSAMPLING_PASSES
    for p in renderer.active_passes():
        if isinstance(p, before):
            record_pass(encoder, p, first)  # the structure's build: live in a replay
    light_sum = light_sum_pass(renderer)
    light_sum.begin()
    # the direct-only views of the built-in kinds: lit together after the loop, not one by one
    batched_list = batched_views(renderer, contexts)
    batched = {id(c) for c in batched_list}
    for c in contexts:
        if c.emissive_view:  # the last view: after the punctual views' upsampling
            emissive = c
            continue
        if id(c) in batched:
            continue
        renderer._light_kind = c.light_kind
        for p in renderer.active_passes():
            if isinstance(p, once) or not (c.light_il or isinstance(p, DIRECT_PASSES)):
                continue
            if not c.light_shadowed and isinstance(p, SHADOW_PASSES):
                # over the shadow budget: no shadow map, no trace; lit with visibility 1
                if isinstance(p, (DirectLightPass, DirectTracedPass)):
                    renderer._instance(UnshadowedDirectPass).record(encoder, c)
                continue
            record_pass(encoder, p, c)
        for hook in renderer.light_view_hooks:  # the lock knows (core/threads.py: no deadlock)
            renderer.lock.run_hook(hook, encoder, c)
        light_sum.add_light(encoder, c, il=c.light_il, blocked=c.light_shadowed, lowres=True)
    if batched:  # their direct light, a few dispatches for them all (passes/direct_batch.py)
        record_batch(renderer, encoder, first, batched_list, light_sum)
    light_sum.finish_lowres(encoder, first)
    renderer._light_kind = first.light_kind
    for p in renderer.active_passes():
        # not the second bounce's upsampler, a FarUpsamplePass too: recorded here, before this
        # frame's second bounce, it added the last frame's into il.upsampled, and a reused
        # renderer's frames of several views drifted brighter (4–9 %, 47 % after a mesh moved)
        if isinstance(p, UPSAMPLING_PASSES) and not isinstance(p, after):
            record_pass(encoder, p, first)
    if emissive is not None:  # its own passes, no direct light (lights/emissive.py)
        light_sum.add_light(encoder, first, direct=False)
        renderer._emissive.record(encoder, emissive, light_sum, renderer._instance_of(
            BlockedLightPass, first.settings) if shadows_on(emissive.settings) else None)
    light_sum.finish(encoder, first)
    for p in renderer.active_passes():
        if isinstance(p, after):
            record_pass(encoder, p, first)


def light_sum_pass(renderer) -> LightSumPass:
    if renderer._light_sum is None:
        renderer._light_sum = LightSumPass(renderer.gpu, renderer.settings)
    return renderer._light_sum


def light_view_passes(renderer, contexts) -> list:
    """Every pass instance a frame of several light views records (record_light_views): each
    of its light kinds' active passes, the light sum, the unshadowed direct light of a view
    over the shadow budget and the batch of direct-only views (passes/direct_batch.py); what
    FrameReplay.views_key keys a replay by."""
    # each distinct kind, and each distinct (kind, flags): what decides what a view records,
    # then walked once each, not every view's (the walks over every view cost ~0.9 ms of every
    # frame of 1,500 views on lavapipe, benchmarks/many_lights.py). Kinds by identity: hashing
    # a LightKind dataclass costs ~20 µs (frame/plan.py other_kinds)
    view_kinds = [c.light_kind for c in contexts]
    distinct = dict(zip(map(id, view_kinds), view_kinds))  # in the order first seen
    kinds = {}
    for kind in distinct.values():
        kinds.setdefault(kind.key, kind)
    sorts = {(id(c.light_kind), c.light_il, c.light_shadowed, c.emissive_view) for c in contexts}
    on = batching(renderer, contexts)
    batched, unshadowed = set(), set()  # kinds by id: the batch's; those over the shadow budget
    for kind, il, shadowed, emissive in sorts:
        if on and batches(distinct[kind], il, shadowed, emissive):
            batched.add(kind)
        elif not shadowed:  # over the shadow budget and not the batch's: lit unshadowed
            unshadowed.add(kind)
    saved, passes = renderer._light_kind, []
    try:
        for kind in kinds.values():
            renderer._light_kind = kind
            passes += renderer.active_passes()
            if id(kind) in unshadowed:
                passes.append(renderer._instance(UnshadowedDirectPass))
        for kind in (each for each in BATCHED_KINDS if id(each) in batched):  # batch_kinds'
            renderer._light_kind = kind
            passes.append(renderer._instance(DirectBatchPass))
    finally:
        renderer._light_kind = saved
    passes.append(light_sum_pass(renderer))
    return list({id(p): p for p in passes}.values())
