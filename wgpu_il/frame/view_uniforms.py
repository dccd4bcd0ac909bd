"""The frame's views as packed uniform slots (gpu/uniforms.py): the camera's CameraUniforms and
every light view's uniforms (its kind's struct, lights/kinds.py), packed again only when their inputs
change. Out of renderer.py, which adds them to the frame's uniforms first (Renderer.begin_frame).

Why cached: packing the camera with its 4×4 inverse costs ~0.05 ms of Python, a spot light's
projection with its look-at matrix and the pack ~0.1 ms a light
(benchmarks/results/frameloop-profile-lavapipe.md); most frames of a sequence repeat both."""

from __future__ import annotations

from operator import is_

import numpy as np

from ..core.messages import warn
from ..core.numeric import check_camera, check_light
from ..core.projection import camera_clip_from_world, camera_ray_basis
from ..errors import WgpuIlWarning
from ..gpu.layouts import CAMERA
from .result import camera_stats

#: how far a camera's `aspect` may be from the image's before it is said (1 %, as the CLI)
ASPECT_TOLERANCE = 0.01


class CameraAspectWarning(WgpuIlWarning):
    """A camera's `aspect` frames otherwise than the image (the image keeps its own aspect and
    the camera's vertical field of view). The CLI says it with its options instead."""


def aspect_mismatch(aspect, width, height) -> tuple[str, int] | None:
    """None when a camera's `aspect` is unset or frames a `width`×`height` image as it is
    (within ASPECT_TOLERANCE); else whether the image shows "more" or "less" at the sides than
    the camera frames, and the width that frames it as the camera does at this height."""
    if aspect is None or not width or not height:
        return None
    image = width / height
    if abs(image / aspect - 1) <= ASPECT_TOLERANCE:
        return None
    return ("more" if image > aspect else "less"), max(1, round(height * aspect))


def value_key(obj) -> tuple:
    """A comparable key of a camera's or light's values (numpy arrays by their bytes; a list
    comprehension: 3.5 -> 2.5 µs a light on lavapipe, twice a frame)."""
    return (type(obj), *[v.tobytes() if isinstance(v, np.ndarray)
                         else repr(v) if isinstance(v, (list, dict)) else v
                         for v in vars(obj).values()])


class ViewUniforms:
    """The last frame's packed camera and light views (one per renderer)."""

    def __init__(self):
        self._camera = None  # (camera and image size, its packed uniforms, clip_from_world)
        #: (light's kind and values, scene bounds, RSM and shadow map sizes) → [(projection,
        #: packed uniforms, view power)] per view, for the lights of the last frame
        self._lights: dict = {}
        #: (the keys of the last frame's lights in order, its views, its lights): a frame of
        #: the same lights with the same values gets the same list again (light_views)
        self._last: tuple = ((), [], ())
        #: what the last frame's lights held, to see at once that none changed (_Held): from
        #: the second frame of the same values on; None before, and where a light's arrays
        #: have no bytes to join (then every frame builds its keys)
        self._held: _Held | None = None
        self._packed: tuple = ((), ())  # (views, their packed uniforms): light_slots
        self._aspects_said: set = set()  # (camera aspect, width, height) warned of
        self._camera_stats: dict | None = None  # the last frame's (camera_stats)

    def camera(self, camera, width: int, height: int) -> bytes:
        """The camera's packed CameraUniforms for a `width`×`height` image."""
        key = (value_key(camera), width, height)
        if self._camera is None or self._camera[0] != key:
            check_camera(camera)  # new values (an edited camera too): before they are packed
            self._say_aspect(camera.aspect, width, height)
            clip = camera_clip_from_world(camera, width / height)
            raw = CAMERA.pack(
                clip_from_world=clip, world_from_clip=np.linalg.inv(clip),
                eye=[*camera.position, 1.0], viewport=[width, height, 1 / width, 1 / height],
                **camera_ray_basis(camera, width / height)).tobytes()
            self._camera = (key, raw, clip)
        return self._camera[1]

    def _say_aspect(self, aspect, width: int, height: int) -> None:
        """Camera.aspect is not what the image is framed by (as glTF viewers draw a camera into
        their viewport, the image keeps its size and the vertical field of view): an aspect
        given that differs was ignored without a word. Said once per aspect and image size."""
        mismatch = aspect_mismatch(aspect, width, height)
        if mismatch is None or (aspect, width, height) in self._aspects_said:
            return
        self._aspects_said.add((aspect, width, height))
        side, framing_width = mismatch
        warn(f"the camera's aspect {aspect:.4g} is not the image's {width}×{height} "
             f"({width / height:.4g}): the image keeps the camera's vertical field of "
             f"view and shows {side} at the sides than the camera frames; a "
             f"{framing_width}×{height} image frames it as the camera does "
             "(Renderer.resize; in a batch spec, its width and height)",
             CameraAspectWarning)

    def camera_stats(self, scene, camera) -> dict:
        """frame.result.camera_stats of the frame, the last frame's dict again while it is equal:
        every light view's context holds it, and a new one every frame was set anew in each of
        the kept contexts of frame/plan.py ViewContexts (1,500 a frame of 1,000 lights). Read,
        never changed: Frame.stats copies it."""
        stats = camera_stats(scene, camera)
        if stats == self._camera_stats:
            return self._camera_stats
        self._camera_stats = stats
        return stats

    @property
    def clip_from_world(self):
        """The clip_from_world of the camera last packed."""
        return self._camera[2]

    def light_views(self, lights, kinds, bounds, rsm_size: int, shadow_map_size: int,
                    near=None, geometry_version=None) -> list:
        """Every light's views, (light, kind, projection, packed uniforms, the power it sends
        into the view: LightKind.view_power, the trace budget's share): one for a spot or
        directional light, six for a point light. `near`: the scene's lights.near_plane.NearGeometry
        (the perspective views' near planes), whose triangles are those of `geometry_version`,
        which `bounds` are the bounds of too when it is given (GpuScene: its bounds change
        with its version, so they are keyed by it, not by their bytes)."""
        box = geometry_version if geometry_version is not None else np.asarray(bounds).tobytes()
        sizes = (box, rsm_size, shadow_map_size, geometry_version)
        last_keys, last_views, last_lights = self._last
        held = self._held
        if held is not None and held.unchanged(lights, kinds, sizes):
            return last_views  # as below, without a key a light (_Held says why)
        keys = [(kind.key, value_key(light), sizes) for light, kind in zip(lights, kinds)]
        if keys == last_keys and all(a is b for a, b in zip(lights, last_lights)):
            # every light as the last frame had it (values, kinds, sizes, and the same light
            # objects, which the views hold): its views again, not a look-up and a list of
            # views per light (~4 ms of every frame of 1,000 lights on lavapipe,
            # benchmarks/many_lights.py). The list is the caller's to read, not to change.
            # What they hold is kept from this second frame of the same values on (what the
            # keys were just made from): a frame whose lights change every frame makes none
            self._held = _Held.of(lights, kinds, sizes)
            return last_views
        self._held = None
        cache, self._lights = self._lights, {}
        views = []
        for light, kind, key in zip(lights, kinds, keys):
            packed = cache.get(key) or self._lights.get(key)
            if packed is None:
                # values no frame of this renderer has rendered: checked as the loader checks
                # them (the Python API may edit a light between frames: `L.intensity = nan`
                # gave a NaN frame), here where a still light costs nothing
                check_light(light)  # the shared checks, then the kind's (kind.check)
                packed = [(projection, kind.pack(light, projection, rsm_size,
                                                 shadow_map_size).tobytes(),
                           kind.view_power(light, projection))
                          for projection in kind.projections(light, bounds, rsm_size, near)]
            self._lights[key] = packed
            views += [(light, kind, *view) for view in packed]
        self._last = (keys, views, tuple(lights))
        return views

    def light_slots(self, views) -> tuple:
        """The packed uniforms of `views` (light_views' list), in order: the same tuple again
        for the same list, which FrameUniforms.add_all then adds as one block."""
        if views is not self._packed[0]:
            self._packed = (views, tuple(view[3] for view in views))
        return self._packed[1]


#: between one light's values and the next's in _Held.values: no light's value is this object
_NEXT = object()


class _Held:
    """What a frame's lights held (kinds, sizes, the light objects and their types, and every
    value of theirs by identity, their arrays' bytes joined, the repr of their lists and dicts),
    so that a frame of the same lights sees that none changed without a value_key of each: an
    equal value_key of every light is implied (a value of the same identity; an array,
    list or dict of the same bytes or repr, as value_key compares them). Why: value_key's
    comprehension cost ~3 ms of every frame of 1,000 lights on lavapipe
    (benchmarks/results/many-lights-lavapipe-2026-12-18b.md); a list of their values and one
    bytes join ~0.75 ms. Anything else (a value rebound, even to an equal one, an array edited
    in place, a light added, removed, reordered or of another kind) misses, and light_views
    builds the keys as before, which decide."""

    __slots__ = ("lights", "kinds", "sizes", "types", "values", "arrays", "raw", "others",
                 "texts")

    @staticmethod
    def values_of(lights) -> list:
        out = []
        add, extend = out.append, out.extend
        for light in lights:
            add(_NEXT)  # where each light's values begin: none shifts into the next's
            extend(vars(light).values())
        return out

    @classmethod
    def of(cls, lights, kinds, sizes) -> _Held | None:
        """What `lights` hold now; None when their arrays' bytes cannot be joined (an array
        that is not C-contiguous: value_key's tobytes alone reads it) or a light has no vars."""
        held = cls()
        try:
            held.values = cls.values_of(lights)
            held.arrays = [v for v in held.values if isinstance(v, np.ndarray)]
            held.raw = b"".join(held.arrays)
        except (TypeError, ValueError, BufferError):
            return None
        held.others = [v for v in held.values if isinstance(v, (list, dict))]
        held.texts = [repr(v) for v in held.others]
        held.lights, held.kinds, held.sizes = tuple(lights), tuple(kinds), sizes
        held.types = list(map(type, lights))
        return held

    def unchanged(self, lights, kinds, sizes) -> bool:
        """`lights` (of `kinds`, at `sizes`) hold what they held, by the rules above."""
        if lights is not self.lights and (len(lights) != len(self.lights) or not all(
                map(is_, lights, self.lights))):
            return False
        if (kinds is not self.kinds and (len(kinds) != len(self.kinds)
                                         or not all(map(is_, kinds, self.kinds)))) \
                or sizes != self.sizes or list(map(type, lights)) != self.types:
            return False
        try:
            values = self.values_of(lights)
        except TypeError:
            return False
        if len(values) != len(self.values) or not all(map(is_, values, self.values)):
            return False
        try:  # the same arrays (by the identity above): an edit in place changes their bytes
            if b"".join(self.arrays) != self.raw:
                return False
        except (TypeError, ValueError, BufferError):  # one made non-contiguous in place
            return False
        return [repr(v) for v in self.others] == self.texts
