"""`--light` specs (scenes/specs.py): spot, point and directional, with glTF's `range` for spot
and point lights; a bad spec is one line naming every form, exit 1 from the command line."""

import math
import re

import numpy as np
import pytest

from wgpu_il.errors import SettingsError
from wgpu_il.lights.kinds import light_specs
from wgpu_il.scene import DirectionalLight, PointLight, SpotLight
from wgpu_il.scenes.specs import parse_light_spec

LIGHT_SPECS = [spec.form for spec in light_specs()]


def test_point_and_ranged_specs():
    point = parse_light_spec("point:0.1,0.4,-0.2:2.5")
    assert isinstance(point, PointLight) and point.intensity == 2.5 and point.range is None
    np.testing.assert_allclose(point.position, [0.1, 0.4, -0.2])
    ranged = parse_light_spec("POINT:0,1,0:3:4.5")
    assert isinstance(ranged, PointLight) and ranged.range == 4.5
    spot = parse_light_spec("spot:0,2,0:0,0,0:10:50:20:6")
    assert isinstance(spot, SpotLight) and spot.range == 6.0
    assert spot.outer_cone_angle == pytest.approx(math.radians(50))
    assert spot.inner_cone_angle == pytest.approx(math.radians(20))
    assert parse_light_spec("spot:0,2,0:0,0,0:10").range is None
    assert isinstance(parse_light_spec("directional:0,-1,0:2"), DirectionalLight)


@pytest.mark.parametrize("bad, says", [
    # a known type with too few or too many parts: its own form
    ("point:0,1,0", "is not of the form point:PX,PY,PZ:CANDELA\\[:RANGE\\]$"),
    ("point:0,1:3", "expected 3 comma-separated numbers.*point:PX,PY,PZ:CANDELA"),
    ("point:0,1,0:x", "expected a number|expected 1 comma"),
    ("point:0,1,0:3:0", "RANGE must be a positive distance in metres"),
    ("point:0,1,0:3:-2", "RANGE must be a positive distance"),
    ("point:0,1,0:3:nan", "expected a number where it says 'nan'"),
    ("point:0,1,0:3:4:5", "is not of the form"),
    ("point:0,1,0:-3", "non-negative"),
    ("spot:0,2,0:0,0,0:10:50:20:0", "RANGE must be a positive distance.*spot:PX"),
    ("spot:0,2,0:0,0,0:10:50:20:6:7", "is not of the form"),
    # a cone one shadow map cannot hold: says the limit and what to use instead
    ("spot:0,2,0:0,0,0:10:89", "89° is above 85°.*at most 85°.*point light"),
    # an unknown type: every form
    ("area:0,1,0:3", "is not of the form spot:.*, point:PX,PY,PZ:CANDELA\\[:RANGE\\] or "
     "directional:DX,DY,DZ:LUX$"),
    # another tool's name of a kind, or a typo of one: the kind meant, after every form
    ("sun:0,-1,0:3", "or directional:DX,DY,DZ:LUX: did you mean directional:...\\?$"),
    ("Omni:0,1,0:3", ": did you mean point:...\\?$"),
    ("spto:0,1,0:0,0,0:3", ": did you mean spot:...\\?$"),
])
def test_bad_specs_say_what_is_wrong_in_one_line(bad, says):
    import re

    with pytest.raises(SettingsError) as info:
        parse_light_spec(bad)
    text = str(info.value)
    assert "\n" not in text and re.search(says, text), text


def test_every_form_is_in_the_help_and_the_errors(capsys):
    from wgpu_il.cli import main

    with pytest.raises(SystemExit):
        main(["render", "--help"])
    help_text = "".join(capsys.readouterr().out.split())  # argparse wraps inside long words
    for form in LIGHT_SPECS:
        assert form in help_text, form
    with pytest.raises(SettingsError) as info:
        parse_light_spec("nonsense")
    for form in LIGHT_SPECS:
        assert form in str(info.value)


@pytest.mark.parametrize("spec", ["point:0,0.5,0", "point:0,0.5,0:1:-1", "spot:0,1,0:0,0,0:1:30:10:0"])
def test_bad_light_option_exits_1_with_one_line(tmp_path, capsys, spec):
    from wgpu_il.cli import main

    out = tmp_path / "o.png"
    code = main(["render", "cornell", "-o", str(out), "--width", "16", "--height", "16",
                 "--light", spec])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert err.count("\n") == 1 and err.startswith("wgpu-il: error: light "), err


@pytest.mark.gpu
def test_point_light_option_renders_with_its_range(tmp_path, capsys):
    """--light point:…:RANGE lights the Cornell box; a short range darkens it (glTF's cutoff)."""
    from wgpu_il.cli import main

    images = []
    for spec in ("point:0,0.4,0:0.2", "point:0,0.4,0:0.2:0.3"):
        out = tmp_path / "p.npy"
        code = main(["render", "cornell", "-o", str(out), "--width", "24", "--height", "24",
                     "--rsm-size", "64", "--il", "off", "--light", spec])
        err = capsys.readouterr().err
        assert code == 0 and "warning" not in err, err
        images.append(np.load(out))
    full, short = images
    assert full.mean() > 0 and short.mean() < 0.5 * full.mean(), (full.mean(), short.mean())


@pytest.mark.parametrize("text, mapping", [
    ("spot:0,2,0:0,0,0:10:50:20:6", {"type": "spot", "position": [0, 2, 0], "target": [0, 0, 0],
                                     "intensity": 10, "outer_deg": 50, "inner_deg": 20, "range": 6}),
    ("spot:1,2,0:0,0,1:3", {"type": "spot", "position": [1, 2, 0], "target": [0, 0, 1],
                            "intensity": 3}),
    ("point:0.1,0.4,-0.2:2.5:3", {"type": "point", "position": [0.1, 0.4, -0.2], "intensity": 2.5,
                                  "range": 3}),
    ("directional:0,-1,0.5:2", {"type": "directional", "direction": [0, -1, 0.5], "lux": 2}),
])
def test_text_and_mapping_forms_give_the_same_light(text, mapping):
    """One table of fields per kind (lights/specs.py) reads both the command line's text and a
    batch spec's mapping: the same light, field by field."""
    import dataclasses

    from wgpu_il.lights.kinds import light_spec

    spec = light_spec(mapping["type"])
    a, b = parse_light_spec(text), spec.make(spec.normalise(mapping))
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_allclose(x, y, rtol=1e-12)
        else:
            assert x == pytest.approx(y) if isinstance(x, float) else x == y, f.name


def test_a_kind_whose_spec_type_is_taken_is_refused():
    import dataclasses

    from wgpu_il.lights.kinds import POINT, light_spec, register_light_kind

    class OtherPoint(PointLight):
        pass

    clash = dataclasses.replace(POINT, name="other-point", scene_type=OtherPoint,
                                spec=dataclasses.replace(light_spec("point"), type="Point"))
    with pytest.raises(ValueError, match="the light spec type 'Point' is taken \\('point'"):
        register_light_kind(clash)
    assert light_spec("point") is POINT.spec


def test_null_is_none_only_where_none_is_the_default():
    """A mapping's null leaves out range and color (no cutoff, white), as leaving the key out
    does; for a field with a default of its own it is refused (review 12: `intensity: null`
    rendered 40 cd), and a required one says what it must be."""
    from wgpu_il.lights.kinds import light_spec
    from wgpu_il.lights.specs import LightSpecError

    spot = light_spec("spot")
    base = {"type": "spot", "position": [0, 1, 0], "target": [0, 0, 0]}
    assert spot.normalise({**base, "range": None, "color": None}) == spot.normalise(base)
    for key, says in (("intensity", "'intensity' must be a number, got None"),
                      ("outer_deg", "'outer_deg' must be a number, got None"),
                      ("target", "'target' must be a list of 3 numbers, got None")):
        with pytest.raises(LightSpecError, match=says):
            spot.normalise({**base, key: None})


@pytest.mark.parametrize("change, says", [
    # review 12: registered, then never matched (the text's type ends at its first ':')
    ({"type": "my:point"}, "its spec type 'my:point' is not one word without ':'"),
    ({"type": "my point"}, "its spec type 'my point' is not one word"),
    ({"type": ""}, "its spec type '' is not one word"),
    # a field "type" overwrote the mapping's type
    ({"fields_add": ("type",)}, "repeat one or include 'type'"),
    ({"fields_add": ("intensity",)}, "repeat one or include 'type'"),
    # the text "point:P:C:R" would give R to the optional field before it: its form lied
    ({"reorder": True}, "list one the text must give after one it may leave out"),
])
def test_a_spec_that_cannot_be_read_is_refused_at_registration(change, says):
    import dataclasses

    from wgpu_il.lights.kinds import POINT, light_spec, register_light_kind
    from wgpu_il.lights.specs import Field

    class OtherPoint(PointLight):
        pass

    spec = dataclasses.replace(light_spec("point"), type=change.get("type", "other-point"))
    if "fields_add" in change:
        spec = dataclasses.replace(spec, fields=spec.fields + (Field(change["fields_add"][0]),))
    if change.get("reorder"):
        position, intensity, reach, colour = spec.fields
        spec = dataclasses.replace(spec, fields=(reach, position, intensity, colour))
    kind = dataclasses.replace(POINT, name="other-point", scene_type=OtherPoint, spec=spec)
    with pytest.raises(ValueError, match=f"light kind 'other-point': .*{re.escape(says)}"):
        register_light_kind(kind)
    assert light_spec("point") is POINT.spec


def test_a_far_light_is_refused_without_a_numpy_warning():
    """A light 1e300 m away: its direction is a unit vector (the norm of so long a vector
    overflowed in numpy, a raw RuntimeWarning with a source line), and the frame's check
    refuses the position in one line."""
    import warnings

    from wgpu_il.core.numeric import check_light
    from wgpu_il.errors import SceneError

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        light = SpotLight.look_at([0, 1e300, 0], [0, 0, 0])
        np.testing.assert_array_equal(light.direction, [0, -1, 0])
        with pytest.raises(SceneError, match="position reaches 1e\\+300"):
            check_light(light, "light 'spot'")
