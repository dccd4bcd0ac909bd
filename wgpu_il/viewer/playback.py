"""The viewer's animation playback: a scene's glTF animations played by the wall clock, paused,
stepped and scrubbed from the keyboard (`wgpu-il view --animation NAME|INDEX --start S
--no-loop --no-play`, `Viewer(animation=, start=, loop=, play=)`).

Each pose is the scene sampled by `Scene.evaluate(t, animation, loop)`, the code `animate`
poses its frames with (scenes/animation.py): no second sampler. The renderer then does what it
does for `animate`'s frames: it re-uploads the meshes that moved and rebuilds (or, with
--bvh-refit, refits) the world-space shadow structures their blockers changed
(structure_builds "on-change"). The scene's lights follow the animation until one is moved by
hand (its controller then holds the light as moved; resetting it follows the animation again),
and so does the view: at home it is the scene camera's, animated or not; an orbit, pan or zoom
makes it the user's, and r goes back to following.

Time runs over the played animations' span [first key, last key]: with `loop` (the viewer's
default) the clock wraps at the end of the longest one (shorter ones repeat within it, as
`animate --loop` plays them; the end itself, where the panel's slider goes, shows the pose
the loop reaches there, its last, not the first again), without it playback stops at the last pose (play again restarts
it). The clock is the wall clock's, so a slow frame rate skips poses rather than slowing the
animation, but a stall (a compile, a window drag) advances it by at most MAX_PLAY_DT (1 s).
"""

from __future__ import annotations

import math
import numbers

from ..errors import SceneError
from ..scenes.animation import animation_option

#: one press of a step key: a frame of `animate`'s default --fps (24)
STEP_SECONDS = 1 / 24
#: animation seconds per wall second while a step key is held (Shift: SCRUB_FAST times that)
SCRUB_RATE = 1.0
SCRUB_FAST = 4.0
#: the most a frame advances the clock: a stall (a compile, a window drag) is not a jump through
#: the animation. A second, not less: on lavapipe a frame takes 0.1-0.7 s (a 400×300 window of
#: the occluder at its 0.5 scale: 0.4 s), and a cap of 0.25 s played the animation slower there
MAX_PLAY_DT = 1.0
#: the step keys (rendercanvas names) and their direction: held, they scrub (Viewer.update)
SCRUB_KEYS = {";": -1, "'": 1}


def _seconds(t, what: str) -> float:
    if not (isinstance(t, numbers.Real) and not isinstance(t, bool) and math.isfinite(t)):
        raise SceneError(f"{what} must be a finite number of seconds, got {t!r}")
    return float(t)


class Playback:
    """Where the scene's animation is: `time` (seconds), `playing`, and what is played
    (`animation`: an Animation, or None for all of them). A scene without animations has an
    inactive playback (`active` False): nothing plays and the keys say so."""

    def __init__(self, scene, animation=None, *, play: bool = True, loop: bool = True,
                 start: float = 0.0):
        _seconds(start, "the animation's start time")
        self.scene = scene
        self.animation = animation_option(scene, animation)  # one line for a wrong one
        played = scene.animations if self.animation is None else [self.animation]
        self.begin = min((a.start for a in played), default=0.0)
        self.end = max((a.end for a in played), default=0.0)
        self.loop = bool(loop)
        self.playing = False
        # a start before the first key is the first key (glTF holds it there): wrapped, the
        # default 0 of an animation keyed over [1/24 s, 2 s] (Blender's frame 1) opened
        # looping a frame before its end, not at its start
        self.time = self._within(max(float(start), self.begin))
        # at the end of an animation that does not loop (--start past it) nothing would move:
        # paused there (the window's first line said "playing" of a pose that never changed;
        # play starts it over, as at any end)
        self.playing = bool(play) and self.moves and (self.loop or self.time < self.end)
        self._posed = None  # the time the scene was last posed at

    @property
    def active(self) -> bool:
        """The scene has animations (one of a single key time is a pose: active, still)."""
        return bool(self.scene.animations)

    @property
    def moves(self) -> bool:
        return self.active and self.end > self.begin

    @property
    def label(self) -> str:
        if self.animation is not None:
            return f"animation {self.animation.name!r}"
        n = len(self.scene.animations)
        return (f"animation {self.scene.animations[0].name!r}" if n == 1
                else f"{n} animations at once")

    def _within(self, t: float) -> float:
        """`t` on the clock's span: wrapped with `loop` (a time on the span as it is: its end
        too, the panel slider's end, which wrapped to the first pose), else held at its ends."""
        span = self.end - self.begin
        if span <= 0:
            return self.begin
        if self.loop and not self.begin <= t <= self.end:
            return self.begin + (t - self.begin) % span
        return min(max(t, self.begin), self.end)

    def advance(self, dt: float) -> None:
        """The clock after `dt` wall seconds (while playing); without `loop` it stops at the
        end."""
        if not self.playing or dt <= 0:
            return
        t = self.time + min(dt, MAX_PLAY_DT)
        if not self.loop and t >= self.end:
            self.playing = False
        self.time = self._within(t)

    def seek(self, t: float) -> None:
        # checked here, at the call (Viewer.set_time): a NaN reached Scene.evaluate only in the
        # next draw, whose SceneError the canvas printed as a traceback, every frame after
        self.time = self._within(_seconds(t, "the animation time"))

    def step(self, seconds: float) -> None:
        """Move the clock by `seconds` (a step key: playback pauses, so the step is seen)."""
        self.playing = False
        self.seek(self.time + seconds)

    def toggle(self) -> bool:
        """Play or pause; play at the end of a non-looping animation starts it over."""
        if not self.moves:
            return False
        if not self.playing and not self.loop and self.time >= self.end:
            self.time = self.begin
        self.playing = not self.playing
        return self.playing

    def pose(self) -> bool:
        """Pose the scene at `time` if it is not posed there yet; True if it was posed now."""
        if not self.active or self._posed == self.time:
            return False
        t = self.time
        if self.loop and t >= self.end > self.begin:
            # the end of a loop is the pose the loop reaches there, its last, as the slider and
            # the HUD say: evaluate's loop wraps the end itself to the first key. Just before
            # it, at float64 precision, is each animation's pose there (a shorter one's, in its
            # own repeat) and, at the float32 precision of key times, the last key itself
            t = math.nextafter(self.end, -math.inf)
        self.scene.evaluate(t, self.animation, self.loop)
        self._posed = self.time
        return True

    def describe(self, shown: float | None = None) -> str:
        """The HUD's line: what plays, the time (`shown`: that of the frame on screen, which
        with frames in flight is a draw behind the clock), and the state."""
        t = self.time if shown is None else shown
        state = ("playing" if self.playing else "paused") if self.moves else "a pose (one key time)"
        loop = ", loops" if self.loop and self.moves else ""
        return f"{self.label}: {t:.2f} / {self.end:.2f} s, {state}{loop}"


class PlaybackActions:
    """The Viewer's animation keys and panel controls (Space/Enter, ; and ', Home). A mixin of
    `app.Viewer`, which has `playback`, `scene`, `camera_ctl`, `lights` and `_say`."""

    def _playback_says(self) -> bool:
        if self.playback.active:
            return False
        self._say("the scene has no animation to play")
        return True

    def toggle_play(self):
        if self._playback_says():
            return
        if not self.playback.moves:
            self._say(f"{self.playback.label} is a single pose: nothing to play")
            return
        self.playback.toggle()
        self._say(self.playback.describe())

    def step_time(self, frames: int):
        """Step the animation by `frames` frames of STEP_SECONDS (negative: back), paused."""
        if not self._playback_says():
            self.playback.step(frames * STEP_SECONDS)
            self._say(self.playback.describe())

    def rewind(self):
        if not self._playback_says():
            self.playback.seek(self.playback.begin)
            self._say(self.playback.describe())

    def set_time(self, t: float):
        """Show the animation at `t` seconds (the panel's slider; the API)."""
        if not self._playback_says():
            self.playback.seek(t)

    def _scrub(self, held: dict, now: float, dt: float, hold_delay: float, shift: bool):
        """Held step keys scrub the clock (after `hold_delay`, as held arrows aim the light)."""
        for key, since in held.items():
            if key in SCRUB_KEYS and now - since > hold_delay and self.playback.active:
                rate = SCRUB_RATE * (SCRUB_FAST if shift else 1.0)
                self.playback.step(SCRUB_KEYS[key] * rate * dt)

    def _pose_scene(self):
        """Before a frame: the scene at the playback's time. The lights nobody moved by hand
        take their animated place in their controllers too (a hand edit then starts from where
        the light is), and the view at home follows the scene's camera."""
        if not self.playback.pose():
            return
        for controller in self.lights.controllers:
            if not controller.changed:
                controller.reset()
        self.camera_ctl.follow(self.scene_camera)  # the chosen one (viewer/cameras.py)
