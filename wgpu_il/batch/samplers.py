"""Camera and light samplers of a batch spec, and the explicit entries' checks.

Each sampler draws from the numpy generator it is handed (spec.py seeds it from (seed, scene
index, stream, entry, sample) alone) and returns a plain JSON dict, the same form as an explicit
entry, so the manifest records exactly what was rendered and a worker rebuilds the camera or
light from it (`make_camera`, `make_light`):

  orbit  camera on a sphere around the centre of the scene's bounds, looking at the centre
  spot   spot light at a uniform point inside the (shrunk) bounds, aimed at another uniform point
  point  point light at a uniform point inside the (shrunk) bounds
  sun    directional light from an elevation/azimuth range
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.numeric import check_light as check_light_values
from ..errors import SceneError
from ..lights.kinds import PLUGIN_GROUP, light_spec, light_specs
from ..lights.specs import LightSpecError, is_finite_number
from ..scene import Camera

#: generator streams, so cameras and lights of the same index draw different numbers
CAMERA_STREAM, LIGHT_STREAM = 1, 2


class SamplerError(ValueError):
    """A sampler or explicit entry is malformed (spec.py prefixes where it is)."""


def _range(entry: dict, key: str, default, low=-math.inf, high=math.inf) -> tuple[float, float]:
    """A number or a [lo, hi] pair, within [low, high]."""
    v = entry.get(key, default)
    pair = v if isinstance(v, list) else [v, v]
    if len(pair) != 2 or not all(map(is_finite_number, pair)):
        raise SamplerError(f"{key!r} must be a number or a [low, high] pair, got {v!r}")
    a, b = float(pair[0]), float(pair[1])
    if not (low <= a <= b <= high):
        raise SamplerError(f"{key!r} = {v!r} must satisfy {low:g} ≤ low ≤ high ≤ {high:g}")
    if not math.isfinite(b - a):  # each draw would be infinite: sin(inf) was an internal error
        raise SamplerError(f"{key!r} = {v!r} is a range wider than a float holds")
    return a, b


def _uniform(rng, pair) -> float:
    a, b = pair
    # always draw, so that a fixed value does not shift the draws that follow
    return float(a + (b - a) * rng.random())


def _vec(entry, key, default=None) -> list[float]:
    v = entry.get(key, default)
    if not isinstance(v, list) or len(v) != 3 or not all(map(is_finite_number, v)):
        raise SamplerError(f"{key!r} must be a list of 3 numbers, got {v!r}")
    return [float(x) for x in v]


def _only(entry: dict, keys: tuple, what: str):
    unknown = sorted(set(entry) - set(keys))
    if unknown:
        raise SamplerError(f"unknown key(s) {unknown} for {what}; known: {list(keys)}")


def _count(entry) -> int:
    n = entry.get("count", 1)
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 100_000:
        raise SamplerError(f"'count' must be an integer in 1..100000, got {n!r}")
    return n


def _points(lo, hi, margin, rng) -> np.ndarray:
    extent = hi - lo
    a, b = lo + margin * extent, hi - margin * extent
    return a + (b - a) * rng.random(3)


@dataclass(frozen=True)
class Sampler:
    count: int

    def draw(self, rng, bounds) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class OrbitCameras(Sampler):
    distance: tuple  # in units of the bounds' half diagonal, from the bounds' centre
    azimuth_deg: tuple  # around +Y; 0 looks from +Z towards −Z
    elevation_deg: tuple  # above the centre's horizontal plane
    yfov_deg: tuple
    KEYS = ("sampler", "count", "distance", "azimuth_deg", "elevation_deg", "yfov_deg")

    @classmethod
    def from_spec(cls, e):
        _only(e, cls.KEYS, "the orbit sampler")
        return cls(_count(e), _range(e, "distance", [1.6, 2.2], 1e-3), _range(e, "azimuth_deg", [0, 360]),
                   _range(e, "elevation_deg", [10, 40], -89, 89), _range(e, "yfov_deg", 45, 1, 170))

    def draw(self, rng, bounds) -> dict:
        lo, hi = bounds
        centre = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
        d = _uniform(rng, self.distance) * radius
        az = math.radians(_uniform(rng, self.azimuth_deg))
        el = math.radians(_uniform(rng, self.elevation_deg))
        yfov = _uniform(rng, self.yfov_deg)
        offset = d * np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        return {"eye": (centre + offset).tolist(), "target": centre.tolist(), "yfov_deg": yfov}


@dataclass(frozen=True)
class SpotLights(Sampler):
    intensity: tuple  # candela
    outer_deg: tuple
    inner_fraction: float  # inner cone angle = fraction × outer
    margin: float  # fraction of the bounds' extent kept free at each side for the position
    KEYS = ("sampler", "count", "intensity", "outer_deg", "inner_fraction", "margin")

    @classmethod
    def from_spec(cls, e):
        _only(e, cls.KEYS, "the spot sampler")
        fraction = _range(e, "inner_fraction", 0.7, 0, 0.99)[0]
        margin = _range(e, "margin", 0.1, 0, 0.45)[0]
        return cls(_count(e), _range(e, "intensity", [20, 60], 0), _range(e, "outer_deg", [35, 55], 1, 85),
                   fraction, margin)

    def draw(self, rng, bounds) -> dict:
        lo, hi = bounds
        position = _points(lo, hi, self.margin, rng)
        target = _points(lo, hi, 0.0, rng)
        while np.linalg.norm(target - position) < 1e-3 * np.linalg.norm(hi - lo):
            target = _points(lo, hi, 0.0, rng)  # the same point: aim elsewhere (never in practice)
        outer = _uniform(rng, self.outer_deg)
        return {"type": "spot", "position": position.tolist(), "target": target.tolist(),
                "intensity": _uniform(rng, self.intensity), "outer_deg": outer,
                "inner_deg": self.inner_fraction * outer}


@dataclass(frozen=True)
class PointLights(Sampler):
    intensity: tuple  # candela
    margin: float  # fraction of the bounds' extent kept free at each side for the position
    range: tuple | None  # glTF's range in metres, or None: no cutoff
    KEYS = ("sampler", "count", "intensity", "margin", "range")

    @classmethod
    def from_spec(cls, e):
        _only(e, cls.KEYS, "the point sampler")
        reach = _range(e, "range", None, 1e-6) if e.get("range") is not None else None
        return cls(_count(e), _range(e, "intensity", [20, 60], 0),
                   _range(e, "margin", 0.1, 0, 0.45)[0], reach)

    def draw(self, rng, bounds) -> dict:
        lo, hi = bounds
        light = {"type": "point", "position": _points(lo, hi, self.margin, rng).tolist(),
                 "intensity": _uniform(rng, self.intensity)}
        if self.range is not None:
            light["range"] = _uniform(rng, self.range)
        return light


@dataclass(frozen=True)
class SunLights(Sampler):
    lux: tuple
    elevation_deg: tuple  # of the sun above the horizon
    azimuth_deg: tuple
    KEYS = ("sampler", "count", "lux", "elevation_deg", "azimuth_deg")

    @classmethod
    def from_spec(cls, e):
        _only(e, cls.KEYS, "the sun sampler")
        return cls(_count(e), _range(e, "lux", [2, 6], 0), _range(e, "elevation_deg", [25, 75], 1, 90),
                   _range(e, "azimuth_deg", [0, 360]))

    def draw(self, rng, bounds) -> dict:
        lux = _uniform(rng, self.lux)
        el = math.radians(_uniform(rng, self.elevation_deg))
        az = math.radians(_uniform(rng, self.azimuth_deg))
        towards_sun = [math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)]
        return {"type": "directional", "direction": [-c for c in towards_sun], "lux": lux}


CAMERA_SAMPLERS = {"orbit": OrbitCameras}
LIGHT_SAMPLERS = {"spot": SpotLights, "point": PointLights, "sun": SunLights}

CAMERA_KEYS = ("eye", "target", "yfov_deg")


def check_camera(entry: dict) -> dict:
    """An explicit camera {"eye": [..], "target": [..], "yfov_deg": 45}, normalised and checked."""
    _only(entry, CAMERA_KEYS, "a camera (or give \"sampler\": \"orbit\")")
    camera = {"eye": _vec(entry, "eye"), "target": _vec(entry, "target"),
              "yfov_deg": _range(entry, "yfov_deg", 45.0, 1, 170)[0]}
    try:
        make_camera(camera)
    except SceneError as e:
        raise SamplerError(str(e)) from None
    return camera


def check_light(entry: dict) -> dict:
    """An explicit light {"type": TYPE, ...}: any registered kind's mapping form
    (lights/specs.py: spot {"position", "target", "intensity" (cd), "outer_deg", "inner_deg",
    "range", "color"}, point {"position", "intensity" (cd), "range", "color"}, directional
    {"direction", "lux", "color"}), normalised and checked."""
    spec = light_spec(entry.get("type", "")) if isinstance(entry.get("type"), str) else None
    if spec is None:
        types = ", ".join(repr(s.type) for s in light_specs())
        raise SamplerError(f"a light needs \"type\": one of {types} (or \"sampler\": "
                           f"{'/'.join(repr(name) for name in LIGHT_SAMPLERS)}), got type "
                           f"{entry.get('type')!r}")
    try:
        light = spec.normalise(entry)
        # and what a frame checks of it (colour × intensity within float32's range, a
        # position within ±1e9): a batch refused such a light only in each job it lit
        check_light_values(spec.make(light))
    except (LightSpecError, SceneError) as e:
        raise SamplerError(str(e)) from None
    return light


def make_camera(c: dict, scene=None) -> Camera | None:
    """The Camera of a job's camera dict; None for {"scene": true} (the scene's first camera);
    with an "index", that one of `scene.cameras` (checked against the spec when it was
    expanded, and the scene file's digest since: spec.scene_digest)."""
    if c.get("scene"):
        return scene.cameras[c["index"]] if "index" in c else None
    return Camera.look_at(c["eye"], c["target"], yfov_degrees=c["yfov_deg"])


def make_light(light: dict, scene=None):
    """The scene light of a job's light dict (its kind's LightSpec.make); None for the scene's
    own; for a group {"group": [...]}, the list of its lights, a {"scene": true} member standing
    for `scene`'s own lights."""
    if light.get("scene"):
        return None
    if "group" in light:
        lights = []
        for member in light["group"]:
            lights += list(scene.lights) if member.get("scene") else [make_light(member)]
        return lights
    spec = light_spec(light["type"])
    if spec is None:  # registered in the batch's process by hand, not installed as a plugin
        raise SceneError(f"light type {light['type']!r} is not registered in this worker "
                         f"process: install its kind as a {PLUGIN_GROUP!r} entry point (a "
                         "worker process or Ray actor loads only those), or render with "
                         "workers=1")
    return spec.make(light)
