"""`wgpu-il animate`'s frame times: how many frames a sequence has and the animation time of each
(output/animate.py poses frame i at `Timeline.time(i)`).

Without `--frames` the sequence is the animation itself:
- not looping: from `--start` to the animation's end at 1/fps steps, the last frame at or past
  the end, so it shows the end pose (a span that is no whole number of frames, 1.75 s at 2 fps
  from 0.25 s, stopped a frame short of it: the end pose was never shown). A frame time counts
  as at the end where the sampler reads it as the last key: at the key times' float32
  precision (scenes/animation.Sampler.sample), so a float32 key "0.1" at 10 fps has 2 frames,
  not a third copy of the end pose;
- `--loop`: one loop, N = round(T·fps) frames over the loop's length T (the played animations'
  span [first key, last key], as the viewer's clock loops), at t = start + i·T/N for i in
  0..N-1. Played looping, the sequence is seamless: frame N would be frame 0 again, so it is
  not written (the sequence from 0 to T at 1/fps ended on t = T, which Scene.evaluate's loop
  wraps to the first pose: frame 0 twice at every seam of a looping GIF). The step is T/N,
  1/fps where T·fps is a whole number, else within half a frame over the loop of it.
A start before the first key is the first key when looping (as the viewer's: glTF holds the
first pose there, and wrapped, the default 0 of a loop keyed over [1/24 s, 2 s] began a frame
before its end). `--frames N` keeps the 1/fps step: N frames of animation time, wrapping
(--loop) or holding the last pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError

DEFAULT_FRAMES = 48  # without an animation to set the length: 2 s at 24 fps


@dataclass(frozen=True)
class Timeline:
    frames: int
    start: float  # the animation time of frame 0, seconds
    step: float  # seconds of animation time per frame

    def time(self, i: int) -> float:
        return self.start + i * self.step

    def times(self) -> list[float]:
        return [self.time(i) for i in range(self.frames)]


def _at_end(t: float, end: float) -> bool:
    """`t` reads as the last key `end` (or past it): at the float32 precision of key times."""
    return float(np.float32(t)) >= end if abs(t) < 1e38 else t >= end


def plan_timeline(scene, frames, fps: float, start: float, animation, loop: bool,
                  others_move: bool) -> Timeline:
    """The frames and their times (module docstring). `animation`: an Animation or None (all
    of them); `others_move`: an orbit or light sweep moves something else. Frames past
    MAX_FRAMES are refused; a still from a start at or past a non-looping end is a
    SettingsError naming the fixes."""
    from ..core.limits import MAX_FRAMES, check_frame_plan

    played = scene.animations if animation is None else [animation]
    begin = min((a.start for a in played), default=0.0)
    end = max((a.end for a in played), default=0.0)
    moves = bool(played) and end > begin
    if loop and moves:
        start = max(start, begin)
    if frames is not None:
        return Timeline(frames, start, 1.0 / fps)
    if not moves:  # no animations, or poses of one key time: as still as none
        return Timeline(DEFAULT_FRAMES, start, 1.0 / fps)
    if loop:
        span = (end - begin) * fps
        if span > MAX_FRAMES:
            check_frame_plan(math.ceil(min(span, 1e300)), fps, f"a loop ({end - begin:.3g} s)")
        n = max(1, round(span))
        return Timeline(n, start, (end - begin) / n)
    if end <= start:
        if others_move:
            return Timeline(DEFAULT_FRAMES, start, 1.0 / fps)
        # "the animation's length" from there is none: DEFAULT_FRAMES copies of its last pose
        # were written without a word (a GIF of one frame, 48 × 40 ms long)
        raise SettingsError(
            f"--start {start:g} s is at or past the end of the animation "
            f"({end:g} s): every frame would be its last pose; start before {end:g} s, "
            "add --loop, or give --frames N for that still")
    span = (end - start) * fps
    if span > MAX_FRAMES:
        check_frame_plan(math.ceil(min(span, 1e300)), fps, f"the animation ({end - start:.3g} s)")
    # k: the first frame at the end; the frames before it and that one are the sequence
    k = max(0, math.ceil(span - 1e-9))
    while k > 0 and _at_end(start + (k - 1) / fps, end):
        k -= 1
    while not _at_end(start + k / fps, end):  # float rounding of span
        k += 1
    return Timeline(k + 1, start, 1.0 / fps)
