"""The interactive viewer (issue 7): explore a scene live, move the light, switch passes and
structures, see every buffer and the per-pass GPU timings.

`Viewer` holds the scene, a `Renderer`, a camera controller (`OrbitCamera`: orbit, pan, zoom,
fly) and a light controller per light (`LightController`: aim, move, cone, intensity; the
selected one is `light_ctl`, light_views.LightSet), the current debug view (state.py, and the
lights' own RSM and shadow-map views, light_views.py) and the HUD (hud.py). Its logic runs
without a window: `handle_event` takes rendercanvas event dicts (the field names of
rendercanvas 2.7: `event_type`, `x`, `y`, `button`, `buttons`, `modifiers`, `dx`, `dy`, `key`,
`width`, `height`, `pixel_ratio`), and `draw()` renders with the Renderer, reading back only
the buffer the current view shows. With a canvas, `draw()` then uploads the view's 8-bit image
into a texture and blits it onto the canvas (presentation.py), or with present="gpu" (the
window's) blits the renderer's display texture itself, and the HUD (imgui-bundle through
`wgpu.utils.imgui`, or text drawn into the image with Pillow) goes on top. On rendercanvas's
offscreen canvas `canvas.draw()` returns exactly what a window would show. A scene's glTF
animations play (playback.py): before each frame the scene is posed by Scene.evaluate, as
`animate` poses its frames, and the renderer re-uploads what moved.

`wgpu-il view [SCENE]` opens it in a glfw window (cli/view.py, window.py: `run_window`);
`python -m wgpu_il.viewer [SCENE]` does the same. The key bindings are in `BINDINGS` (shown in
the HUD and in `wgpu-il view --help`).

Only numpy and the scene side of wgpu_il are imported here at module level: wgpu, rendercanvas,
glfw and imgui-bundle load when a viewer or window is made, so `wgpu-il --help` stays fast and
works without the `view` extra.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

import numpy as np

from ..errors import WgpuIlError
from ..output.views import picture
from ..settings import IL_MODES
from .cameras import CameraActions
from .controls import (
    AIM_RADIANS_PER_PIXEL,
    ARROWS,
    BINDINGS,
    CONE_STEP,
    EXPOSURE_STEP,
    FLY_KEYS,
    HOLD_DELAY,
    INTENSITY_STEP,
    KEY_AIM_RATE,
    KEY_AIM_STEP,
    KEY_MOVE_RATE,
    KEY_MOVE_STEP,
    MAX_DT,
    VERTICAL_KEYS,
    ZOOM_PER_NOTCH,
    OrbitCamera,
    as_scene,
    unit,
)
from .hud import draw_text_hud, hud_lines, imgui_panel
from .light_views import (
    LightActions,
    LightSet,
    light_debug_image,
    parse_light_view,
)
from .options import check_imgui_hud, check_viewer_options, default_render_scale, imgui_missing
from .playback import Playback, PlaybackActions
from .presentation import Presenter
from .screenshots import ScreenshotActions
from .state import (
    EXTRA_VIEW_PREFIXES,
    GRID_SETTING,
    HIDDEN_BUFFERS,
    VIEW_ORDER,
    grid_note,
    grid_value,
    produced_buffers,
    setting_choices,
    shadow_structures,
)

#: frames in flight of the window (frames_in_flight="auto"). wgpu-py's poll thread waits for the
#: newest submission, so a frame's read-back resolves one submission late: with 2 in flight the
#: collect of the previous frame waited for the one just submitted, and the GPU idled while the
#: next was recorded (H100, 1280×1024, rev 2bc4562: 0.56× the bench's real FPS without shadows,
#: 0.65× with grid shadows; the bench keeps 3 for that reason, bench/options.py). On a CPU
#: adapter the "GPU" is these cores, so a third frame adds latency and no overlap.
WINDOW_FRAMES_IN_FLIGHT = {"GPU": 3, "CPU": 2}


class Viewer(CameraActions, LightActions, PlaybackActions, ScreenshotActions):
    """The interactive viewer. `canvas` is a rendercanvas canvas (glfw window, offscreen canvas)
    or None to run headless: then `draw()` just returns the display image.

    Keyword options: `size` (w, h: headless only), `renderer` (reuse one), `hud` ("imgui",
    "text", "off" or "auto": imgui when imgui-bundle imports, else text; off when headless), `render_scale`
    (render resolution as a fraction of the canvas; None: 0.5 on a CPU adapter such as
    lavapipe, else 1), `screenshot_dir`, `frames_in_flight` (1: every draw shows the frame it
    rendered; N > 1: a draw submits a frame and collects the oldest of N in flight, so CPU and
    GPU work at once — frame.loop.FrameLoop, overflowed frames flagged on the HUD and fixed from
    the next one; "auto", the window's: WINDOW_FRAMES_IN_FLIGHT). `present`: "image" shows
    each frame's display image read back into numpy (`last_image`; the text HUD and the debug
    views always take this path), "gpu" (the window's) blits the renderer's display texture
    onto the canvas on the GPU for the final view, reading nothing back but for a screenshot
    (of the frame shown: those textures, read back).
    The scene's glTF animation plays from the start (playback.py): `animation` (a name or
    index; None: all at once), `start` (seconds), `loop` (wrap at the end, else stop there) and
    `play` (False: paused at `start`), as `wgpu-il view --animation/--start/--no-loop/--no-play`.
    `camera`: the scene camera (name or index) the view starts at (e / E cycle them).
    Every other keyword is a render setting (`RenderSettings`)."""

    def __init__(self, canvas=None, scene="cornell", *, size=(640, 480), renderer=None, hud="auto",
                 render_scale=None, screenshot_dir=".", frames_in_flight: int = 1,
                 present: str = "image", animation=None, play: bool = True, loop: bool = True,
                 start: float = 0.0, camera=None, **settings):
        from ..renderer import Renderer

        self.size, self.screenshot_dir = check_viewer_options(size, renderer, screenshot_dir,
                                                              frames_in_flight, canvas, settings)
        self.scene = as_scene(scene, camera)
        self._choose_camera(camera)  # a name or index of the scene's (viewer/cameras.py)
        self.playback = Playback(self.scene, animation, play=play, loop=loop, start=start)
        self.canvas = canvas
        if renderer is None:
            renderer = Renderer(*self.size, **settings)
        elif settings:
            renderer.configure(**settings)
        self.renderer = renderer
        self.gpu = renderer.gpu
        self.device = renderer.device
        self.home_settings = renderer.settings
        if render_scale is None:
            render_scale = default_render_scale(self.gpu)
        if not 0 < render_scale <= 4:
            raise WgpuIlError(f"render scale must be in (0, 4], got {render_scale}")
        self.render_scale = float(render_scale)
        if present not in ("image", "gpu"):
            raise WgpuIlError(f"present must be 'image' or 'gpu', got {present!r}")
        self.present_mode = present
        self._direct = False  # this draw's frame is shown from the display texture
        bounds = self.scene.bounds()
        self.camera_ctl = OrbitCamera(self.scene_camera, bounds, self.size)
        #: every scene light with its controller; the selected one is `light_ctl`
        self.lights = LightSet(self.scene.lights, self.camera_ctl.extent,
                               emits=any(m.emits for m in self.scene.materials))
        self._pose_scene()  # at `start`: the first frame shows the animation's pose
        self._capture = None  # LightCapture, made when a light's debug view is first shown
        self.view = "final"
        self.hud_visible = True
        self.status = ""
        self.frames = 0
        self.fps = 0.0
        self.last_frame = None      # the Frame of the last draw
        self.last_view = None       # the view it shows (the chosen one, or "final" if unavailable)
        self.last_image = None      # H×W×3 uint8: that view's picture (no HUD)
        self.last_display = None    # the same with a text HUD drawn in, when hud == "text"
        self.shown_time = None      # the animation time of the picture on the canvas
        self.screenshots: list[Path] = []
        self.closed = False
        # i switches IL back on in the mode it had (from --il off: the default gather)
        self._last_il = self.home_settings.il if self.home_settings.gather.gathers else IL_MODES[0]
        self._last_shadows = self.home_settings.shadows if self.home_settings.shadows != "off" else None
        self._drag = None  # (mode, last x, last y)
        self._held: dict[str, float] = {}  # key (lower case) → time it went down
        self._shift = False
        self._last_draw_time = None
        self._presented = deque()  # wall times of the frames presented in the last second
        if frames_in_flight == "auto":
            cpu = self.gpu.info.get("adapter_type") == "CPU"
            frames_in_flight = WINDOW_FRAMES_IN_FLIGHT["CPU" if cpu else "GPU"]
        self.frames_in_flight = int(frames_in_flight)  # checked: check_viewer_options
        self._loop = None  # the FrameLoop when frames_in_flight > 1
        self._screenshot_pending = False
        self._shown_textures = None  # (FrameContext, hdr, display) of the frame last blitted
        self.logical_size = tuple(float(v) for v in self.size)
        self._present = None
        self._imgui = None
        self.hud = self._choose_hud(hud)
        if canvas is not None:
            self._attach(canvas)

    @classmethod
    def show_in_notebook(cls, scene="cornell", width: int = 640, height: int = 480, *,
                         canvas_class=None, **options):
        """A viewer on a new Jupyter canvas widget (notebook.py; needs jupyter_rfb); in a
        notebook cell it displays as that live widget. `canvas_class`: another rendercanvas
        canvas class instead (the tests use the offscreen one)."""
        from .notebook import notebook_canvas

        scene = as_scene(scene, options.get("camera"))  # checked before a default camera
        canvas = notebook_canvas(f"wgpu-il: {scene.name}", width, height, canvas_class)
        return cls(canvas, scene, size=(width, height), **options)

    def _ipython_display_(self):
        """In a notebook, a viewer shows as its canvas (a live widget on a Jupyter canvas); one
        without a canvas shows a still of its current view."""
        from IPython.display import display
        from PIL import Image

        display(self.canvas if self.canvas is not None else Image.fromarray(self.draw()))

    # -- set-up --------------------------------------------------------------------------

    def _choose_hud(self, hud: str) -> str:
        if hud not in ("auto", "imgui", "text", "off"):
            raise WgpuIlError(f"hud must be auto, imgui, text or off, got {hud!r}")
        if hud in ("auto", "imgui"):
            if imgui_missing(hud) is not None:
                check_imgui_hud(hud)  # "imgui": one line naming the install
                return "text"
            return "imgui" if self.canvas is not None else ("text" if hud == "imgui" else "off")
        return hud

    def _attach(self, canvas):
        self._present = Presenter(self.device, canvas)
        self.logical_size = tuple(canvas.get_logical_size())
        if self.hud == "imgui":
            from wgpu.utils.imgui import ImguiRenderer

            self._imgui = ImguiRenderer(self.device, canvas)
            from imgui_bundle import imgui

            try:
                imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
            except (TypeError, AttributeError):
                pass
            self._imgui.set_gui(lambda: imgui_panel(self))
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
            if self._imgui_has_keyboard():
                return False
            return self._key_down(event.get("key", ""), mods)
        if kind == "key_up":
            key = event.get("key", "")
            self._held.pop(key.lower() if len(key) == 1 else key, None)
            return False
        if kind == "resize":
            self.logical_size = (float(event.get("width", 1)), float(event.get("height", 1)))
            return True
        return False

    def _imgui_has_keyboard(self) -> bool:
        """A panel field has the keyboard (a value being typed): its keys are not the viewer's.
        wgpu's ImguiRenderer stops only the letter, digit and named keys' events, so typing
        "-0.5" or "1.5" into a field also stepped the exposure and the light's intensity."""
        if self._imgui is None:
            return False
        try:
            return bool(self._imgui.backend.io.want_capture_keyboard)
        except AttributeError:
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
            cam.pan(dx, dy, self.logical_size[1])
        elif mode == "aim_light" and self.light_can("aim"):
            self.light_ctl.aim(dx * AIM_RADIANS_PER_PIXEL, dy * AIM_RADIANS_PER_PIXEL, cam.right, cam.up)
        elif mode == "move_light" and self.light_can("move"):
            depth = float(np.dot(self.light_ctl.position - cam.eye, cam.forward))
            s = cam.metres_per_pixel(self.logical_size[1], depth if depth > 0 else None)
            self.light_ctl.move((dx * cam.right - dy * cam.up) * s)
        return True

    def _wheel(self, event, mods) -> bool:
        notches = float(event.get("dy", 0.0)) / 100.0  # rendercanvas: ±100 per notch, + = toward you
        if not notches:
            return False
        if "Control" in mods:
            self.step_cone(-notches)
        elif "Alt" in mods:
            self.step_intensity(-notches)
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
        if not self.light_can("move" if name in VERTICAL_KEYS or shift else "aim"):
            return
        if name in VERTICAL_KEYS:
            light.move(np.array([0.0, 1.0, 0.0]) * VERTICAL_KEYS[name] * KEY_MOVE_STEP * light.extent * amount)
            return
        sx, sy = ARROWS[name]
        if shift:  # move: right/left along the camera's right, up/down along its level forward
            level = unit(np.array([cam.forward[0], 0.0, cam.forward[2]]))
            light.move((sx * cam.right - sy * level) * KEY_MOVE_STEP * light.extent * amount)
        else:
            light.aim(sx * KEY_AIM_STEP * amount, sy * KEY_AIM_STEP * amount, cam.right, cam.up)

    def update(self, dt: float):
        """Advance the animation and held-key motion by dt seconds (fly WASD, held arrows,
        held step keys)."""
        self.playback.advance(dt)  # the wall clock's (playback.MAX_PLAY_DT caps it)
        dt = min(max(dt, 0.0), MAX_DT)
        if dt == 0 or not self._held:
            return
        now = time.perf_counter()
        self._scrub(self._held, now, dt, HOLD_DELAY, self._shift)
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

    @property
    def light_ctl(self):
        """The selected light's controller (what the light keys, drags and panel move)."""
        return self.lights.current

    def close(self):
        self.closed = True
        if self._capture is not None:
            self._capture.detach()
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
        self._say(f"{self.lights.describe()}: reset")

    def step_cone(self, sign: float):
        if self.light_can("cone"):
            self.light_ctl.step_cone(sign * CONE_STEP)

    def step_intensity(self, sign: float):
        if self.light_can("intensity"):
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
                and not self.renderer.settings.gather.gathers:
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
        self.set_setting("il", "off" if s.gather.gathers else self._last_il)

    def toggle_shadows(self):
        s = self.renderer.settings
        if s.shadows != "off":
            self.set_setting("shadows", "off")
            return
        structures = shadow_structures()
        if not structures:
            self._say("no indirect-shadow structure is available yet (settings.SHADOW_MODES)")
            return
        want = self._last_shadows if self._last_shadows in structures else structures[0]
        self.set_setting("shadows", want)

    def cycle_shadows(self):
        structures = shadow_structures()
        if not structures:
            self._say("no indirect-shadow structure is available yet (settings.SHADOW_MODES)")
            return
        current = self.renderer.settings.shadows
        i = structures.index(current) if current in structures else -1
        self.set_setting("shadows", structures[(i + 1) % len(structures)])

    def step_kernel(self, sign: int):
        self.set_setting("kernel", max(1, self.renderer.settings.kernel + 2 * sign))

    def step_grid(self, sign: int):
        n = grid_value(self.renderer) or 32
        if self.set_setting(GRID_SETTING, max(1, n * 2 if sign > 0 else n // 2)):
            self._say(self.status + grid_note(self.renderer))

    def step_exposure(self, sign: int):
        e = float(np.clip(self.renderer.settings.exposure + sign * EXPOSURE_STEP, -40, 40))
        self.set_setting("exposure", e)

    def produced_buffers(self) -> list[str]:
        """The buffers a frame of the scene lit by the lights that are on has (the emissive
        view's too when the scene emits)."""
        return produced_buffers(self.renderer, self.scene, self.lights.frame_lights()[0])

    def available_views(self) -> list[str]:
        produced = self.produced_buffers()
        views = ["final"] + [v for v in VIEW_ORDER[1:] if v in produced]
        views += [b for b in produced if b not in views and b not in HIDDEN_BUFFERS
                  and any(b.startswith(p) or p in b for p in EXTRA_VIEW_PREFIXES)]
        return views

    def next_view(self, step: int = 1):
        views = self.available_views()
        i = views.index(self.view) if self.view in views else 0
        self.set_view(views[(i + step) % len(views)])

    def set_view(self, name: str):
        parsed = parse_light_view(name)
        if parsed is not None:
            if parsed[1] not in self.light_channels(parsed[0]):
                self._say(f"{name} is not shown now (light off, or not produced with the "
                          "current settings)")
        elif name != "final" and name not in self.produced_buffers():
            self._say(f"{name} is not produced with the current settings")
        self.view = name

    def effective_view(self) -> str:
        """The chosen view, or "final" while the settings do not produce it (e.g. IL off) or
        its light is off."""
        parsed = parse_light_view(self.view)
        if parsed is not None:
            return self.view if parsed[1] in self.light_channels(parsed[0]) else "final"
        if self.view == "final" or self.view in self.produced_buffers():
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
        frame = self._render_frame(view)
        if self._direct and (frame is None or frame.image is None):
            # blitted from the display texture, which holds the newest submission (this
            # draw's), not the frame collected a draw (or depth-1) before it
            self.shown_time = self.playback.time
        if frame is None:  # the first frame in flight: nothing new to show yet
            return None if self._direct else self.last_image
        view = frame.stats.get("view", view)
        parsed = parse_light_view(view)
        if parsed is not None:
            image, data = light_debug_image(self._capture, parsed[1], self.renderer.settings.exposure)
            if image is None:  # not captured (the light went off meanwhile)
                view, image = "final", frame.image
            else:
                frame.buffers[view] = data  # the screenshot's linear data
        elif view == "final":
            image = frame.image
            if image is None:  # presented from the display texture (present="gpu")
                self.last_frame, self.last_view = frame, view
                return None
        else:
            image = picture(view, frame.buffers[view], self.renderer.settings.exposure)
        self.last_frame, self.last_view = frame, view
        self.last_image = np.ascontiguousarray(image[..., :3], np.uint8)
        self.shown_time = frame.stats.get("animation_time")
        return self.last_image

    def _render_frame(self, view):
        """This draw's Frame: render() with one frame in flight; else submit a frame and return
        the oldest one in flight once `frames_in_flight` are (None before that, unless nothing
        has been shown yet)."""
        parsed = parse_light_view(view)
        buffers = () if view == "final" or parsed is not None else [view]
        self._direct = direct = self._presents_texture(view)
        camera = self.camera_ctl.camera()
        lights, indices = self.lights.frame_lights()  # the lights that are on
        self._aim_capture(lights, indices, parsed)
        # the structure's own debug view (grid.occupancy, ...) is read from the structure after
        # its frame, which frames in flight cannot do (FrameLoop raised SceneError at every
        # draw, a traceback in the window): that view renders one frame at a time
        debug = getattr(self.renderer.structure, "debug_buffer", None)
        if self.frames_in_flight <= 1 or (debug is not None and view == debug):
            if self._loop is not None and (self._loop.pending or self._loop.ready):
                self._loop.drain()  # older than this frame: not shown
            frame = self.renderer.render(self.scene, camera=camera, lights=lights,
                                         buffers=buffers, read_image=not direct)
            frame.stats["animation_time"] = self.playback.time
            return frame
        from ..frame.loop import FrameLoop, FrameRequest

        if self._loop is None or self._loop.renderer is not self.renderer:
            if self._loop is not None:  # a new renderer: the old one's frames are not shown
                # and its pending maps held their read-back buffers until it closed
                self._loop.release()
            self._loop = FrameLoop(self.renderer, depth=self.frames_in_flight, recover="flag")
        loop = self._loop
        loop.read_image = not direct  # read when this frame is submitted (FrameLoop.submit)
        # the tag: the view and animation time the frame is rendered for (the HUD says the shown
        # frame's, not the newest submitted one's)
        loop.submit(self.scene, FrameRequest(camera, lights=lights, tag=(view, self.playback.time)),
                    buffers=buffers)
        # keep `depth` in flight once something can be shown meanwhile: the display texture
        # (it holds the newest frame) or the last image
        showable = self.last_frame is not None if direct else self.last_image is not None
        if len(loop.pending) < loop.depth and showable:
            return None
        tag, frame_time = loop.pending[0].request.tag
        frame = loop.collect()
        frame.stats["view"], frame.stats["animation_time"] = tag, frame_time
        return frame

    def _presents_texture(self, view) -> bool:
        """This frame goes onto the canvas from the display texture, not read back."""
        return (self.present_mode == "gpu" and self._present is not None
                and self._present.can_present_textures and view == "final"
                and self.hud != "text")

    def real_fps(self) -> float:
        """Frames presented per wall second, over the last second (over the last two frames
        when they are further apart)."""
        p = self._presented
        if len(p) < 2 or p[-1] <= p[0]:
            return 0.0
        return (len(p) - 1) / (p[-1] - p[0])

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
        self._pose_scene()
        shown = self.last_frame
        image = self.render_view()
        if self.last_frame is not shown:  # a new frame is presented
            self._presented.append(now)
            # the last second's frames, but always the newest two: frames more than a second
            # apart (a large scene on lavapipe) left one, and the HUD said 0.0 FPS
            while len(self._presented) > 2 and now - self._presented[0] > 1.0:
                self._presented.popleft()
        display = image
        if self.hud == "text" and self.hud_visible and image is not None:
            size = self.canvas.get_physical_size() if self.canvas is not None else None
            display = draw_text_hud(image, self.hud_lines(), size)
        self.last_display = display
        if self._present is not None:
            if display is None:  # present="gpu": the newest frame, straight from the GPU
                textures = self.renderer.textures
                self._present.present_texture(textures.texture("display"))
                # what a screenshot reads back: the shown frame (screenshots._read_shown). No
                # numpy image of it: a stale one stood in (shown by a read-back draw with
                # frames in flight, saved by a screenshot)
                self._shown_textures = (self.renderer.frame_context, textures.texture("hdr"),
                                        textures.texture("display"))
                self.last_image = None
            else:
                self._present.present(display)
                self._shown_textures = None
            if self._imgui is not None:
                self._imgui.render()
        self.frames += 1
        if self._screenshot_pending and self.last_frame is not None:
            self._screenshot_pending = False
            self.request_screenshot()  # of the frame just shown (read back if blitted)
        return display

    def _has_picture(self) -> bool:
        """The last frame was read back (a screenshot can be taken of it)."""
        return (self.last_frame is not None and self.last_image is not None
                and (self.last_view != "final" or self.last_frame.image is not None))

    # -- HUD -----------------------------------------------------------------------------

    def hud_lines(self, timings: bool = True) -> list[str]:
        return hud_lines(self, timings)
