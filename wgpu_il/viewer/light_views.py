"""The viewer's lights (issue 15): which one the controls move (`LightSet`: one LightController
per scene light, the selected one, each light on or off) and the debug views of one light's RSM
and shadow map (`LightCapture`, `light_debug_image`).

Why a capture: with several lights the renderer records every light view (a spot or
directional light, or one of a point light's six cube faces) into the same `rsm.*` and
`shadow_map.depth` textures, one after the other (docs/ARCHITECTURE.md, "Several lights per
frame"), so after the frame they hold the last view's. `LightCapture` is a renderer light-view
hook (`Renderer.light_view_hooks`): right after the chosen light's views are recorded it copies
their textures into its own read-back buffer, inside the frame's command buffer. Nothing is
copied while no light view is shown.

Pure logic, no window: the viewer's tests drive `LightSet` and read `light_debug_image` offscreen.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..output.views import debug_view
from .controls import DEFAULT_LIGHT_NAME, LightController

#: the per-light debug views, in cycling order: the RSM's flux, normals and depth, then the
#: direct light's shadow map
CHANNELS = ("rsm.flux", "rsm.normal", "rsm.depth", "shadow_map.depth")
RSM_CHANNELS = CHANNELS[:3]
#: a point light's faces in its atlas (lights.kinds.POINT, core.projection.CUBE_FACES order: +X −X +Y −Y
#: +Z −Z): 3 columns (X, Y, Z) × 2 rows (+, −)
FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
VIEW_PREFIX = "light"


def light_view_name(index: int, channel: str) -> str:
    """The viewer's name of light `index`'s debug view `channel`: "light0/rsm.flux"."""
    return f"{VIEW_PREFIX}{index}/{channel}"


def parse_light_view(name: str):
    """(light index, channel) of a light view name, or None for any other view."""
    head, sep, channel = name.partition("/")
    if not sep or not head.startswith(VIEW_PREFIX) or channel not in CHANNELS:
        return None
    digits = head[len(VIEW_PREFIX):]
    return (int(digits), channel) if digits.isdigit() else None


def light_label(light, index: int) -> str:
    """'2 point "Lamp"': a light's number (from 1, as the HUD counts) and kind and name."""
    kind = type(light).__name__.replace("Light", "").lower()
    name = getattr(light, "name", "") or ""
    return f"{index + 1} {kind}" + (f' "{name}"' if name else "")


class LightSet:
    """Every light of the scene with its controller; `selected` is the one the light controls
    (keys, drags, wheel, panel) act on, `enabled[i]` whether light i is rendered."""

    def __init__(self, lights, extent: float, emits: bool = False):
        if not lights:
            raise ValueError("the viewer needs at least one light (controls.as_scene adds one)")
        self.controllers = [LightController(light, extent) for light in lights]
        #: the scene's emitters light it: with every light off, the frame has none but them
        self.emits = emits
        # the light as_scene adds to a scene its emitters light starts off: the picture is then
        # the scene as `render` shows it (the spot added light the Cornell lamp never had)
        self.home_enabled = [not (emits and getattr(light, "name", None) == DEFAULT_LIGHT_NAME)
                             for light in lights]
        self.enabled = list(self.home_enabled)
        self.selected = 0

    def __len__(self) -> int:
        return len(self.controllers)

    @property
    def current(self) -> LightController:
        return self.controllers[self.selected]

    def select(self, index: int):
        self.selected = int(index) % len(self)

    def step(self, step: int = 1):
        """Select the next (previous, step −1) light, wrapping around."""
        self.select(self.selected + step)

    def toggle(self, index: int | None = None) -> bool:
        """Switch light `index` (default: the selected one) on or off; returns its new state."""
        i = self.selected if index is None else int(index) % len(self)
        self.enabled[i] = not self.enabled[i]
        return self.enabled[i]

    def reset(self):
        """Every light back to the scene's, and on (the added default light of a scene its
        emitters light: off)."""
        for c in self.controllers:
            c.reset()
        self.enabled = list(self.home_enabled)

    def frame_lights(self) -> tuple[list, list[int]]:
        """(the lights to render, the index of each among all lights). With every light off,
        none for a scene its emitters light (the renderer lights it by them alone), else the
        selected light at zero intensity (a black frame: the renderer needs one light)."""
        indices = [i for i, on in enumerate(self.enabled) if on]
        if not indices and self.emits:
            return [], []
        if not indices:
            dark = dataclasses.replace(self.current.light(), intensity=0.0)
            return [dark], [self.selected]
        return [self.controllers[i].light() for i in indices], indices

    def describe(self, index: int | None = None) -> str:
        i = self.selected if index is None else index
        on = "on" if self.enabled[i] else "off"
        return f"light {light_label(self.controllers[i].home, i)} of {len(self)}, {on}"


def light_channels(renderer, lights, light_index: int) -> list[str]:
    """The debug channels light `light_index` of the frame's `lights` has with the renderer's
    settings: the RSM's while it casts indirect light (the `max_il_lights` budget), the shadow
    map while direct shadows are shadow-mapped and the light is within `max_shadowed_lights`
    (beyond it no shadow map is drawn: the texture would still hold another light's)."""
    s = renderer.settings
    produced = set(renderer.buffer_names())
    channels = []
    if s.max_il_lights is None or light_index < s.max_il_lights:
        channels += [c for c in RSM_CHANNELS if c in produced]
    shadowed = s.max_shadowed_lights is None or light_index < s.max_shadowed_lights
    if "shadow_map.depth" in produced and shadowed:
        channels.append("shadow_map.depth")
    return channels


class LightCapture:
    """Copies the RSM and shadow-map textures of one light (`target`, the very light object the
    frame renders) right after its views are recorded: a renderer light-view hook (see the
    module docstring). `arrays()` reads the last frame's copies back."""

    def __init__(self, renderer):
        self.renderer = renderer
        self.target = None          # the light object whose views are captured; None: none
        self.names: tuple = ()      # the textures to copy (CHANNELS the frame produces)
        self.buffer = None          # MAP_READ | COPY_DST, grown as needed
        self.layout: dict = {}      # (face, name) → (offset, texture) of the last frame
        #: the captured light's kind's shadow_map_divisor: its views draw that share of the map
        self.shadow_map_divisor = 1
        renderer.light_view_hooks.append(self.record)

    def detach(self):
        if self.record in self.renderer.light_view_hooks:
            self.renderer.light_view_hooks.remove(self.record)

    def aim(self, light, names):
        """Capture `light`'s `names` from the next frame on (None: capture nothing)."""
        self.target = light
        self.names = tuple(names) if light is not None else ()

    def record(self, encoder, ctx):
        """The hook: after one light view's passes (ctx.light, ctx.projection.face)."""
        if self.target is None or ctx.light is not self.target or not self.names:
            return
        from ..gpu import resources as g

        cube_face = int(getattr(ctx.projection, "face", -1))  # −1: one view (spot, directional)
        face = max(cube_face, 0)
        if face == 0:
            self.layout = {}
            self.shadow_map_divisor = ctx.light_kind.shadow_map_divisor
        textures = [(n, ctx.textures.texture(n)) for n in self.names]
        per_face = sum(g.texture_row_bytes(t) * t.size[1] for _, t in textures)
        self._ensure(per_face * (6 if cube_face >= 0 else 1))
        offset = face * per_face
        for name, tex in textures:
            g.copy_texture_to(encoder, tex, self.buffer, offset)
            self.layout[(face, name)] = (offset, tex)
            offset += g.texture_row_bytes(tex) * tex.size[1]

    def _ensure(self, size: int):
        import wgpu

        if self.buffer is not None and self.buffer.size >= size:
            return
        # the old buffer is dropped, not destroyed: a frame in flight may still copy into it
        self.buffer = self.renderer.device.create_buffer(
            label="viewer light capture", size=size,
            usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)

    def arrays(self) -> dict:
        """{(face, name): H×W×C float32} of the last frame that captured (waits for it); face
        is 0 for a spot or directional light, 0..5 for a point light's cube faces."""
        import wgpu

        from ..gpu import resources as g

        if self.buffer is None or not self.layout:
            return {}
        self.buffer.map_sync(wgpu.MapMode.READ)
        try:
            return {key: g.texture_from_mapped(self.buffer, tex, offset)
                    for key, (offset, tex) in self.layout.items()}
        finally:
            self.buffer.unmap()


def face_atlas(faces: list[np.ndarray]) -> np.ndarray:
    """Six cube faces (CUBE_FACES order) as one array of 3 columns (X, Y, Z) × 2 rows (+, −);
    one face: itself."""
    if len(faces) == 1:
        return faces[0]
    top = np.concatenate(faces[0::2], axis=1)
    bottom = np.concatenate(faces[1::2], axis=1)
    return np.concatenate([top, bottom], axis=0)


def light_debug_data(capture: LightCapture, channel: str) -> np.ndarray | None:
    """The captured light's `channel` as float data (a point light's six faces as an atlas,
    face_atlas), or None if the last frame did not capture it."""
    arrays = capture.arrays()
    faces = sorted(face for face, name in arrays if name == channel)
    if not faces:
        return None
    data = [arrays[(face, channel)] for face in faces]
    divisor = capture.shadow_map_divisor
    if channel == "shadow_map.depth" and divisor > 1:
        # the kind's views draw the top left of the map (LightKind.shadow_map_divisor: a cube face)
        data = [d[:d.shape[0] // divisor, :d.shape[1] // divisor] for d in data]
    return face_atlas(data)


def light_debug_image(capture: LightCapture, channel: str, exposure_ev: float = 0.0):
    """(H×W×3 uint8 picture, its float data) of the captured light's `channel`, mapped as the
    frame's own buffers are (output.views.debug_view: flux scaled to its 99th percentile, normals
    ½n+½, depth a heat ramp over its covered range; a cube's faces over one range, so their
    seams compare); (None, None) if not captured."""
    data = light_debug_data(capture, channel)
    if data is None:
        return None, None
    return np.ascontiguousarray(debug_view(channel, data, exposure_ev)[..., :3]), data


class LightActions:
    """The Viewer's light actions (keys j/J, 1-9, o, b/B and the panel): select a light,
    switch one on or off, cycle the lights' debug views. A mixin of `app.Viewer`, which has
    `lights` (LightSet), `light_ctl`, `renderer`, `view`, `set_view`, `_say` and `_capture`."""

    def select_light(self, step: int = 1):
        """Select the next (previous) light: the light controls act on it from now on. A light
        debug view follows the selection to the new light's same channel, where it has one."""
        self.lights.step(step)
        self._follow_selection()
        self._say(f"selected {self.lights.describe()}")

    def select_light_number(self, number: int):
        """Select light `number` (1 = the first), if the scene has that many."""
        if not 1 <= number <= len(self.lights):
            self._say(f"the scene has {len(self.lights)} light(s), not {number}")
            return
        self.lights.select(number - 1)
        self._follow_selection()
        self._say(f"selected {self.lights.describe()}")

    def _follow_selection(self):
        parsed = parse_light_view(self.view)
        if parsed is not None:
            channels = self.light_channels(self.lights.selected)
            channel = parsed[1] if parsed[1] in channels else (channels[0] if channels else None)
            self.view = light_view_name(self.lights.selected, channel) if channel else "final"

    def toggle_light(self, index: int | None = None):
        """Switch the selected light (or light `index`) on or off."""
        self.lights.toggle(index)
        i = self.lights.selected if index is None else index
        note = ("" if any(self.lights.enabled) else " (every light off: the emitters alone)"
                if self.lights.emits else " (every light off: a black frame)")
        self._say(f"{self.lights.describe(i)}{note}")

    def light_channels(self, index: int) -> list[str]:
        """The debug channels light `index` has now (none while it is off)."""
        lights, indices = self.lights.frame_lights()
        if index not in indices or not self.lights.enabled[index]:
            return []
        return light_channels(self.renderer, lights, indices.index(index))

    def available_light_views(self) -> list[str]:
        """"final", then per light that is on its RSM channels and shadow map (CHANNELS): what
        the light-view key cycles through."""
        views = ["final"]
        for i in range(len(self.lights)):
            views += [light_view_name(i, c) for c in self.light_channels(i)]
        return views

    def next_light_view(self, step: int = 1):
        """The next (previous) light debug view; the light it shows becomes the selected one.
        The final image sits in the cycle just before the selected light's first view: from a
        view of no light, b shows the selected light's first view and B the view before it.
        (b started at light 1 whatever was selected: after j / 1-9 had picked light 3, b showed
        light 1's RSM and selected light 1 again, while the status line said light 3.)"""
        views = self.available_light_views()
        if len(views) == 1:
            self._say("no light has a debug view now (every light is off, or beyond the "
                      "--max-il-lights and --max-shadowed-lights budgets)")
            return
        if parse_light_view(self.view) is not None and self.view in views:
            shown = views[(views.index(self.view) + step) % len(views)]
            if shown == "final":  # round the cycle: the first light next
                self.lights.select(parse_light_view(views[1])[0])
            self.show_light_view(shown)
            return
        own = [k for k, v in enumerate(views) if (parse_light_view(v) or (None,))[0]
               == self.lights.selected]
        k = own[0] if own else 1
        self.show_light_view(views[k if step > 0 else (k - 1 if k > 1 else -1)])

    def show_light_view(self, name: str):
        """Show `name` ("final" or a light's debug view, light_view_name); the light it shows
        becomes the selected one, as with the b key (the panel's "light view" list left the
        light controls on another light than the one shown), and the status line says so."""
        self.set_view(name)
        parsed = parse_light_view(self.view)
        if parsed is not None and parsed[0] < len(self.lights):
            self.lights.select(parsed[0])
            if parsed[1] in self.light_channels(parsed[0]):
                self._say(f"selected {self.lights.describe()}: its {parsed[1]}")
        elif self.view == "final":
            self._say(f"view: final (b: {self.lights.describe()}, selected)")

    def light_can(self, what: str) -> bool:
        """Whether the selected light has what a light control changes ("aim": a direction,
        "move": a position, "cone": a spot's cone, "intensity"); if not, the status line says
        so and which controls it has, and it says when the light is off. A point light's
        arrows, a sun's PgUp and either one's [ ] did nothing without a word, and so did every
        key for a light that is off (cornell_lamp's added spot, selected and off): keys that
        seemed broken."""
        c = self.light_ctl
        light = light_label(c.home, self.lights.selected)
        if {"aim": c.has_direction, "move": c.has_position, "cone": c.is_spot}.get(what, True):
            if not self.lights.enabled[self.lights.selected]:  # the change shows nowhere yet
                self._say(f"light {light} is off (o switches it on): the change is kept")
            return True
        if what == "aim":
            why = "shines every way: nothing to aim (Shift-arrows, PgUp/PgDn, Alt-drag move it)"
        elif what == "move":
            why = ("lights from a direction, from no place: nothing to move (the arrows and "
                   "Ctrl-drag aim it)")
        else:
            why = "has no cone: [ ] and Ctrl-wheel set a spot light's"
        self._say(f"light {light} {why}")
        return False

    def _aim_capture(self, lights, indices, parsed):
        """Have the frame copy out the shown light's RSM and shadow map (light_views.py)."""
        if parsed is None or parsed[0] not in indices:
            if self._capture is not None:
                self._capture.aim(None, ())
            return
        if self._capture is None or self._capture.renderer is not self.renderer:
            self._capture = LightCapture(self.renderer)
        at = indices.index(parsed[0])
        self._capture.aim(lights[at], [c for c in CHANNELS
                                       if c in light_channels(self.renderer, lights, at)])
