"""A light written as text or as a mapping: the command line's `--light spot:…` and a batch spec's
`{"type": "spot", …}` both read through one table of fields per light kind (LightSpec), kept on
the kind (LightKind.spec), so a kind registered from outside the package gets both forms.

    spot:PX,PY,PZ:TX,TY,TZ:CANDELA[:OUTER_DEG[:INNER_DEG[:RANGE]]]
    {"type": "spot", "position": [..], "target": [..], "intensity": 10, "outer_deg": 45, ...}

The text form lists a kind's `cli` fields in order after its type (trailing optional ones may be
left out); the mapping names any of its fields, `color` too. Both give the same normalised
mapping (`LightSpec.normalise`: floats and lists, the defaults filled in, an optional field
without a default only where given, so the mapping a batch records stays the same for the same
light), and `LightSpec.make` builds the scene light from it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import SceneError, SettingsError
from ..scene import DirectionalLight, PointLight, SpotLight

#: a field without a default: the text form must give it; the mapping form has its `default`
REQUIRED = object()


def is_finite_number(value) -> bool:
    """`value` is a real number (not a bool) that a float holds finitely: JSON reads a 400-digit
    integer as a Python int, whose float() raised OverflowError (an internal error, not the
    key's one-line message)."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


class LightSpecError(ValueError):
    """A light's text or mapping is malformed (the command line raises it as a SettingsError
    naming the text; a batch spec prefixes where the entry is)."""


@dataclass(frozen=True)
class Field:
    name: str                    # the mapping's key
    size: int = 1                # 1: a number; 3: a list of 3 numbers
    #: the text form's placeholder ("PX,PY,PZ", "CANDELA"); None: the mapping's only
    cli: str | None = None
    #: the mapping's value when it is left out (REQUIRED: it must be given; None: no value, the
    #: key stays out of the normalised mapping)
    default: object = REQUIRED
    cli_required: bool = True    # the text form must give it (where default is not REQUIRED too)
    #: what a number > 0 is, said where one is not (glTF's range); "": any number
    positive: str = ""

    def read(self, value, where: str):
        """`value` as a float or a list of floats, finite (a LightSpecError naming `where`)."""
        values = value if isinstance(value, (list, tuple)) else [value]
        if self.size == 1 and isinstance(value, (list, tuple)) or len(values) != self.size \
                or not all(map(is_finite_number, values)):
            what = "a number" if self.size == 1 else f"a list of {self.size} numbers"
            raise LightSpecError(f"{where} must be {what}, got {value!r}")
        if self.positive and not float(values[0]) > 0:
            raise LightSpecError(f"{where} must be {self.positive}, got {float(values[0]):g}")
        return float(values[0]) if self.size == 1 else [float(v) for v in values]


@dataclass(frozen=True)
class LightSpec:
    """A light kind's fields, in the text form's order, and how its light is made from the
    normalised mapping (a SceneError there, e.g. a cone too wide, is the kind's own check)."""

    type: str                    # the text form's first word and the mapping's "type"
    fields: tuple[Field, ...]
    make: Callable[[dict], object]

    def problems(self) -> list[str]:
        """Why the spec cannot be read (register_light_kind refuses such a kind): its type is
        the text's first word, so a ':' or a space in it, or none, could never be matched; a
        field named "type" would overwrite the mapping's type; the text gives its fields in
        order, so one it must give after one it may leave out would take that one's place."""
        problems = []
        if not isinstance(self.type, str) or not self.type or ":" in self.type \
                or any(c.isspace() for c in self.type):
            problems.append(f"its spec type {self.type!r} is not one word without ':'")
        names = [f.name for f in self.fields]
        if "type" in names or len(set(names)) != len(names):
            problems.append(f"its spec's field names {names} repeat one or include 'type'")
        required = [f.cli_required for f in self.text_fields]
        if required != sorted(required, reverse=True):
            problems.append(f"its spec's text fields {[f.cli for f in self.text_fields]} list "
                            "one the text must give after one it may leave out")
        return problems

    @property
    def form(self) -> str:
        """The text form for help and messages: spot:PX,PY,PZ:…[:OUTER_DEG[:INNER_DEG]]."""
        text, optional = self.type, []
        for f in self.text_fields:
            if f.cli_required:
                text += ":" + f.cli
            else:
                optional.append(f.cli)
        tail = "".join(f"[:{name}" for name in optional) + "]" * len(optional)
        return text + tail

    @property
    def text_fields(self) -> tuple[Field, ...]:
        return tuple(f for f in self.fields if f.cli is not None)

    def from_text(self, text: str):
        """The light of `type:A:B:…` (the type already matched); a SettingsError naming `text`."""
        parts = str(text).split(":")[1:]
        fields = self.text_fields
        needed = sum(f.cli_required for f in fields)
        if not needed <= len(parts) <= len(fields):
            raise SettingsError(f"light {text!r} is not of the form {self.form}")
        given = {}
        for f, part in zip(fields, parts):
            try:
                values = [float(t) for t in part.split(",")]
            except ValueError:
                values = []
            if len(values) != f.size or not all(map(math.isfinite, values)):
                what = "a number" if f.size == 1 else f"{f.size} comma-separated numbers"
                raise SettingsError(f"light {text!r}: expected {what} where it says {part!r}; "
                                    f"format: {self.form}")
            given[f.name] = values[0] if f.size == 1 else values
        try:
            return self.make(self._normalise(given, lambda f: f.cli))
        except LightSpecError as e:
            raise SettingsError(f"light {text!r}: {e}; format: {self.form}") from None
        except SceneError as e:  # bad cone angles, zero direction, negative intensity ...
            raise SettingsError(f"light {text!r}: {e}") from e

    def normalise(self, entry: dict) -> dict:
        """A mapping's values checked, the defaults filled in, and its light made once (so a
        bad light fails here, not in the job that renders it); a LightSpecError."""
        unknown = sorted(set(entry) - {"type"} - {f.name for f in self.fields})
        if unknown:
            raise LightSpecError(f"a {self.type} light has no key(s) {unknown}; its keys: "
                                 f"{[f.name for f in self.fields]}")
        light = self._normalise(entry, lambda f: repr(f.name))
        try:
            self.make(light)
        except SceneError as e:
            raise LightSpecError(str(e)) from None
        return light

    def _normalise(self, given: dict, label) -> dict:
        light = {"type": self.type}
        for f in self.fields:
            # null stands for "none" only where that is the field's default (range, color):
            # `intensity: null` (YAML's `intensity:` with its value forgotten) is refused, not
            # rendered with the default
            if f.name in given and (given[f.name] is not None or f.default is not None):
                light[f.name] = f.read(given[f.name], label(f))
            elif f.default is REQUIRED:
                raise LightSpecError(f"a {self.type} light needs {f.name!r}")
            elif f.default is not None:
                light[f.name] = f.read(f.default, label(f))
        return light


def position(name="position", cli="PX,PY,PZ") -> Field:
    return Field(name, 3, cli)


#: glTF's `range` (spot and point lights): metres where the smooth cutoff reaches zero
RANGE = Field("range", 1, "RANGE", default=None, cli_required=False,
              positive="a positive distance in metres (leave it out for no cutoff)")
#: the light's linear RGB colour (the mapping's only; intensity scales it)
COLOR = Field("color", 3, None, default=None)
#: a light's intensity where a mapping leaves it out: candela (spot, point) or lux (sun), as
#: the batch's samplers draw them for a room-sized scene
DEFAULT_CANDELA, DEFAULT_LUX = 40.0, 3.0


def _colour(light: dict) -> list[float]:
    return light.get("color", [1.0, 1.0, 1.0])


SPOT_SPEC = LightSpec("spot", (
    position(), position("target", "TX,TY,TZ"),
    Field("intensity", 1, "CANDELA", default=DEFAULT_CANDELA),
    Field("outer_deg", 1, "OUTER_DEG", default=45.0, cli_required=False),
    Field("inner_deg", 1, "INNER_DEG", default=0.0, cli_required=False),
    RANGE, COLOR),
    lambda d: SpotLight.look_at(d["position"], d["target"], intensity=d["intensity"],
                                outer_cone_angle=math.radians(d["outer_deg"]),
                                inner_cone_angle=math.radians(d["inner_deg"]),
                                range=d.get("range"), color=_colour(d)))
POINT_SPEC = LightSpec("point", (
    position(), Field("intensity", 1, "CANDELA", default=DEFAULT_CANDELA), RANGE, COLOR),
    lambda d: PointLight(d["position"], intensity=d["intensity"], range=d.get("range"),
                         color=_colour(d)))
#: direction: where the light travels (glTF's −Z of its node)
DIRECTIONAL_SPEC = LightSpec("directional", (
    position("direction", "DX,DY,DZ"), Field("lux", 1, "LUX", default=DEFAULT_LUX), COLOR),
    lambda d: DirectionalLight(d["direction"], intensity=d["lux"], color=_colour(d)))
