"""Pass 7b, temporal filter (optional, `temporal` > 0): an exponential moving average of the net
indirect irradiance (IL − blocked IL) over frames, reprojected through last frame's camera.

The kernel gather flickers when the light moves: RSM texels slide across geometric edges and
VPLs near a receiver come and go (benchmarks/temporal_stability.md). Blending with history of
weight α lowers that noise by √((1−α)/(1+α)) (α = 0.8: to 47 %) at the price of lag: after a
sudden change the old light fades as α^frames (α = 0.8: to 11 % after 10 frames)."""

from __future__ import annotations

from .. import gpu as g
from ..layouts import TEMPORAL_PARAMS
from .base import ComputePass, Output

#: history is reused where last frame saw a point within this fraction of the eye distance
#: (1 %: G-buffer positions of one surface agree far better; other surfaces differ far more)
POSITION_TOLERANCE = 0.01


class TemporalFilterPass(ComputePass):
    name = "temporal"
    shader = "temporal.wgsl"
    outputs = (Output("il.temporal", "rgba32float", "full"),
               Output("temporal.history", "rgba32float", "full", scratch=True),
               Output("temporal.history_position", "rgba32float", "full", scratch=True))

    def __init__(self, gpu):
        super().__init__(gpu)
        self.params = g.uniform_buffer(self.device, TEMPORAL_PARAMS, "temporal params")

    def record(self, encoder, timer, t, size, weight, history_valid, previous_clip, eye,
               shadows_on):
        self.device.queue.write_buffer(self.params, 0, TEMPORAL_PARAMS.pack(
            previous_clip_from_world=previous_clip, eye=[*eye, 1.0],
            flags=[int(history_valid), int(shadows_on), 0, 0],
            weights=[weight, POSITION_TOLERANCE, 0, 0]))
        bg = self.bind(t.generation(), [
            self.params, t["gbuffer.position"], t["il.upsampled"], t["shadow.blocked"],
            t["temporal.history"], t["temporal.history_position"], t["il.temporal"]])
        self.dispatch(encoder, timer, bg, *size)

    def keep_history(self, encoder, t, size):
        """After the frame: this frame's result and positions become next frame's history."""
        extent = (size[0], size[1], 1)
        for source, target in (("il.temporal", "temporal.history"),
                               ("gbuffer.position", "temporal.history_position")):
            encoder.copy_texture_to_texture({"texture": t.texture(source)},
                                            {"texture": t.texture(target)}, extent)
