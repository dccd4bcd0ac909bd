"""The interactive viewer (issue 7): explore a scene live, move the light, switch passes and
structures, see every buffer and the per-pass GPU timings.

`Viewer` holds the scene, a `Renderer`, a camera controller (`OrbitCamera`: orbit, pan, zoom,
fly), a light controller (`LightController`: aim, move, cone, intensity), the current debug view
and the HUD. Its logic runs without a window: `handle_event` takes rendercanvas event dicts
(the field names of rendercanvas 2.7: `event_type`, `x`, `y`, `button`, `buttons`, `modifiers`,
`dx`, `dy`, `key`, `width`, `height`, `pixel_ratio`), and `draw()` renders with the Renderer,
reading back only the buffer the current view shows. With a canvas, `draw()` then uploads the
view's 8-bit image into a texture and blits it onto the canvas (`wgsl/present.wgsl`), and the HUD
(imgui-bundle through `wgpu.utils.imgui`, or text drawn into the image with Pillow) goes on top.
On rendercanvas's offscreen canvas `canvas.draw()` returns exactly what a window would show.

`wgpu-il view [SCENE]` opens it in a glfw window (`add_view_parser`, `run_window`);
`python -m wgpu_il.viewer [SCENE]` does the same. The key bindings are in `BINDINGS` (shown in
the HUD and in `wgpu-il view --help`).

Only numpy and the scene side of wgpu_il are imported here at module level: wgpu, rendercanvas,
glfw and imgui-bundle load when a viewer or window is made, so `wgpu-il --help` stays fast and
works without the `view` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import settings as settings_module
from .errors import WgpuIlError
from .scene import Camera, Scene, SpotLight
from .views import debug_view

# ----------------------------------------------------------------------------- constants

#: Debug views in cycling order. Only those the current settings produce are offered; buffers
#: of the indirect-shadow structures (`shadow.*`, `grid.*`, `listmap.*`, occupancy maps) that a
#: renderer produces are appended after these, so new structures show up without a change here.
VIEW_ORDER = (
    "final",
    "gbuffer.position", "gbuffer.normal", "gbuffer.albedo", "gbuffer.depth",
    "rsm.position", "rsm.normal", "rsm.flux", "vpl.flux",
    "direct", "il.lowres", "il.upsampled", "indirect",
    "shadow.blocked",
)
EXTRA_VIEW_PREFIXES = ("shadow.", "grid.", "listmap.", "lightmap.", "occupancy")
#: Buffers that are part of the final image rather than views of their own.
HIDDEN_BUFFERS = ("hdr", "display")

#: Setting → name of the tuple in `wgpu_il.settings` that lists its allowed values. Read at run
#: time: SHADOW_MODES grows as structures land.
CHOICES = {"il": "IL_MODES", "il_scale": "IL_SCALES", "tonemap": "TONEMAPS", "shadows": "SHADOW_MODES"}
#: Candidate names of the indirect-shadow grid's resolution setting (the first that exists is used).
GRID_SETTINGS = ("grid_size", "grid_resolution", "grid_n", "grid_cells", "grid")
RSM_SIZES = (64, 128, 256, 512, 1024, 2048)
#: Settings the panel does not offer (the window decides the size; poison is for tests).
UNSHOWN_SETTINGS = ("width", "height", "poison")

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
    ("Ctrl-drag", "aim the light", (), "", ()),
    ("Alt-drag", "move the light in the view plane", (), "", ()),
    ("Ctrl/Alt-wheel", "light cone / intensity", (), "", ()),
    ("f", "fly mode on/off: WASD move, Space/C up/down", (("f", False),), "toggle_fly", ()),
    ("r / R", "reset camera / light", (("r", False),), "reset_camera", ()),
    ("", "", (("R", True),), "reset_light", ()),
    ("arrows", "aim the light", (("ArrowLeft", False), ("ArrowRight", False),
                                 ("ArrowUp", False), ("ArrowDown", False)), "", ()),
    ("Shift-arrows, PgUp/PgDn", "move the light", (), "", ()),
    ("[ / ]", "light cone narrower / wider", (("[", None),), "step_cone", (-1,)),
    ("", "", (("]", None),), "step_cone", (1,)),
    (", / .", "light intensity down / up", ((",", None),), "step_intensity", (-1,)),
    ("", "", ((".", None),), "step_intensity", (1,)),
    ("v / V", "next / previous debug view", (("v", False), ("Tab", False)), "next_view", (1,)),
    ("", "", (("V", True), ("Tab", True)), "next_view", (-1,)),
    ("i", "indirect light on/off", (("i", False),), "toggle_il", ()),
    ("m", "IL mode (kernel, naive4, full)", (("m", False),), "cycle_setting", ("il", 1)),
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
    ("p / F12", "screenshot: PNG of the view + EXR of its linear data",
     (("p", False), ("F12", None), ("PrintScreen", None)), "request_screenshot", ()),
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


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / max(float(np.linalg.norm(v)), 1e-30)


def _rotate(v, axis, angle: float) -> np.ndarray:
    """Rodrigues' rotation of v about the unit `axis` by `angle` radians."""
    v, k = np.asarray(v, np.float64), _unit(axis)
    return v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * np.dot(k, v) * (1 - math.cos(angle))


def setting_choices(name: str):
    """Allowed values of setting `name` (read from wgpu_il.settings now), or None if free."""
    const = CHOICES.get(name) or next(
        (c for c in (f"{name.upper()}S", f"{name.upper()}_MODES",
                     f"{name.rstrip('s').upper()}_MODES", f"{name.upper()}_SIZES")
         if isinstance(getattr(settings_module, c, None), tuple)), None)
    return tuple(getattr(settings_module, const)) if const and hasattr(settings_module, const) else None


def grid_setting(settings) -> str | None:
    """Name of the indirect-shadow grid-resolution setting (an int, or None for automatic), if
    this RenderSettings has one."""
    names = {f.name for f in dataclasses.fields(settings)}
    return next((n for n in GRID_SETTINGS if n in names
                 and (getattr(settings, n) is None or isinstance(getattr(settings, n), int))), None)


def grid_value(renderer) -> int | None:
    """The grid resolution in effect (the renderer resolves an automatic one), or None."""
    name = grid_setting(renderer.settings)
    if name is None:
        return None
    value = getattr(renderer.settings, name)
    if value is None and callable(getattr(renderer, "grid_size", None)):
        value = renderer.grid_size()
    return value


def shadows_traced(renderer) -> bool:
    on = getattr(renderer, "shadows_on", None)
    return bool(on()) if callable(on) else renderer.settings.shadows != "off"


def produced_buffers(renderer) -> list[str]:
    """Names of the buffers the renderer's current settings produce (what `render(buffers=[...])`
    accepts)."""
    public = getattr(renderer, "buffer_names", None)
    if callable(public):
        return list(public())
    il_off = renderer.settings.il == "off"
    names = list(dict.fromkeys(o.name for p in renderer.active_passes() for o in p.outputs
                               if not (o.name.startswith("il.") and il_off)))
    structure = getattr(renderer, "structure", None)
    if shadows_traced(renderer) and getattr(structure, "debug_buffer", None):
        names.append(structure.debug_buffer)  # read from the structure's buffers, not a texture
    return names


def picture(name: str, array: np.ndarray, exposure_ev: float = 0.0) -> np.ndarray:
    """The H×W×3 uint8 picture of a buffer: `views.debug_view`, except for 3D cell-count
    volumes (grid.occupancy, N×N×N [z, y, x]), shown as a mosaic of their horizontal slices."""
    if "occupancy" in name and array.ndim == 3 and array.shape[-1] not in (1, 3, 4):
        return occupancy_mosaic(array)
    return debug_view(name, array, exposure_ev)


def occupancy_mosaic(counts: np.ndarray) -> np.ndarray:
    """Triangles per cell as a heat map (log scale, black = empty): one tile per horizontal
    layer y (bottom layer first, left to right, top to bottom), each seen from above with +X to
    the right and +Z down; tiles separated by grey lines."""
    from .views import heat, to_uint8

    nz, ny, nx = counts.shape
    c = np.asarray(counts, np.float64)
    top = float(c.max())
    v = np.log1p(c) / math.log1p(top) if top > 0 else c
    cols = math.ceil(math.sqrt(ny))
    rows = math.ceil(ny / cols)
    out = np.full((rows * (nz + 1) + 1, cols * (nx + 1) + 1, 3), 0.2)
    for y in range(ny):
        r, q = divmod(y, cols)
        y0, x0 = 1 + r * (nz + 1), 1 + q * (nx + 1)
        out[y0:y0 + nz, x0:x0 + nx] = heat(v[:, y, :])
    return to_uint8(out)


def default_camera(scene: Scene) -> Camera:
    """A camera framing the scene's bounds from the front (+Z), slightly above."""
    lo, hi = scene.bounds()
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    eye = centre + radius * 2.4 * _unit([0.0, 0.35, 1.0])
    return Camera.look_at(eye, centre, yfov_degrees=45.0)


def default_light(scene: Scene) -> SpotLight:
    """A spot light above the scene's bounds, aimed at their centre, covering them."""
    lo, hi = scene.bounds()
    centre, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    position = centre + np.array([0.15, 1.0, 0.25]) * radius * 1.5
    return SpotLight.look_at(position, centre, intensity=3.0 * radius**2,
                             inner_cone_angle=math.radians(35), outer_cone_angle=math.radians(50),
                             name="viewer_spot")


# ----------------------------------------------------------------------------- camera


class OrbitCamera:
    """Orbit / pan / zoom around a target, or fly; starts at (and resets to) a given camera.

    State: target point, yaw and pitch of the view direction (+Y up; yaw 0 looks down −Z),
    distance from eye to target. Orbiting turns the direction about the fixed target, flying
    turns it about the fixed eye; either way eye = target − forward · distance.
    """

    def __init__(self, home: Camera, bounds):
        self.home = home
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
        self.centre = (lo + hi) / 2
        self.extent = max(float(np.linalg.norm(hi - lo)), 1e-6)
        self.fly = False
        self.fly_speed = 0.5 * self.extent  # metres per second
        self.reset()

    def reset(self):
        """Back to the home camera, exactly (its own matrix until the next change)."""
        eye, forward = self.home.position, self.home.forward
        along = float(np.dot(self.centre - eye, forward))
        self.distance = along if along > 0.05 * self.extent else 0.5 * self.extent
        self.target = eye + forward * self.distance
        self.pitch = math.asin(float(np.clip(forward[1], -1, 1)))
        self.yaw = math.atan2(-forward[0], -forward[2])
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
        return Camera.look_at(self.eye, self.target, up=(0, 1, 0), yfov_degrees=math.degrees(h.yfov),
                              aspect=h.aspect, znear=h.znear, zfar=h.zfar)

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
    """Aim, move, widen and dim the scene's light; resets to the scene's own."""

    def __init__(self, home, extent: float):
        self.home = home
        self.extent = extent
        self.reset()

    def reset(self):
        h = self.home
        self.direction = np.asarray(h.direction, np.float64).copy()
        self.intensity = float(h.intensity)
        self.is_spot = isinstance(h, SpotLight)
        if self.is_spot:
            self.position = np.asarray(h.position, np.float64).copy()
            self.outer = float(h.outer_cone_angle)
            self.inner = float(h.inner_cone_angle)
        self.changed = False

    def light(self):
        if not self.changed:
            return self.home
        if self.is_spot:
            return dataclasses.replace(self.home, position=self.position.copy(),
                                       direction=self.direction.copy(), intensity=self.intensity,
                                       outer_cone_angle=self.outer, inner_cone_angle=self.inner)
        return dataclasses.replace(self.home, direction=self.direction.copy(), intensity=self.intensity)

    def aim(self, dx: float, dy: float, camera_right, camera_up):
        """Tilt the light by dx radians toward screen right and dy toward screen bottom.

        The tilt axes are the camera's right and up projected perpendicular to the light's
        direction, so a light pointing straight down (or at the camera's up) still follows the
        pointer: its spot moves right for a rightward drag and toward the bottom of the screen
        for a downward one."""
        d = _unit(self.direction)
        a = np.asarray(camera_right, float) - d * np.dot(d, camera_right)
        if np.linalg.norm(a) < 0.1:  # light along the camera's right axis
            a = np.asarray(camera_up, float) - d * np.dot(d, camera_up)
        a = _unit(a)
        b = _unit(np.cross(a, d))  # screen-up on the surface the light hits
        tilt = dx * a - dy * b
        angle = float(np.linalg.norm(tilt))
        if angle < 1e-12:
            return
        self.direction = _unit(d * math.cos(angle) + (tilt / angle) * math.sin(angle))
        self.changed = True

    def move(self, delta):
        if not self.is_spot:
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


# ----------------------------------------------------------------------------- the viewer


class Viewer:
    """The interactive viewer. `canvas` is a rendercanvas canvas (glfw window, offscreen canvas)
    or None to run headless: then `draw()` just returns the display image.

    Keyword options: `size` (w, h: headless only), `renderer` (reuse one), `hud` ("imgui",
    "text", "off" or "auto": imgui when imgui-bundle imports, else text; off when headless), `render_scale`
    (render resolution as a fraction of the canvas; None: 0.5 on a CPU adapter such as
    lavapipe, else 1), `screenshot_dir`. Every other keyword is a render setting
    (`RenderSettings`)."""

    def __init__(self, canvas=None, scene="cornell", *, size=(640, 480), renderer=None, hud="auto",
                 render_scale=None, screenshot_dir=".", **settings):
        from .renderer import Renderer

        self.scene = _as_scene(scene)
        self.canvas = canvas
        self.size = (int(size[0]), int(size[1]))
        if renderer is None:
            renderer = Renderer(*self.size, **settings)
        elif settings:
            renderer.configure(**settings)
        self.renderer = renderer
        self.gpu = renderer.gpu
        self.device = renderer.device
        self.home_settings = renderer.settings
        if render_scale is None:
            render_scale = 0.5 if self.gpu.info.get("adapter_type") == "CPU" else 1.0
        if not 0 < render_scale <= 4:
            raise WgpuIlError(f"render scale must be in (0, 4], got {render_scale}")
        self.render_scale = float(render_scale)
        self.screenshot_dir = Path(screenshot_dir)
        bounds = self.scene.bounds()
        self.camera_ctl = OrbitCamera(self.scene.camera, bounds)
        self.light_ctl = LightController(self.scene.light, self.camera_ctl.extent)
        self.view = "final"
        self.hud_visible = True
        self.status = ""
        self.frames = 0
        self.fps = 0.0
        self.last_frame = None      # the Frame of the last draw
        self.last_view = None       # the view it shows (the chosen one, or "final" if unavailable)
        self.last_image = None      # H×W×3 uint8: that view's picture (no HUD)
        self.last_display = None    # the same with a text HUD drawn in, when hud == "text"
        self.screenshots: list[Path] = []
        self.closed = False
        self._last_il = self.home_settings.il if self.home_settings.il != "off" else "kernel"
        self._last_shadows = self.home_settings.shadows if self.home_settings.shadows != "off" else None
        self._drag = None  # (mode, last x, last y)
        self._held: dict[str, float] = {}  # key (lower case) → time it went down
        self._shift = False
        self._last_draw_time = None
        self._screenshot_pending = False
        self._logical_size = tuple(float(v) for v in self.size)
        self._present = None
        self._imgui = None
        self.hud = self._choose_hud(hud)
        if canvas is not None:
            self._attach(canvas)

    # -- set-up --------------------------------------------------------------------------

    def _choose_hud(self, hud: str) -> str:
        if hud not in ("auto", "imgui", "text", "off"):
            raise WgpuIlError(f"hud must be auto, imgui, text or off, got {hud!r}")
        if hud in ("auto", "imgui"):
            try:
                import imgui_bundle  # noqa: F401
                from wgpu.utils.imgui import ImguiRenderer  # noqa: F401
            except ImportError as e:
                if hud == "imgui":
                    raise WgpuIlError(f"the imgui HUD needs imgui-bundle ({e}); "
                                      "pip install 'wgpu_il[view]', or use --hud text") from None
                return "text"
            return "imgui" if self.canvas is not None else ("text" if hud == "imgui" else "off")
        return hud

    def _attach(self, canvas):
        self._present = _Presenter(self.device, canvas)
        self._logical_size = tuple(canvas.get_logical_size())
        if self.hud == "imgui":
            from wgpu.utils.imgui import ImguiRenderer

            self._imgui = ImguiRenderer(self.device, canvas)
            from imgui_bundle import imgui

            try:
                imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
            except (TypeError, AttributeError):
                pass
            self._imgui.set_gui(self._gui)
        canvas.add_event_handler(self.handle_event, "pointer_down", "pointer_move", "pointer_up",
                                 "wheel", "key_down", "key_up", "resize")
        canvas.request_draw(self.draw)

    # -- events --------------------------------------------------------------------------

    def handle_event(self, event: dict):
        """Apply one rendercanvas event dict; returns True if it changed anything."""
        kind = event.get("event_type")
        mods = tuple(event.get("modifiers", ()) or ())
        self._shift = "Shift" in mods
        if kind == "pointer_down":
            return self._pointer_down(event, mods)
        if kind == "pointer_move":
            return self._pointer_move(event)
        if kind == "pointer_up":
            self._drag = None
            return False
        if kind == "wheel":
            return self._wheel(event, mods)
        if kind == "key_down":
            return self._key_down(event.get("key", ""), mods)
        if kind == "key_up":
            key = event.get("key", "")
            self._held.pop(key.lower() if len(key) == 1 else key, None)
            return False
        if kind == "resize":
            self._logical_size = (float(event.get("width", 1)), float(event.get("height", 1)))
            return True
        return False

    def _pointer_down(self, event, mods) -> bool:
        button = event.get("button", 1)
        if "Control" in mods or "Meta" in mods:
            mode = "aim_light" if button == 1 else "move_light"
        elif "Alt" in mods:
            mode = "move_light"
        elif button in (2, 3) or (button == 1 and "Shift" in mods):
            mode = "pan"
        elif button == 1:
            mode = "look" if self.camera_ctl.fly else "orbit"
        else:
            return False
        self._drag = (mode, float(event.get("x", 0)), float(event.get("y", 0)))
        return False

    def _pointer_move(self, event) -> bool:
        if self._drag is None:
            return False
        if not event.get("buttons", (1,)):  # the button went up outside the window
            self._drag = None
            return False
        mode, x0, y0 = self._drag
        x, y = float(event.get("x", x0)), float(event.get("y", y0))
        dx, dy = x - x0, y - y0
        self._drag = (mode, x, y)
        if not (dx or dy):
            return False
        cam = self.camera_ctl
        if mode == "orbit":
            cam.orbit(dx, dy)
        elif mode == "look":
            cam.look(dx, dy)
        elif mode == "pan":
            cam.pan(dx, dy, self._logical_size[1])
        elif mode == "aim_light":
            self.light_ctl.aim(dx * AIM_RADIANS_PER_PIXEL, dy * AIM_RADIANS_PER_PIXEL, cam.right, cam.up)
        elif mode == "move_light" and self.light_ctl.is_spot:
            depth = float(np.dot(self.light_ctl.position - cam.eye, cam.forward))
            s = cam.metres_per_pixel(self._logical_size[1], depth if depth > 0 else None)
            self.light_ctl.move((dx * cam.right - dy * cam.up) * s)
        return True

    def _wheel(self, event, mods) -> bool:
        notches = float(event.get("dy", 0.0)) / 100.0  # rendercanvas: ±100 per notch, + = toward you
        if not notches:
            return False
        if "Control" in mods:
            self.light_ctl.step_cone(-notches * CONE_STEP)
        elif "Alt" in mods:
            self.light_ctl.scale_intensity(INTENSITY_STEP ** -notches)
        elif self.camera_ctl.fly:
            self.camera_ctl.fly_speed *= ZOOM_PER_NOTCH ** -notches
        else:
            self.camera_ctl.zoom(notches)
        return True

    def _key_down(self, key: str, mods) -> bool:
        if not key:
            return False
        shift = "Shift" in mods
        name = key.lower() if len(key) == 1 else key
        self._held[name] = time.perf_counter()
        if name in ARROWS or name in VERTICAL_KEYS:
            self._light_key(name, shift, 1.0)
            return True
        if self.camera_ctl.fly and name in FLY_KEYS:
            return True  # moves while held, in update()
        for _label, _what, keys, action, args in BINDINGS:
            for k, needs_shift in keys:
                if k == key and (needs_shift is None or needs_shift == shift):
                    getattr(self, action)(*args)
                    return True
        return False

    def _light_key(self, name: str, shift: bool, amount: float):
        """One arrow / PageUp / PageDown step (amount 1) or a fraction of one while held."""
        cam, light = self.camera_ctl, self.light_ctl
        if name in VERTICAL_KEYS:
            light.move(np.array([0.0, 1.0, 0.0]) * VERTICAL_KEYS[name] * KEY_MOVE_STEP * light.extent * amount)
            return
        sx, sy = ARROWS[name]
        if shift:  # move: right/left along the camera's right, up/down along its level forward
            level = _unit(np.array([cam.forward[0], 0.0, cam.forward[2]]))
            light.move((sx * cam.right - sy * level) * KEY_MOVE_STEP * light.extent * amount)
        else:
            light.aim(sx * KEY_AIM_STEP * amount, sy * KEY_AIM_STEP * amount, cam.right, cam.up)

    def update(self, dt: float):
        """Advance held-key motion by dt seconds (fly WASD, held arrows)."""
        dt = min(max(dt, 0.0), MAX_DT)
        if dt == 0 or not self._held:
            return
        now = time.perf_counter()
        if self.camera_ctl.fly:
            move = np.zeros(3)
            for k in self._held:
                if k in FLY_KEYS:
                    move += FLY_KEYS[k]
            if move.any():
                self.camera_ctl.fly_move(move, dt)
        for k, since in list(self._held.items()):
            if (k in ARROWS or k in VERTICAL_KEYS) and now - since > HOLD_DELAY:
                aiming = k in ARROWS and not self._shift
                steps_per_second = (KEY_AIM_RATE / KEY_AIM_STEP if aiming
                                    else KEY_MOVE_RATE / KEY_MOVE_STEP)
                self._light_key(k, self._shift, steps_per_second * dt)

    # -- actions (keys, panel) -----------------------------------------------------------

    def close(self):
        self.closed = True
        if self.canvas is not None:
            self.canvas.close()

    def toggle_hud(self):
        self.hud_visible = not self.hud_visible

    def toggle_fly(self):
        self.camera_ctl.fly = not self.camera_ctl.fly
        self._say(f"fly mode {'on: WASD, Space/C, drag to look' if self.camera_ctl.fly else 'off: orbit'}")

    def reset_camera(self):
        self.camera_ctl.reset()
        self._say("camera reset")

    def reset_light(self):
        self.light_ctl.reset()
        self._say("light reset")

    def step_cone(self, sign: int):
        self.light_ctl.step_cone(sign * CONE_STEP)

    def step_intensity(self, sign: int):
        self.light_ctl.scale_intensity(INTENSITY_STEP ** sign)

    def set_setting(self, name: str, value) -> bool:
        """Change one render setting; an invalid value leaves everything as it was and says why."""
        try:
            self.renderer.configure(**{name: value})
        except WgpuIlError as e:
            self._say(str(e))
            return False
        if name == "il" and value != "off":
            self._last_il = value
        if name == "shadows" and value != "off":
            self._last_shadows = value
        note = ""
        if name in ("shadows", "il") and self.renderer.settings.shadows != "off" \
                and self.renderer.settings.il == "off":
            note = " (indirect shadows need indirect light: press i)"
        self._say(f"{name} = {value}{note}")
        return True

    def cycle_setting(self, name: str, step: int = 1):
        choices = setting_choices(name)
        if not choices:
            return
        if name == "il":
            choices = tuple(c for c in choices if c != "off") or choices
        value = getattr(self.renderer.settings, name)
        i = choices.index(value) if value in choices else -step
        # skip values the current settings refuse (e.g. a kernel larger than the VPL map)
        for k in range(1, len(choices) + 1):
            candidate = choices[(i + k * step) % len(choices)]
            if candidate != value and self.set_setting(name, candidate):
                return

    def toggle_il(self):
        s = self.renderer.settings
        self.set_setting("il", "off" if s.il != "off" else self._last_il)

    def toggle_shadows(self):
        s = self.renderer.settings
        if s.shadows != "off":
            self.set_setting("shadows", "off")
            return
        structures = [m for m in settings_module.SHADOW_MODES if m != "off"]
        if not structures:
            self._say("no indirect-shadow structure is available yet (settings.SHADOW_MODES)")
            return
        want = self._last_shadows if self._last_shadows in structures else structures[0]
        self.set_setting("shadows", want)

    def cycle_shadows(self):
        structures = [m for m in settings_module.SHADOW_MODES if m != "off"]
        if not structures:
            self._say("no indirect-shadow structure is available yet (settings.SHADOW_MODES)")
            return
        current = self.renderer.settings.shadows
        i = structures.index(current) if current in structures else -1
        self.set_setting("shadows", structures[(i + 1) % len(structures)])

    def step_kernel(self, sign: int):
        self.set_setting("kernel", max(1, self.renderer.settings.kernel + 2 * sign))

    def step_grid(self, sign: int):
        name = grid_setting(self.renderer.settings)
        if name is None:
            self._say("these settings have no grid size")
            return
        n = grid_value(self.renderer) or 32
        self.set_setting(name, max(1, n * 2 if sign > 0 else n // 2))

    def step_exposure(self, sign: int):
        e = float(np.clip(self.renderer.settings.exposure + sign * EXPOSURE_STEP, -40, 40))
        self.set_setting("exposure", e)

    def available_views(self) -> list[str]:
        produced = produced_buffers(self.renderer)
        views = ["final"] + [v for v in VIEW_ORDER[1:] if v in produced]
        views += [b for b in produced if b not in views and b not in HIDDEN_BUFFERS
                  and any(b.startswith(p) or p in b for p in EXTRA_VIEW_PREFIXES)]
        return views

    def next_view(self, step: int = 1):
        views = self.available_views()
        i = views.index(self.view) if self.view in views else 0
        self.set_view(views[(i + step) % len(views)])

    def set_view(self, name: str):
        if name != "final" and name not in produced_buffers(self.renderer):
            self._say(f"{name} is not produced with the current settings")
        self.view = name

    def effective_view(self) -> str:
        """The chosen view, or "final" while the settings do not produce it (e.g. IL off)."""
        if self.view == "final" or self.view in produced_buffers(self.renderer):
            return self.view
        return "final"

    def _say(self, message: str):
        self.status = message

    # -- frame ---------------------------------------------------------------------------

    def render_size(self) -> tuple[int, int]:
        w, h = self.canvas.get_physical_size() if self.canvas is not None else self.size
        return max(1, round(w * self.render_scale)), max(1, round(h * self.render_scale))

    def render_view(self) -> np.ndarray:
        """Render one frame (reading back only the shown buffer) and return the view's picture."""
        w, h = self.render_size()
        s = self.renderer.settings
        if (s.width, s.height) != (w, h):
            self.renderer.resize(w, h)
        view = self.effective_view()
        frame = self.renderer.render(self.scene, camera=self.camera_ctl.camera(),
                                     light=self.light_ctl.light(),
                                     buffers=() if view == "final" else [view])
        if view == "final":
            image = frame.image
        else:
            image = picture(view, frame.buffers[view], self.renderer.settings.exposure)
        self.last_frame, self.last_view = frame, view
        self.last_image = np.ascontiguousarray(image[..., :3], np.uint8)
        return self.last_image

    def draw(self) -> np.ndarray:
        """One frame: advance held keys, render, present (with HUD); returns what was shown
        (before an imgui HUD, which only exists on the canvas)."""
        now = time.perf_counter()
        if self._last_draw_time is not None:
            dt = now - self._last_draw_time
            self.update(dt)
            if dt > 0:
                self.fps = 1 / dt if self.fps == 0 else 0.9 * self.fps + 0.1 / dt
        self._last_draw_time = now
        image = self.render_view()
        display = image
        if self.hud == "text" and self.hud_visible:
            size = self.canvas.get_physical_size() if self.canvas is not None else None
            display = draw_text_hud(image, self.hud_lines(), size)
        self.last_display = display
        if self._present is not None:
            self._present.present(display)
            if self._imgui is not None:
                self._imgui.render()
        self.frames += 1
        if self._screenshot_pending:
            self._screenshot_pending = False
            self.screenshot()
        return display

    # -- screenshots ---------------------------------------------------------------------

    def request_screenshot(self):
        """Save the last frame now, or the next one if nothing was drawn yet."""
        if self.last_image is None:
            self._screenshot_pending = True
        else:
            self.screenshot()

    def screenshot(self, stem: str | Path | None = None) -> tuple[Path, Path]:
        """Write STEM.png (the view's display image, no HUD) and STEM.exr (its linear data:
        radiance for the final image, the raw buffer for a debug view)."""
        from . import io

        if self.last_frame is None:
            raise WgpuIlError("nothing drawn yet: no screenshot")
        view = self.last_view
        if stem is None:
            tag = view.replace(".", "-")
            n = 0
            while True:
                stem = self.screenshot_dir / f"{self.scene.name}-{tag}-{n:03d}"
                if not (stem.with_suffix(".png").exists() or stem.with_suffix(".exr").exists()):
                    break
                n += 1
        stem = Path(stem)
        linear = self.last_frame.color if view == "final" else self.last_frame.buffers[view]
        try:
            png = io.save(stem.with_suffix(".png"), self.last_image)
            exr = io.save(stem.with_suffix(".exr"), np.asarray(linear, np.float32))
        except WgpuIlError as e:
            self._say(f"screenshot failed: {e}")
            raise
        self.screenshots += [png, exr]
        self._say(f"saved {png} + {exr.name}")
        return png, exr

    # -- HUD -----------------------------------------------------------------------------

    def hud_lines(self, timings: bool = True) -> list[str]:
        s = self.renderer.settings
        f = self.last_frame
        lines = [f"{self.fps:5.1f} FPS" + (f"   CPU {f.cpu_ms:.1f} ms" if f else "")]
        if f and f.timings.get("frame") is not None:
            lines[0] += f"   GPU {f.timings['frame']:.2f} ms"
        lines.append(self.gpu.name)
        cw, ch = self.canvas.get_physical_size() if self.canvas is not None else self.size
        lines.append(f"{self.scene.name}: {self.scene.triangle_count} triangles, "
                     f"{s.width}x{s.height} of {cw}x{ch}")
        view = self.effective_view()
        lines.append(f"view: {view}" + ("" if view == self.view else f" ({self.view} not produced)"))
        il = "off" if s.il == "off" else f"{s.il} K={s.kernel} L={s.vpl_level} scale {s.il_scale:g}"
        lines.append(f"IL {il}")
        n = grid_value(self.renderer)
        # the grid N of a structure built on a grid (its setup has one: grid, occupancy)
        structure = getattr(self.renderer, "structure", None)
        gridded = getattr(getattr(structure, "setup", None), "n", None) is not None
        shadows = s.shadows + (f", grid {n}^3" if n is not None and gridded else "")
        if s.shadows != "off" and not shadows_traced(self.renderer):
            shadows += " (needs IL)"
        if f is not None and "segments_traced" in f.stats:
            shadows += f", {f.stats['segments_traced'] / 1e6:.2f} M segments"
        lines.append(f"indirect shadows {shadows}")
        lines.append(f"exposure {s.exposure:+.1f} EV, {s.tonemap}, RSM {s.rsm_size}")
        light = self.light_ctl
        cone = f", cone {math.degrees(light.outer):.1f} deg" if light.is_spot else ""
        lines.append(f"light {light.intensity:.3g}{' cd' if light.is_spot else ' lx'}{cone}")
        lines.append("camera: fly (WASD)" if self.camera_ctl.fly else "camera: orbit")
        if timings and f is not None:
            lines += [f"  {name:<12}{ms:7.3f} ms" for name, ms in f.timings.items() if name != "frame"]
        if self.status:
            lines.append(self.status)
        return lines

    def _gui(self):
        """The imgui panel: stats, a control for every setting, light, camera, keys."""
        from imgui_bundle import imgui

        if not self.hud_visible:
            return
        w, h = self._logical_size
        imgui.set_next_window_pos((8, 8), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size((min(290, max(0.45 * w, 160)), min(640, max(h - 16, 80))),
                                   imgui.Cond_.first_use_ever)
        imgui.set_next_window_bg_alpha(0.65)
        expanded, _ = imgui.begin("wgpu_il viewer (h hides)")
        try:
            if expanded:
                self._gui_body(imgui)
        finally:
            imgui.end()

    def _gui_body(self, imgui):
        for line in self.hud_lines(timings=False)[:4]:
            imgui.text(line)
        f = self.last_frame
        if f is not None and f.timings and imgui.collapsing_header(
                "GPU time per pass", imgui.TreeNodeFlags_.default_open):
            for name, ms in f.timings.items():
                imgui.text(f"{name:<12}{ms:8.3f} ms")
        if f is not None and "vpl_evaluations" in f.stats:
            imgui.text(f"{f.stats['vpl_evaluations'] / 1e6:.2f} M VPL evaluations")

        imgui.separator_text("View")
        views = self.available_views()
        current = views.index(self.view) if self.view in views else 0
        changed, i = imgui.combo("buffer", current, views)
        if changed:
            self.set_view(views[i])
        scales = (1.0, 0.5, 0.25)
        i = min(range(len(scales)), key=lambda k: abs(scales[k] - self.render_scale))
        changed, i = imgui.combo("render scale", i, [f"{v:g}" for v in scales])
        if changed:
            self.render_scale = scales[i]

        if imgui.collapsing_header("Render settings", imgui.TreeNodeFlags_.default_open):
            self._gui_settings(imgui)

        imgui.separator_text("Light")
        light = self.light_ctl
        changed, v = imgui.slider_float("intensity", light.intensity, light.home.intensity / 64,
                                        light.home.intensity * 64, "%.3g",
                                        imgui.SliderFlags_.logarithmic)
        if changed and v > 0:
            light.scale_intensity(v / light.intensity)
        if light.is_spot:
            changed, v = imgui.slider_angle("outer cone", light.outer, math.degrees(CONE_RANGE[0]),
                                            math.degrees(CONE_RANGE[1]))
            if changed:
                light.set_cone(v)
        if imgui.button("reset light"):
            self.reset_light()

        imgui.separator_text("Camera")
        changed, fly = imgui.checkbox("fly mode (WASD)", self.camera_ctl.fly)
        if changed:
            self.toggle_fly()
        imgui.same_line()
        if imgui.button("reset camera"):
            self.reset_camera()
        if imgui.button("screenshot (PNG + EXR)"):
            self.request_screenshot()
        if imgui.collapsing_header("Keys"):
            for keys, what in key_help():
                imgui.text(f"{keys:<12} {what}")
        if self.status:
            imgui.text_wrapped(self.status)

    def _gui_settings(self, imgui):
        s = self.renderer.settings
        for field in dataclasses.fields(s):
            name = field.name
            if name in UNSHOWN_SETTINGS:
                continue
            value = getattr(s, name)
            choices = setting_choices(name)
            new = value
            if choices:
                labels = [f"{c:g}" if isinstance(c, float) else str(c) for c in choices]
                i = choices.index(value) if value in choices else 0
                changed, i = imgui.combo(name, i, labels)
                new = choices[i] if changed else value
            elif isinstance(value, bool):
                changed, new = imgui.checkbox(name, value)
            elif name == "rsm_size":
                i = RSM_SIZES.index(value) if value in RSM_SIZES else 0
                changed, i = imgui.combo(name, i, [str(v) for v in RSM_SIZES])
                new = RSM_SIZES[i] if changed else value
            elif name == "kernel":
                changed, v = imgui.slider_int(name, value, 1, max(3, s.vpl_size | 1))
                new = v | 1 if changed else value
            elif name == "exposure":
                changed, new = imgui.slider_float(name, value, -10.0, 10.0, "%+.1f EV")
            elif name == grid_setting(s):
                shown = grid_value(self.renderer) or 32
                changed, v = imgui.slider_int(f"{name} (N)", shown, 4, 128)
                new = v if changed else value
            elif value is None:
                imgui.text_disabled(f"{name}: auto")
                continue
            elif isinstance(value, int):
                changed, new = imgui.input_int(name, value)
            elif isinstance(value, float):
                changed, new = imgui.drag_float(name, value, max(abs(value), 0.01) * 0.01)
            else:
                imgui.text_disabled(f"{name}: {value}")
                continue
            if new != value:
                self.set_setting(name, new)


# ----------------------------------------------------------------------------- presenting


class _Presenter:
    """Uploads an 8-bit image into a texture and blits it onto the canvas (present.wgsl)."""

    BACKGROUND = (0.08, 0.08, 0.08, 1.0)

    def __init__(self, device, canvas):
        import wgpu

        from . import gpu as g

        self.wgpu = wgpu
        self.device = device
        self.context = canvas.get_wgpu_context()
        preferred = self.context.get_preferred_format(device.adapter)
        # Our image is already sRGB-encoded: a plain unorm target takes its bytes as they are.
        # Where only an sRGB target exists, the image texture is sRGB too, so the hardware's
        # decode on load and encode on store cancel.
        self.format = preferred.replace("-srgb", "")
        try:
            self.context.configure(device=device, format=self.format)
        except Exception:
            self.format = preferred
            self.context.configure(device=device, format=self.format)
        self.image_format = "rgba8unorm-srgb" if self.format.endswith("-srgb") else "rgba8unorm"
        module = g.shader_module(device, "present.wgsl")
        self.pipeline = device.create_render_pipeline(
            label="present", layout="auto",
            vertex={"module": module, "entry_point": "vs_main", "buffers": []},
            primitive={"topology": "triangle-list"},
            fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": self.format}]})
        self.params = device.create_buffer(label="present params", size=32,
                                           usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.texture = None
        self.bind_group = None

    def _ensure_texture(self, w: int, h: int):
        if self.texture is not None and tuple(self.texture.size[:2]) == (w, h):
            return
        if self.texture is not None:
            self.texture.destroy()
        usage = self.wgpu.TextureUsage.TEXTURE_BINDING | self.wgpu.TextureUsage.COPY_DST
        self.texture = self.device.create_texture(label="viewer image", size=(w, h, 1),
                                                  format=self.image_format, usage=usage)
        self.bind_group = self.device.create_bind_group(
            layout=self.pipeline.get_bind_group_layout(0),
            entries=[{"binding": 0, "resource": {"buffer": self.params, "offset": 0, "size": 32}},
                     {"binding": 1, "resource": self.texture.create_view()}])

    def present(self, image: np.ndarray):
        h, w = image.shape[:2]
        self._ensure_texture(w, h)
        rgba = np.empty((h, w, 4), np.uint8)
        rgba[..., :3] = image[..., :3]
        rgba[..., 3] = 255
        self.device.queue.write_texture({"texture": self.texture}, rgba,
                                        {"bytes_per_row": w * 4, "rows_per_image": h}, (w, h, 1))
        target = self.context.get_current_texture()
        tw, th = target.size[0], target.size[1]
        self.device.queue.write_buffer(self.params, 0, np.array(
            [*fit_rect(w, h, tw, th), *self.BACKGROUND], np.float32).tobytes())
        encoder = self.device.create_command_encoder(label="present")
        rp = encoder.begin_render_pass(color_attachments=[{
            "view": target.create_view(), "clear_value": self.BACKGROUND,
            "load_op": "clear", "store_op": "store"}])
        rp.set_pipeline(self.pipeline)
        rp.set_bind_group(0, self.bind_group)
        rp.draw(3)
        rp.end()
        self.device.queue.submit([encoder.finish()])


def fit_rect(w: int, h: int, tw: int, th: int) -> tuple[float, float, float, float]:
    """Where a w×h image goes on a tw×th canvas: all of it when the aspects agree (full- and
    IL-resolution buffers), else the largest centred rectangle of the image's aspect (RSM)."""
    if abs(w / h - tw / th) <= 0.05 * (tw / th):
        return 0.0, 0.0, float(tw), float(th)
    s = min(tw / w, th / h)
    return (tw - w * s) / 2, (th - h * s) / 2, w * s, h * s


def draw_text_hud(image: np.ndarray, lines: list[str], size=None) -> np.ndarray:
    """The HUD drawn with Pillow's default font into a copy of the image, first scaled (nearest,
    placed as the blit would place it) to `size` (w, h) so the text is at the canvas's
    resolution rather than the render's."""
    from PIL import Image, ImageDraw, ImageFont

    pil = Image.fromarray(np.ascontiguousarray(image[..., :3]), "RGB")
    if size is not None and tuple(size) != pil.size:
        x0, y0, w, h = fit_rect(pil.width, pil.height, *size)
        background = tuple(round(255 * c) for c in _Presenter.BACKGROUND[:3])
        canvas = Image.new("RGB", tuple(size), background)
        canvas.paste(pil.resize((max(1, round(w)), max(1, round(h))), Image.NEAREST),
                     (round(x0), round(y0)))
        pil = canvas
    pil = pil.convert("RGBA")
    overlay = Image.new("RGBA", pil.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    font = ImageFont.load_default()
    pad, step = 4, 12
    width = max((draw.textlength(line, font=font) for line in lines), default=0)
    draw.rectangle([0, 0, width + 2 * pad, len(lines) * step + 2 * pad], fill=(0, 0, 0, 150))
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * step), line, fill=(255, 255, 255, 255), font=font)
    return np.asarray(Image.alpha_composite(pil, overlay).convert("RGB"))


# ----------------------------------------------------------------------------- scenes


def _as_scene(scene) -> Scene:
    """A Scene from a Scene, a file path or a built-in name; a missing camera or light gets a
    default one (the viewer is for exploring: it frames what is there and lights it)."""
    if not isinstance(scene, Scene):
        from .loaders import load_scene

        scene = load_scene(scene)
    if scene.camera is None or scene.light is None:
        scene = scene.copy()
        if scene.camera is None:
            scene.cameras.insert(0, default_camera(scene))
        if scene.light is None:
            scene.lights.insert(0, default_light(scene))
    return scene


# ----------------------------------------------------------------------------- window, CLI


def _glfw_backend():
    try:
        from rendercanvas.glfw import RenderCanvas, loop
    except ImportError as e:
        raise WgpuIlError(f"the viewer window needs rendercanvas and glfw ({e}): "
                          "pip install 'wgpu_il[view]'") from None
    return RenderCanvas, loop


def run_window(scene="cornell", width: int = 640, height: int = 512, *, frames: int | None = None,
               screenshot: bool = False, **viewer_options) -> Viewer:
    """Open the viewer in a glfw window and run until it is closed (Escape, Q, the window's close
    button) or, with `frames`, until that many frames are drawn: then the screenshot key (if
    `screenshot`) and Escape go through the canvas's event queue like real key presses."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise WgpuIlError("no display (neither DISPLAY nor WAYLAND_DISPLAY is set): run the viewer "
                          "on a desktop, or under Xvfb (xvfb-run wgpu-il view); "
                          "`wgpu-il render` works without one")
    RenderCanvas, loop = _glfw_backend()
    scene = _as_scene(scene)
    canvas = RenderCanvas(size=(width, height), title=f"wgpu-il view: {scene.name} ($fps FPS)",
                          update_mode="continuous", max_fps=60, vsync=False)
    viewer = Viewer(canvas, scene, **viewer_options)
    if frames is not None:
        def draw_counted():
            viewer.draw()
            if viewer.frames == frames:
                if screenshot:
                    canvas.submit_event({"event_type": "key_down", "key": "p", "modifiers": ()})
                canvas.submit_event({"event_type": "key_down", "key": "Escape", "modifiers": ()})

        canvas.request_draw(draw_counted)
    start = time.perf_counter()
    loop.run()
    elapsed = time.perf_counter() - start
    shots = "".join(f", saved {p}" for p in viewer.screenshots)
    print(f"wgpu-il view: {viewer.frames} frames in {elapsed:.1f} s "
          f"({viewer.frames / max(elapsed, 1e-9):.1f} FPS) on {viewer.gpu.name}{shots}")
    return viewer


def add_view_parser(subparsers) -> argparse.ArgumentParser:
    """Add `view [SCENE]` to the `wgpu-il` command line (subparsers of cli.build_parser)."""
    from .cli import _add_render_options

    keys = "\n".join(f"  {k:<24} {what}" for k, what in key_help())
    p = subparsers.add_parser(
        "view", help="explore a scene in a window: camera, light, settings, debug views, GPU timings",
        description="Open the interactive viewer (rendercanvas + glfw; on Linux without a screen "
                    "run it under Xvfb).", epilog="keys and mouse:\n" + keys,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", nargs="?", default="cornell",
                   help="a .gltf/.glb/.obj file or a built-in scene (default %(default)s)")
    _add_render_options(p)  # --width/--height are the window's size here
    if "--shadows" not in p._option_string_actions:  # cli may offer it itself one day
        p.add_argument("--shadows", choices=settings_module.SHADOW_MODES, default=None,
                       help="indirect-shadow structure (default: the settings' default)")
    p.add_argument("--scale", type=float, default=None,
                   help="render resolution as a fraction of the window "
                        "(default: 0.5 on a CPU adapter such as lavapipe, else 1)")
    p.add_argument("--hud", choices=("auto", "imgui", "text", "off"), default="auto",
                   help="HUD: an imgui panel with controls, text drawn into the image, or none "
                        "(default: imgui when imgui-bundle is installed)")
    p.add_argument("--screenshot-dir", default=".", help="where screenshots go (default: .)")
    p.add_argument("--frames", type=int, default=None, help="close after N frames (tests, CI)")
    p.add_argument("--screenshot", action="store_true",
                   help="with --frames: take a screenshot before closing")
    p.set_defaults(func=cmd_view)
    return p


def cmd_view(args):
    from . import cli
    from .loaders import parse_camera_spec, parse_light_spec

    settings = cli._settings(args)
    if getattr(args, "shadows", None):
        settings["shadows"] = args.shadows
    if args.frames is not None and args.frames < 1:
        raise WgpuIlError(f"--frames must be at least 1, got {args.frames}")
    camera = parse_camera_spec(args.camera) if args.camera else None
    light = parse_light_spec(args.light) if args.light else None
    from .loaders import load_scene

    scene = load_scene(args.scene, camera=camera, light=light)
    run_window(scene, args.width, args.height, frames=args.frames, screenshot=args.screenshot,
               hud=args.hud, render_scale=args.scale, screenshot_dir=args.screenshot_dir, **settings)


def main(argv=None) -> int:
    """`python -m wgpu_il.viewer [SCENE] [OPTIONS]`: the same as `wgpu-il view`."""
    parser = argparse.ArgumentParser(prog="wgpu-il")
    add_view_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["view", *(sys.argv[1:] if argv is None else argv)])
    from .cli import run_parsed

    return run_parsed(args)


if __name__ == "__main__":
    sys.exit(main())
