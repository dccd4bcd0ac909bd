"""The command line's camera and light specs (`--camera`, `--light`)."""

from __future__ import annotations

import difflib
import math

from ..errors import SceneError, SettingsError
from ..lights.kinds import light_spec, light_specs
from ..scene import Camera

CAMERA_SPEC = "EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]"


def light_spec_forms(last: str = " or ", between: str = ", ") -> str:
    """Every registered light kind's --light form as one phrase: 'spot:..., point:... or
    directional:...' (lights.kinds.light_specs)."""
    forms = [spec.form for spec in light_specs()]
    return between.join(forms[:-1]) + last + forms[-1] if len(forms) > 1 else "".join(forms)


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


def parse_light_spec(text: str):
    """`TYPE:…` -> the scene light, through the registered kind whose spec is TYPE (any case):
    `spot:PX,PY,PZ:TX,TY,TZ:CANDELA[:OUTER_DEG[:INNER_DEG[:RANGE]]]`,
    `point:PX,PY,PZ:CANDELA[:RANGE]`, `directional:DX,DY,DZ:LUX` (lights/specs.py). RANGE is
    glTF's: the light fades smoothly to zero there (none: no cutoff)."""
    kind = str(text).split(":")[0]
    spec = light_spec(kind)
    if spec is None:
        types = [each.type for each in light_specs()]
        near = KIND_HINTS.get(kind.lower()) or next(iter(difflib.get_close_matches(
            kind.lower(), types, n=1, cutoff=0.6)), None)
        hint = f": did you mean {near}:...?" if near in types else ""
        raise SettingsError(f"light {text!r} is not of the form {light_spec_forms()}{hint}")
    return spec.from_text(text)


#: what other tools call the kinds (glTF's "sun" in Blender, "omni"): named in the hint of a
#: --light of that type, which is not taken (one name a kind, as in KHR_lights_punctual)
KIND_HINTS = {"sun": "directional", "dir": "directional", "distant": "directional",
              "omni": "point", "spotlight": "spot", "cone": "spot"}
