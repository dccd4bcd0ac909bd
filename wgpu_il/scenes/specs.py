"""The command line's camera and light specs (`--camera`, `--light`)."""

from __future__ import annotations

import math

from ..errors import SceneError, SettingsError
from ..scene import Camera, DirectionalLight, PointLight, SpotLight

CAMERA_SPEC = "EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]"
SPOT_SPEC = "spot:PX,PY,PZ:TX,TY,TZ:CANDELA[:OUTER_DEG[:INNER_DEG[:RANGE]]]"
POINT_SPEC = "point:PX,PY,PZ:CANDELA[:RANGE]"
DIRECTIONAL_SPEC = "directional:DX,DY,DZ:LUX"
#: every --light form, for help and error texts
LIGHT_SPECS = (SPOT_SPEC, POINT_SPEC, DIRECTIONAL_SPEC)


def light_spec_forms(last: str = " or ", between: str = ", ") -> str:
    """The --light forms as one phrase: 'spot:..., point:... or directional:...'."""
    return between.join(LIGHT_SPECS[:-1]) + last + LIGHT_SPECS[-1]


def _floats(text: str, n: int | None, spec: str, whole: str) -> list[float]:
    try:
        values = [float(t) for t in text.split(",")]
    except ValueError:
        values = []
    if not values or (n is not None and len(values) != n) or not all(map(math.isfinite, values)):
        what = f"{n} comma-separated numbers" if n else "a number"
        raise SettingsError(f"{whole!r}: expected {what} where it says {text!r}; format: {spec}")
    return values


def parse_camera_spec(text: str) -> Camera:
    """`EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]` -> Camera at eye E looking at target T (yfov default 45°)."""
    parts = str(text).split(":")
    if len(parts) not in (2, 3):
        raise SettingsError(f"camera {text!r} is not of the form {CAMERA_SPEC} (e.g. 0,1,3:0,0.5,0:40)")
    eye = _floats(parts[0], 3, CAMERA_SPEC, text)
    target = _floats(parts[1], 3, CAMERA_SPEC, text)
    yfov = _floats(parts[2], 1, CAMERA_SPEC, text)[0] if len(parts) == 3 else 45.0
    if not 0.0 < yfov < 180.0:
        raise SettingsError(f"camera {text!r}: YFOV_DEG must be in (0, 180), got {yfov:g}")
    try:
        return Camera.look_at(eye, target, yfov_degrees=yfov)
    except SceneError as e:  # e.g. eye == target: the user's spec is at fault, not a file
        raise SettingsError(f"camera {text!r}: {e}") from e


def _range(text: str, spec: str, whole: str) -> float:
    """RANGE: glTF's `range`, metres > 0 where the light's smooth cutoff reaches zero."""
    value = _floats(text, 1, spec, whole)[0]
    if not value > 0:
        raise SettingsError(f"light {whole!r}: RANGE must be a positive distance in metres "
                            f"(leave it out for no cutoff), got {value:g}; format: {spec}")
    return value


def parse_light_spec(text: str):
    """`spot:PX,PY,PZ:TX,TY,TZ:CANDELA[:OUTER_DEG[:INNER_DEG[:RANGE]]]`,
    `point:PX,PY,PZ:CANDELA[:RANGE]` or `directional:DX,DY,DZ:LUX` -> the scene light.
    RANGE is glTF's: the light fades smoothly to zero there (none: no cutoff)."""
    parts = str(text).split(":")
    kind = parts[0].strip().lower()
    try:
        if kind == "spot" and 4 <= len(parts) <= 7:
            pos = _floats(parts[1], 3, SPOT_SPEC, text)
            target = _floats(parts[2], 3, SPOT_SPEC, text)
            candela = _floats(parts[3], 1, SPOT_SPEC, text)[0]
            outer = _floats(parts[4], 1, SPOT_SPEC, text)[0] if len(parts) > 4 else 45.0
            inner = _floats(parts[5], 1, SPOT_SPEC, text)[0] if len(parts) > 5 else 0.0
            reach = _range(parts[6], SPOT_SPEC, text) if len(parts) > 6 else None
            return SpotLight.look_at(pos, target, intensity=candela,
                                     outer_cone_angle=math.radians(outer),
                                     inner_cone_angle=math.radians(inner), range=reach)
        if kind == "point" and 3 <= len(parts) <= 4:
            pos = _floats(parts[1], 3, POINT_SPEC, text)
            candela = _floats(parts[2], 1, POINT_SPEC, text)[0]
            reach = _range(parts[3], POINT_SPEC, text) if len(parts) > 3 else None
            return PointLight(pos, intensity=candela, range=reach)
        if kind == "directional" and len(parts) == 3:
            direction = _floats(parts[1], 3, DIRECTIONAL_SPEC, text)
            lux = _floats(parts[2], 1, DIRECTIONAL_SPEC, text)[0]
            return DirectionalLight(direction, intensity=lux)
    except SceneError as e:  # bad cone angles, zero direction, negative intensity ...
        raise SettingsError(f"light {text!r}: {e}") from e
    raise SettingsError(f"light {text!r} is not of the form {light_spec_forms()}")
