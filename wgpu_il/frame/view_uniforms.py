"""The frame's views as packed uniform slots (gpu/uniforms.py): the camera's CameraUniforms and
every light view's uniforms (its kind's struct, lights/kinds.py), packed again only when their inputs
change. Out of renderer.py, which adds them to the frame's uniforms first (Renderer.begin_frame).

Why cached: packing the camera with its 4×4 inverse costs ~0.05 ms of Python, a spot light's
projection with its look-at matrix and the pack ~0.1 ms a light
(benchmarks/results/frameloop-profile-lavapipe.md); most frames of a sequence repeat both."""

from __future__ import annotations

from bisect import bisect_left
from itertools import chain, compress
from operator import is_, is_not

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


#: values value_key takes by their repr: those that may change in place (lists, dicts) and
#: tuples, which may hold such values (a position as a tuple of 0-d arrays)
_BY_REPR = (list, dict, tuple)


def by_repr(cls) -> bool:
    """A value of type `cls` is keyed by its repr (value_key), not by itself: a list, dict or
    tuple, or any value without a hash (a set, a user's @dataclass): kept as themselves, they
    made the key unhashable, and `light.tags = {"hero"}` ended the frame in "unhashable type:
    'set'" (the packed views' dict); and an edit in place was not seen."""
    return issubclass(cls, _BY_REPR) or cls.__hash__ is None


#: the values value_key keeps as they are, found by their type first (most of a light's):
#: 1.79 -> 1.25 ms of 1,000 lights' keys where every value met the by_repr tests (lavapipe host)
_KEPT = frozenset({float, int, str, bool, type(None)})


def value_key(obj) -> tuple:
    """A comparable, hashable key of a camera's or light's values (numpy arrays by their bytes,
    the by_repr values by their repr; a list comprehension: 3.5 -> 2.5 µs a light on lavapipe,
    twice a frame)."""
    return (type(obj), *[v if type(v) in _KEPT else v.tobytes() if isinstance(v, np.ndarray)
                         else repr(v) if isinstance(v, _BY_REPR) or type(v).__hash__ is None
                         else v for v in vars(obj).values()])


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
        #: what the last frame's lights held, to find the lights that changed without a key
        #: each (_Held): from the second frame of the same light objects on; None before, and
        #: where a light's arrays have no bytes to join (then every frame builds its keys)
        self._held: _Held | None = None
        #: each of the last frame's lights' first view in its views (and the end), and its
        #: [(projection, packed, power)] (_follow puts a changed light's views in their place)
        self._starts: list = [0]
        self._packs: list = []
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
        held = self._held
        if held is not None:
            seen = held.changed(lights, kinds, sizes)
            if seen is not None:  # the same lights: those `seen` flags may differ (_Held)
                views = self._follow(held, seen, lights, kinds, sizes, bounds, rsm_size,
                                     shadow_map_size, near)
                if views is not None:
                    return views
        last_keys, last_views, last_lights = self._last
        same_lights = len(lights) == len(last_lights) and all(map(is_, lights, last_lights))
        keys = [(kind.key, value_key(light), sizes) for light, kind in zip(lights, kinds)]
        if keys == last_keys and same_lights:
            # every light as the last frame had it (values, kinds, sizes, and the same light
            # objects, which the views hold): its views again, not a look-up and a list of
            # views per light (~4 ms of every frame of 1,000 lights on lavapipe,
            # benchmarks/many_lights.py). The list is the caller's to read, not to change.
            self._held = _Held.of(lights, kinds, sizes)  # what the keys were just made from
            return last_views
        self._held = None
        cache, self._lights = self._lights, {}
        views, starts, packs = [], [], []
        for light, kind, key in zip(lights, kinds, keys):
            packed = cache.get(key) or self._lights.get(key)
            if packed is None:
                packed = self._pack(light, kind, bounds, rsm_size, shadow_map_size, near)
            self._lights[key] = packed
            starts.append(len(views))
            packs.append(packed)
            views += [(light, kind, *view) for view in packed]
        starts.append(len(views))
        self._last = (keys, views, tuple(lights))
        self._starts, self._packs = starts, packs
        if same_lights:
            # the same light objects as the last frame's, some of their values changed (a light
            # moving): what they hold is kept from this second frame of theirs on, so the next
            # frame finds the lights that changed without a key a light (_follow). A frame of
            # other light objects every frame (a list of new lights each frame) keeps nothing
            self._held = _Held.of(lights, kinds, sizes)
        return views

    @staticmethod
    def _pack(light, kind, bounds, rsm_size: int, shadow_map_size: int, near) -> list:
        """A light's [(projection, packed uniforms, view power)] per view, for values no frame
        of this renderer has rendered: checked first as the loader checks them (the Python API
        may edit a light between frames: `L.intensity = nan` gave a NaN frame), here where a
        still light costs nothing."""
        check_light(light)  # the shared checks, then the kind's (kind.check)
        return [(projection, kind.pack(light, projection, rsm_size, shadow_map_size).tobytes(),
                 kind.view_power(light, projection))
                for projection in kind.projections(light, bounds, rsm_size, near)]

    def _follow(self, held, seen, lights, kinds, sizes, bounds, rsm_size, shadow_map_size,
                near) -> list | None:
        """The views of a frame of the last frame's lights (by identity, in order, of the same
        kinds, at the same sizes), of which only the lights `seen` flags (_Held.changed) may
        hold other values: their keys alone are made, and a light whose key changed is packed
        (or found) and its views put in a copy of the last frame's list, the other views
        there as they were (the same tuples: ViewContexts.follows and add_all find the changed
        ones by identity). None where more than half the lights are flagged (their keys are
        then about what every light's costs), or a changed light has another number of views:
        the caller makes them all. Why: a frame of 1,000 lights with one moving made every
        light's value_key and views anew, ~6.5 ms of its ~16 on lavapipe
        (benchmarks/results/many-lights-lavapipe-2026-12-18d.md). Nothing is kept until every
        changed light is packed: one refused (check_light) is flagged and refused again."""
        flagged, state = seen
        keys, views, _ = self._last
        if len(flagged) > len(lights) // 2:
            return None
        starts, found, patches = self._starts, self._lights, []
        for i in flagged:
            light, kind = lights[i], kinds[i]
            key = (kind.key, value_key(light), sizes)
            if key == keys[i]:
                continue  # rebound to equal values (or edited back): its views as they were
            packed = found.get(key)
            if packed is None:
                packed = self._pack(light, kind, bounds, rsm_size, shadow_map_size, near)
            if len(packed) != starts[i + 1] - starts[i]:
                return None
            patches.append((i, key, packed))
        if not held.follow(state):  # (a value rebound to an array of another size ...)
            self._held = _Held.of(lights, kinds, sizes)
        if not patches:
            return views  # every key as the last frame's: the same list
        last, (slotted, slots) = views, self._packed
        views, keys, packs = views[:], keys[:], self._packs[:]
        slots = list(slots) if slotted is last else None  # (light_slots' of the last views)
        for i, key, packed in patches:
            light, kind = lights[i], kinds[i]
            keys[i], packs[i] = key, packed
            found[key] = packed
            views[starts[i]:starts[i + 1]] = [(light, kind, *view) for view in packed]
            if slots is not None:
                slots[starts[i]:starts[i + 1]] = [view[1] for view in packed]
        if slots is not None:  # (its tuple patched: a walk over every view's cost ~0.08 ms)
            self._packed = (views, tuple(slots))
        if len(found) > 2 * len(keys) + 16:  # the old keys of lights moving: the frame's alone
            self._lights = dict(zip(keys, packs))
        self._last = (keys, views, self._last[2])
        self._packs = packs
        return views

    def light_slots(self, views) -> tuple:
        """The packed uniforms of `views` (light_views' list), in order: the same tuple again
        for the same list, which FrameUniforms.add_all then adds as one block."""
        if views is not self._packed[0]:
            self._packed = (views, tuple(view[3] for view in views))
        return self._packed[1]



def _code(cls) -> int:
    """How _Held compares a value of type `cls` as value_key does: 1 an array (its bytes), 2 by
    its repr (by_repr), 0 by identity (numbers, strings: immutable)."""
    return 1 if issubclass(cls, np.ndarray) else 2 if by_repr(cls) else 0


def _bytes_of(array) -> int:
    """The bytes an array adds to a bytes join (where the join takes it: C-contiguous; its
    nbytes: ~0.09 ms of 1,000 lights' arrays where memoryview's took ~0.58)."""
    return array.nbytes


class _Held:
    """What a frame's lights held (kinds, sizes, the light objects and their types, and every
    value of theirs by identity, their arrays' bytes joined, the repr of their by_repr values),
    with which light each value, array and list is of, so that a frame of the same lights
    finds the lights whose values may have changed without a value_key of each (`changed`):
    for every other light an equal value_key is implied (a value of the same identity; an
    array of the same bytes, a by_repr value of the same repr, as value_key compares them), and the
    flagged ones' keys decide. Why: value_key's comprehension cost ~3 ms of every frame of
    1,000 lights on lavapipe (benchmarks/results/many-lights-lavapipe-2026-12-18b.md); a list
    of their values and one bytes join ~0.75 ms. A light added, removed, reordered or of
    another kind, a value added to or taken from a light, an array made non-contiguous: None,
    and light_views builds every key as before."""

    __slots__ = ("lights", "kinds", "sizes", "types", "counts", "values", "firsts", "arrays",
                 "at", "raw", "ends", "array_light", "others", "other_at", "other_light", "texts")

    @staticmethod
    def values_of(lights) -> tuple[list, list]:
        """How many values each light has, and all their values in order, in C (map and
        chain: ~0.44 ms of 1,000 lights on lavapipe where a loop in Python that put a marker
        between lights took ~0.51). The counts keep a value from leaving one light for the
        next unseen (one light's fewer, the next's more), and say where each light's begin."""
        dicts = list(map(vars, lights))
        return list(map(len, dicts)), list(chain.from_iterable(map(dict.values, dicts)))

    @classmethod
    def of(cls, lights, kinds, sizes) -> _Held | None:
        """What `lights` hold now; None when their arrays' bytes cannot be joined (an array
        that is not C-contiguous: value_key's tobytes alone reads it) or a light has no vars."""
        held = cls()
        try:
            held.counts, values = cls.values_of(lights)
            held.values = values
            # which values are arrays (1), by_repr values (2), by their types' codes, in C:
            # ~0.6 ms of 1,000 lights on lavapipe where two walks with isinstance took ~1.7
            types = list(map(type, values))
            code = {t: _code(t) for t in set(types)}
            codes = np.fromiter(map(code.__getitem__, types), np.int8, len(types))
            held.at = np.flatnonzero(codes == 1).tolist()
            held.arrays = list(map(values.__getitem__, held.at))
            held.raw = b"".join(held.arrays)
        except (TypeError, ValueError, BufferError):
            return None
        held.firsts = np.cumsum([0, *held.counts[:-1]])  # where each light's values begin
        held.ends = np.cumsum(list(map(_bytes_of, held.arrays)), dtype=np.int64)
        held.array_light = held.light_at(held.at)
        held.other_at = np.flatnonzero(codes == 2).tolist()
        held.others = list(map(values.__getitem__, held.other_at))
        held.other_light = held.light_at(held.other_at)
        held.texts = [repr(v) for v in held.others]
        held.lights, held.kinds, held.sizes = tuple(lights), tuple(kinds), sizes
        held.types = list(map(type, lights))
        return held

    def light_at(self, positions) -> list:
        """The light (its index) of each of `positions` in `values`."""
        return (np.searchsorted(self.firsts, positions, side="right") - 1).tolist()

    def unchanged(self, lights, kinds, sizes) -> bool:
        """`lights` (of `kinds`, at `sizes`) hold what they held, by the rules above."""
        seen = self.changed(lights, kinds, sizes)
        return seen is not None and not seen[0]

    def changed(self, lights, kinds, sizes) -> tuple | None:
        """None unless `lights` are these lights, in order, of these kinds and types at these
        sizes, each with as many values (and where most of them rebound a value); else (the
        lights, by index and in order, that may hold values other than they held, and what
        `follow` keeps of them). A light not flagged has every value it had (by identity) and
        the same bytes in its arrays, the same repr of its by_repr values."""
        if lights is not self.lights and (len(lights) != len(self.lights) or not all(
                map(is_, lights, self.lights))):
            return None
        if (kinds is not self.kinds and (len(kinds) != len(self.kinds)
                                         or not all(map(is_, kinds, self.kinds)))) \
                or sizes != self.sizes or list(map(type, lights)) != self.types:
            return None
        try:
            counts, values = self.values_of(lights)
        except TypeError:  # a light without vars, or not a dict of them
            return None
        if counts != self.counts:  # (a value added to a light, or taken from it)
            return None
        old = self.values
        flagged, rebound = set(), []
        if not all(map(is_, values, old)):  # some value rebound: whose, by where it is
            rebound = list(compress(range(len(values)), map(is_not, values, old)))
            flagged.update(self.light_at(rebound))
            if len(flagged) > len(lights) // 2:
                return None  # (most lights: their keys decide, as _follow would say)
        try:  # the same arrays (by identity): an edit in place changes their bytes
            raw = b"".join(self.arrays)
        except (TypeError, ValueError, BufferError):  # one made non-contiguous in place
            return None
        if raw != self.raw:
            if len(raw) != len(self.raw):
                return None
            bytes_at = np.flatnonzero(np.frombuffer(raw, np.uint8)
                                      != np.frombuffer(self.raw, np.uint8))
            arrays = np.unique(np.searchsorted(self.ends, bytes_at, side="right"))
            flagged.update(self.array_light[k] for k in arrays.tolist())
        texts = [repr(v) for v in self.others]
        if texts != self.texts:
            flagged.update(self.other_light[k] for k, (a, b) in enumerate(zip(texts, self.texts))
                           if a != b)
        return sorted(flagged), (values, rebound, raw, texts)

    def follow(self, state) -> bool:
        """Hold what `changed` saw (`state`) from now on: the values, arrays' bytes and reprs
        of this frame. False where a value rebound was or is an array or a by_repr value whose
        place this cannot take (another size of bytes, a list become an array ...): made anew."""
        values, rebound, raw, texts = state
        old = self.values
        for i in rebound:  # (the arrays', lists' and dicts' own lists hold the objects)
            new, was = values[i], old[i]
            code = _code(type(was))
            if code == 0 and _code(type(new)) == 0:
                continue  # a number, a string ...: only `values` holds it
            if code == 1 and type(new) is type(was):
                k = bisect_left(self.at, i)  # (in order: where i is)
                try:
                    fits = _bytes_of(new) == self.ends[k] - (self.ends[k - 1] if k else 0)
                except (TypeError, ValueError, BufferError):
                    return False
                if not fits:
                    return False
                self.arrays[k] = new
            elif code == 2 and type(new) is type(was):  # (a list, dict, tuple, set ...)
                k = bisect_left(self.other_at, i)
                self.others[k], texts[k] = new, repr(new)
            else:
                return False
        if rebound and any(isinstance(values[i], np.ndarray) for i in rebound):
            try:
                raw = b"".join(self.arrays)
            except (TypeError, ValueError, BufferError):
                return False
        self.values, self.raw, self.texts = values, raw, texts
        return True
