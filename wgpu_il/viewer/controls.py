"""The viewer's input model: key bindings, the camera controller (`OrbitCamera`: orbit, pan,
zoom, fly) and the light controller (`LightController`: aim, move, cone, intensity), and the
default camera and light for scenes that bring none. Pure numpy: no window, no GPU."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.messages import warn
from ..scene import Camera, Scene, SpotLight

ORBIT_RADIANS_PER_PIXEL = 0.006   # 180° for a 520-pixel drag
AIM_RADIANS_PER_PIXEL = 0.004     # light aiming by Ctrl-drag: a little finer than orbiting
PITCH_LIMIT = math.radians(89.0)  # orbit/fly pitch stops short of the poles (look_at needs an up)
ZOOM_PER_NOTCH = 1.15             # a wheel notch (rendercanvas dy = 100) scales distance by this
KEY_AIM_STEP = math.radians(5.0)  # one arrow-key press
KEY_AIM_RATE = math.radians(60.0)  # per second while an arrow key is held
KEY_MOVE_STEP = 0.02              # of the scene's extent, one Shift+arrow / PageUp press
KEY_MOVE_RATE = 0.25              # of the scene's extent per second while held
HOLD_DELAY = 0.3                  # seconds before a held key repeats continuously
CONE_STEP = math.radians(2.5)
CONE_RANGE = (math.radians(2.0), math.radians(85.0))  # SpotLight refuses outer cones above 85°
INTENSITY_STEP = 2 ** 0.25        # a quarter stop per key press
EXPOSURE_STEP = 0.5               # EV per key press
MAX_DT = 0.1                      # seconds: motion per frame is capped so a stall is no jump
FLY_KEYS = {"w": (0, 0, 1), "s": (0, 0, -1), "a": (-1, 0, 0), "d": (1, 0, 0),
            " ": (0, 1, 0), "c": (0, -1, 0)}

#: (keys as shown, what they do, [(key, shift)] with shift None for either, action, arguments).
#: rendercanvas reports letters in lower case, or upper case while Shift is held.
BINDINGS = (
    ("drag", "orbit the camera (fly mode: look around)", (), "", ()),
    ("right/middle/Shift-drag", "pan", (), "", ()),
    ("wheel", "zoom (fly mode: flying speed)", (), "", ()),
    ("Ctrl-drag", "aim the selected light", (), "", ()),
    ("Alt-drag", "move the selected light in the view plane", (), "", ()),
    ("Ctrl/Alt-wheel", "light cone / intensity", (), "", ()),
    ("f", "fly mode on/off: WASD move, Space/C up/down", (("f", False),), "toggle_fly", ()),
    ("r / R", "reset camera / light", (("r", False),), "reset_camera", ()),
    ("e / E", "next / previous scene camera (the view goes to it; r returns to it)",
     (("e", False),), "next_camera", (1,)),
    ("", "", (("E", True),), "next_camera", (-1,)),
    ("", "", (("R", True),), "reset_light", ()),
    ("arrows", "aim the light", (("ArrowLeft", False), ("ArrowRight", False),
                                 ("ArrowUp", False), ("ArrowDown", False)), "", ()),
    ("Shift-arrows, PgUp/PgDn", "move the light", (), "", ()),
    ("[ / ]", "light cone narrower / wider", (("[", None),), "step_cone", (-1,)),
    ("", "", (("]", None),), "step_cone", (1,)),
    (", / .", "light intensity down / up", ((",", None),), "step_intensity", (-1,)),
    ("", "", ((".", None),), "step_intensity", (1,)),
    ("j / J, 1-9", "select the next / previous light, light N (the light keys move it)",
     (("j", False),), "select_light", (1,)),
    ("", "", (("J", True),), "select_light", (-1,)),
    *(("", "", ((str(n), None),), "select_light_number", (n,)) for n in range(1, 10)),
    ("o", "selected light on/off", (("o", False),), "toggle_light", ()),
    ("b / B", "next / previous light debug view, from the selected light's: per light its RSM "
     "flux, normal, depth and shadow map (a point light's six faces side by side)",
     (("b", False),), "next_light_view", (1,)),
    ("", "", (("B", True),), "next_light_view", (-1,)),
    ("v / V", "next / previous debug view", (("v", False), ("Tab", False)), "next_view", (1,)),
    ("", "", (("V", True), ("Tab", True)), "next_view", (-1,)),
    ("i", "indirect light on/off", (("i", False),), "toggle_il", ()),
    ("m", "IL mode (hybrid, kernel, naive4, full)", (("m", False),), "cycle_setting", ("il", 1)),
    ("k / K", "kernel size +2 / -2", (("k", False),), "step_kernel", (1,)),
    ("", "", (("K", True),), "step_kernel", (-1,)),
    ("l", "IL resolution scale", (("l", False),), "cycle_setting", ("il_scale", 1)),
    ("x", "indirect shadows on/off", (("x", False),), "toggle_shadows", ()),
    ("n", "indirect-shadow structure", (("n", False),), "cycle_shadows", ()),
    ("g / G", "grid size x2 / /2", (("g", False),), "step_grid", (1,)),
    ("", "", (("G", True),), "step_grid", (-1,)),
    ("- / =", "exposure -/+ 0.5 EV", (("-", None),), "step_exposure", (-1,)),
    ("", "", (("=", None), ("+", None)), "step_exposure", (1,)),
    ("t", "tonemap operator", (("t", False),), "cycle_setting", ("tonemap", 1)),
    ("p / F12", "screenshot of the frame on screen: PNG of the view + EXR of its linear data",
     (("p", False), ("F12", None), ("PrintScreen", None)), "request_screenshot", ()),
    ("Space / Enter", "animation play / pause (in fly mode Space flies up: Enter)",
     ((" ", None), ("Enter", None)), "toggle_play", ()),
    ("; / '", "animation time back / on a frame (1/24 s; Shift: 1 s; held: scrub)",
     ((";", False),), "step_time", (-1,)),
    ("", "", (("'", False),), "step_time", (1,)),
    ("", "", ((";", True),), "step_time", (-24,)),
    ("", "", (("'", True),), "step_time", (24,)),
    ("Home", "animation back to its start", (("Home", None),), "rewind", ()),
    ("h / F1", "show/hide the HUD", (("h", False), ("F1", None)), "toggle_hud", ()),
    ("Esc / q", "quit", (("Escape", None), ("q", False)), "close", ()),
)
#: Arrow keys: (light aim dx, dy) without Shift, (move right, forward) with Shift.
ARROWS = {"ArrowLeft": (-1, 0), "ArrowRight": (1, 0), "ArrowUp": (0, -1), "ArrowDown": (0, 1)}
VERTICAL_KEYS = {"PageUp": 1, "PageDown": -1}


def key_help() -> list[tuple[str, str]]:
    """(keys, what they do) for the HUD and `--help`."""
    return [(label, what) for label, what, *_ in BINDINGS if label]
# ----------------------------------------------------------------------------- small helpers


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / max(float(np.linalg.norm(v)), 1e-30)


def rotate(v, axis, angle: float) -> np.ndarray:
    """Rodrigues' rotation of v about the unit `axis` by `angle` radians."""
    v, k = np.asarray(v, np.float64), unit(axis)
    return v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * np.dot(k, v) * (1 - math.cos(angle))


def default_camera(scene: Scene) -> Camera:
    """A camera framing the scene's bounds from the front (+Z), slightly above."""
    lo, hi = scene.bounds()
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    eye = centre + radius * 2.4 * unit([0.0, 0.35, 1.0])
    return Camera.look_at(eye, centre, yfov_degrees=45.0)


#: the name of the light `as_scene` adds to a scene without one (the viewer starts it switched
#: off when the scene's emitters light it)
DEFAULT_LIGHT_NAME = "viewer_spot"


def default_light(scene: Scene) -> SpotLight:
    """A spot light above the scene's bounds, aimed at their centre, covering them."""
    lo, hi = scene.bounds()
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    position = centre + np.array([0.15, 1.0, 0.25]) * radius * 1.5
    return SpotLight.look_at(position, centre, intensity=3.0 * radius**2,
                             inner_cone_angle=math.radians(35), outer_cone_angle=math.radians(50),
                             name=DEFAULT_LIGHT_NAME)


# ----------------------------------------------------------------------------- camera


class OrbitCamera:
    """Orbit / pan / zoom around a target, or fly; starts at (and resets to) a given camera.

    State: target point, yaw and pitch of the view direction (+Y up; yaw 0 looks down −Z),
    distance from eye to target. Orbiting turns the direction about the fixed target, flying
    turns it about the fixed eye; either way eye = target − forward · distance.
    """

    def __init__(self, home: Camera, bounds, size=None):
        if home.aspect is not None:
            # A window frames by its own size (and the camera's vertical field of view), which
            # changes as it is resized: the renderer said a file camera's other aspect again
            # at every new size, with an API's hint (Renderer.resize). Said once here (when the
            # window's first `size` frames otherwise) instead.
            from ..frame.view_uniforms import CameraAspectWarning, aspect_mismatch

            if size is not None and aspect_mismatch(home.aspect, *size) is not None:
                warn(f"the camera's aspect {home.aspect:.4g} is not used by the "
                     "viewer: a window frames by its own size and the camera's "
                     "vertical field of view (size the window to that aspect to see "
                     "what the camera frames)", CameraAspectWarning)
            home = dataclasses.replace(home, aspect=None)
        self.home = home
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
        self.centre = (lo + hi) / 2
        self.extent = max(float(np.linalg.norm(hi - lo)), 1e-6)
        self.fly = False
        self.fly_speed = 0.5 * self.extent  # metres per second
        self.reset()

    def follow(self, camera: Camera):
        """`camera` (the scene's, posed by its animation) is home from now on: a view at home
        moves with it; one moved by hand stays where it is, and reset() comes back to it."""
        if camera.aspect is not None:  # as __init__ takes it: the window frames by its size
            camera = dataclasses.replace(camera, aspect=None)
        self.home = camera
        if self.at_home:
            self.reset()

    def reset(self):
        """Back to the home camera, exactly (its own matrix until the next change)."""
        eye, forward = self.home.position, self.home.forward
        along = float(np.dot(self.centre - eye, forward))
        self.distance = along if along > 0.05 * self.extent else 0.5 * self.extent
        self.target = eye + forward * self.distance
        # within the orbit's pitch range: a camera looking straight down (a plan view) had
        # pitch −90°, past the ±89° every move clamps it to
        self.pitch = float(np.clip(math.asin(float(np.clip(forward[1], -1, 1))),
                                   -PITCH_LIMIT, PITCH_LIMIT))
        if math.hypot(forward[0], forward[2]) > 1e-3:
            self.yaw = math.atan2(-forward[0], -forward[2])
        else:  # looking straight up or down: the yaw is the camera's right (cos yaw, 0, −sin yaw),
            # not atan2 of two zeros, which turned the first pan the wrong way and the view by 90°
            right = np.asarray(self.home.world_from_camera, np.float64)[:3, 0]
            self.yaw = math.atan2(-right[2], right[0])
        self.at_home = True

    # -- derived frame ---------------------------------------------------------------------

    @property
    def forward(self) -> np.ndarray:
        if self.at_home:
            return self.home.forward
        cp = math.cos(self.pitch)
        return np.array([-math.sin(self.yaw) * cp, math.sin(self.pitch), -math.cos(self.yaw) * cp])

    @property
    def right(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), 0.0, -math.sin(self.yaw)])

    @property
    def up(self) -> np.ndarray:
        return np.cross(self.right, self.forward)

    @property
    def eye(self) -> np.ndarray:
        return self.target - self.forward * self.distance

    def camera(self) -> Camera:
        if self.at_home:
            return self.home
        h = self.home
        # the frame from yaw and pitch themselves, not Camera.look_at with +Y up: within 2.6°
        # of vertical look_at swaps in another up, so at the ±89° pitch limit the view
        # snapped to one heading and stopped turning with the drag
        right, forward = self.right, self.forward
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(right, forward), -forward, self.eye
        return Camera(m, h.yfov, aspect=h.aspect, znear=h.znear, zfar=h.zfar)

    def metres_per_pixel(self, viewport_height: float, depth: float | None = None) -> float:
        """World size of one (logical) pixel at `depth` (default: the target's) in front of the eye."""
        depth = self.distance if depth is None else max(depth, 1e-6)
        return 2.0 * depth * math.tan(self.home.yfov / 2) / max(viewport_height, 1.0)

    # -- motions ---------------------------------------------------------------------------

    def _turn(self, dx: float, dy: float):
        self.yaw -= dx
        self.pitch = float(np.clip(self.pitch - dy, -PITCH_LIMIT, PITCH_LIMIT))
        self.at_home = False

    def orbit(self, dx_pixels: float, dy_pixels: float):
        """Turn about the target: dragging right swings the scene to the right."""
        self._turn(dx_pixels * ORBIT_RADIANS_PER_PIXEL, dy_pixels * ORBIT_RADIANS_PER_PIXEL)

    def look(self, dx_pixels: float, dy_pixels: float):
        """Fly mode: turn the view about the eye."""
        eye = self.eye
        self._turn(dx_pixels * ORBIT_RADIANS_PER_PIXEL, dy_pixels * ORBIT_RADIANS_PER_PIXEL)
        self.target = eye + self.forward * self.distance

    def pan(self, dx_pixels: float, dy_pixels: float, viewport_height: float):
        """Move eye and target in the view plane so the target's depth follows the pointer."""
        s = self.metres_per_pixel(viewport_height)
        right, up = self.right, self.up
        self.target = self.target + (-dx_pixels * right + dy_pixels * up) * s
        self.at_home = False

    def zoom(self, notches: float):
        """Dolly toward (notches < 0) or away from the target."""
        d = self.distance * ZOOM_PER_NOTCH ** notches
        self.distance = float(np.clip(d, 1e-3 * self.extent, 20.0 * self.extent))
        self.at_home = False

    def fly_move(self, direction, dt: float):
        """Move eye and target by (right, up, forward) · fly speed · dt."""
        r, u, f = direction
        if not (r or u or f) or dt <= 0:
            return
        delta = (r * self.right + u * np.array([0.0, 1.0, 0.0]) + f * self.forward)
        self.target = self.target + delta * self.fly_speed * dt
        self.at_home = False


# ----------------------------------------------------------------------------- light


class LightController:
    """Aim, move, widen and dim one of the scene's lights; resets to the scene's own. What a
    light kind has is what can change: a spot light aims, moves and has a cone, a directional
    light only aims, a point light only moves (it shines every way)."""

    def __init__(self, home, extent: float):
        self.home = home
        self.extent = extent
        self.reset()

    def reset(self):
        h = self.home
        self.is_spot = isinstance(h, SpotLight)
        self.has_direction = hasattr(h, "direction")  # spot, directional
        self.has_position = hasattr(h, "position")    # spot, point
        self.intensity = float(h.intensity)
        if self.has_direction:
            self.direction = np.asarray(h.direction, np.float64).copy()
        if self.has_position:
            self.position = np.asarray(h.position, np.float64).copy()
        if self.is_spot:
            self.outer = float(h.outer_cone_angle)
            self.inner = float(h.inner_cone_angle)
        self.changed = False

    @property
    def unit(self) -> str:
        """The intensity's unit: lux for a directional light, candela for the others."""
        return "cd" if self.has_position else "lx"

    def light(self):
        if not self.changed:
            return self.home
        changes = {"intensity": self.intensity}
        if self.has_direction:
            changes["direction"] = self.direction.copy()
        if self.has_position:
            changes["position"] = self.position.copy()
        if self.is_spot:
            changes.update(outer_cone_angle=self.outer, inner_cone_angle=self.inner)
        return dataclasses.replace(self.home, **changes)

    def aim(self, dx: float, dy: float, camera_right, camera_up):
        """Tilt the light by dx radians toward screen right and dy toward screen bottom.

        The tilt axes are the camera's right and up projected perpendicular to the light's
        direction, so a light pointing straight down (or at the camera's up) still follows the
        pointer: its spot moves right for a rightward drag and toward the bottom of the screen
        for a downward one. A point light has no direction: nothing happens."""
        if not self.has_direction:
            return
        d = unit(self.direction)
        a = np.asarray(camera_right, float) - d * np.dot(d, camera_right)
        if np.linalg.norm(a) < 0.1:  # light along the camera's right axis
            a = np.asarray(camera_up, float) - d * np.dot(d, camera_up)
        a = unit(a)
        b = unit(np.cross(a, d))  # screen-up on the surface the light hits
        tilt = dx * a - dy * b
        angle = float(np.linalg.norm(tilt))
        if angle < 1e-12:
            return
        self.direction = unit(d * math.cos(angle) + (tilt / angle) * math.sin(angle))
        self.changed = True

    def move(self, delta):
        if not self.has_position:  # a directional light is everywhere
            return
        self.position = self.position + np.asarray(delta, np.float64)
        self.changed = True

    def step_cone(self, delta: float):
        if not self.is_spot:
            return
        outer = float(np.clip(self.outer + delta, *CONE_RANGE))
        ratio = self.inner / self.outer if self.outer > 0 else 0.75
        self.inner, self.outer = min(ratio * outer, outer * 0.999), outer
        self.changed = True

    def set_cone(self, outer: float):
        self.step_cone(outer - self.outer)

    def scale_intensity(self, factor: float):
        self.intensity = float(np.clip(self.intensity * factor, 1e-9, 1e12))
        self.changed = True


def as_scene(scene, camera=None) -> Scene:
    """A Scene from a Scene, a file path or a built-in name; a missing camera or light gets a
    default one (the viewer is for exploring: it frames what is there and lights it; a scene
    lit by its emitters alone gets the light too, which the Viewer starts switched off, so
    that it shows what `render` does). `camera`: a name or index that must be one of the
    scene's own cameras (SettingsError listing them)."""
    if not isinstance(scene, Scene):
        from ..scenes.load import load_scene

        scene = load_scene(scene)
    if camera is not None:  # one of the scene's own, checked before a default camera is added
        from ..scenes.cameras import find_camera

        find_camera(scene, camera, "camera=")
    if scene.camera is None or scene.light is None:
        scene = scene.copy()
        if scene.camera is None:
            scene.cameras.insert(0, default_camera(scene))
        if scene.light is None:
            scene.lights.insert(0, default_light(scene))
    return scene
