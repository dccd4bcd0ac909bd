"""Pass 7b, temporal filter (optional, `temporal` > 0): an exponential moving average of the net
indirect irradiance (IL − blocked IL) over frames, reprojected through last frame's camera.

The kernel gather flickers when the light moves: RSM texels slide across geometric edges and
VPLs near a receiver come and go (benchmarks/temporal_stability.md). Blending with history of
weight α lowers that noise by √((1−α)/(1+α)) (α = 0.8: to 47 %) at the price of lag: after a
sudden change the old light fades as α^frames (α = 0.8: to 11 % after 10 frames)."""

from __future__ import annotations

import numpy as np

from ..gpu.bindings import StorageTexture, Texture, Uniform
from ..gpu.layouts import TEMPORAL_PARAMS
from .base import ComputePass, Output, Pass, shadows_on

#: history is reused where last frame saw a point within this fraction of the eye distance
#: (1 %: G-buffer positions of one surface agree far better; other surfaces differ far more)
POSITION_TOLERANCE = 0.01


class TemporalFilterPass(ComputePass):
    name = "temporal"
    shader = "temporal.wgsl"
    bindings = (Uniform("params", TEMPORAL_PARAMS, dynamic=True), Texture("il_irradiance"),
                Texture("blocked_irradiance"), Texture("history"), Texture("history_position"),
                StorageTexture("temporal_out"))
    outputs = (Output("il.temporal", "rgba32float", "full"),
               Output("temporal.history", "rgba32float", "full", scratch=True),
               Output("temporal.history_position", "rgba32float", "full", scratch=True))

    def record(self, encoder, ctx):
        t = ctx.textures
        history_valid, previous_clip, eye = ctx.temporal
        shadows, alpha = shadows_on(ctx.settings), ctx.settings.temporal
        key = (history_valid, np.asarray(previous_clip).tobytes(), tuple(eye), shadows, alpha)
        params = self.param_slot(ctx, key, lambda: TEMPORAL_PARAMS.pack(
            previous_clip_from_world=previous_clip, eye=[*eye, 1.0],
            flags=[int(history_valid), int(shadows), 0, 0],
            weights=[alpha, POSITION_TOLERANCE, 0, 0]))
        bg = self.bind(ctx.generation, {
            "params": ctx.uniforms, "il_irradiance": t["il.upsampled"],
            "blocked_irradiance": t["shadow.blocked"], "history": t["temporal.history"],
            "history_position": t["temporal.history_position"], "temporal_out": t["il.temporal"]})
        self.dispatch(encoder, ctx, bg, *ctx.full, (params,))


class TemporalHistoryPass(Pass):
    """After the composite: this frame's result and positions become next frame's history
    (texture copies, untimed)."""

    name = "temporal_history"

    def __init__(self, gpu, settings=None, light_kind=None):
        pass

    def record(self, encoder, ctx):
        t, size = ctx.textures, ctx.full
        extent = (size[0], size[1], 1)
        for source, target in (("il.temporal", "temporal.history"),
                               ("gbuffer.position", "temporal.history_position")):
            encoder.copy_texture_to_texture({"texture": t.texture(source)},
                                            {"texture": t.texture(target)}, extent)
