"""The glTF loader never drops a light silently (scenes/gltf_lights.py): every light of the file
that is not rendered in full (a clamped cone, an unknown type, extensions on the light, a light
no node of the scene carries) is named with its index and why, all in ONE warning; the lights
it can render are rendered. Fixtures: small glTF files written by hand into tmp_path."""

import base64
import json
import math
import warnings

import numpy as np
import pytest

from wgpu_il.scene import DirectionalLight, PointLight, SpotLight
from wgpu_il.scenes.load import load_scene, require_camera_and_light

#: a 4 m floor quad (two triangles, facing +y) as a data URI
_FLOOR = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], np.float32)
_INDICES = np.array([0, 2, 1, 0, 3, 2], np.uint16)


def _document(lights: list, light_nodes: list, scene_nodes_extra=(), camera=True) -> dict:
    """A glTF document: the floor (node 0), a camera (node 1), then one node per entry of
    `light_nodes` (a light index, or (light index, in_scene)). Nodes not in the scene are
    left out of scenes[0]."""
    blob = _FLOOR.tobytes() + _INDICES.tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": lights}},
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": _FLOOR.nbytes},
                        {"buffer": 0, "byteOffset": _FLOOR.nbytes, "byteLength": _INDICES.nbytes}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [-2, 0, -2], "max": [2, 0, 2]},
                      {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "meshes": [{"name": "floor", "primitives": [{"attributes": {"POSITION": 0},
                                                     "indices": 1}]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.05}}],
        # the camera 3 m up, looking down (−90° about x turns −z to −y)
        "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 3, 0.01],
                                "rotation": [-math.sqrt(0.5), 0, 0, math.sqrt(0.5)]}],
    }
    in_scene = [0, 1] if camera else [0]
    down = [-math.sqrt(0.5), 0, 0, math.sqrt(0.5)]  # a spot shining down −y
    for entry in light_nodes:
        index, visible = entry if isinstance(entry, tuple) else (entry, True)
        doc["nodes"].append({"translation": [0, 1.5, 0], "rotation": down,
                             "extensions": {"KHR_lights_punctual": {"light": index}}})
        if visible:
            in_scene.append(len(doc["nodes"]) - 1)
    doc["scenes"] = [{"nodes": in_scene + list(scene_nodes_extra)}]
    return doc


def _write(tmp_path, doc, name="lights.gltf"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


#: every case, with what the warning says about it (None: rendered in full, not listed)
LIGHTS = [
    ({"type": "spot", "name": "wide", "intensity": 5,
      "spot": {"innerConeAngle": 0.5, "outerConeAngle": math.radians(88)}}, "CLAMPED", "88°"),
    ({"type": "spot", "name": "inverted", "intensity": 5,
      "spot": {"innerConeAngle": 0.8, "outerConeAngle": 0.5}}, "HARD", "45.84° > 28.65°"),
    ({"type": "area", "name": "panel"}, "NOT_RENDERED", "type 'area'"),
    ({"name": "untyped"}, "NOT_RENDERED", "no type"),
    ({"type": "point", "name": "fancy", "intensity": 2, "extensions": {"EXT_light_ies": {}}},
     "NO_EXTENSIONS", "EXT_light_ies"),
    ({"type": "point", "name": "orphan"}, "NOT_RENDERED", "on no node"),
    ({"type": "directional", "name": "elsewhere"}, "NOT_RENDERED",
     "only on nodes[9], outside the scene"),
    ({"type": "point", "name": "bulb", "intensity": 3, "range": 4}, None, None),
    # equal angles: glTF's hard-edged spot, rendered as such
    ({"type": "spot", "name": "hard", "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.6}},
     None, None),
]


def _every_case_document():
    lights = [light for light, _, _ in LIGHTS]
    # node 2.. carry lights 0..4, 7, 8 (light 5 on no node); light 6 only on node 9, outside
    nodes = [0, 1, 2, 3, 4, 7, 8, (6, False)]
    doc = _document(lights, nodes)
    assert doc["nodes"][9]["extensions"]["KHR_lights_punctual"]["light"] == 6
    return doc


def test_one_warning_names_every_light_not_rendered_in_full(tmp_path):
    path = _write(tmp_path, _every_case_document())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1, messages
    text = messages[0]
    from wgpu_il.scenes import gltf_lights

    listed = [(i, light.get("name"), kind, detail)
              for i, (light, kind, detail) in enumerate(LIGHTS) if kind]
    assert text.startswith(f"lights.gltf: {len(listed)} of the file's {len(LIGHTS)} lights are "
                           "not rendered in full. not rendered: 'panel' (lights[2]: type 'area'), ")
    for i, name, kind, detail in listed:
        assert f"{name!r} (lights[{i}]: {detail})" in text, (name, text)
        # each listed under its kind, which says what was done
        kind_text = getattr(gltf_lights, kind)
        assert text.index(kind_text) < text.index(f"{name!r} (lights[{i}]"), (name, text)
    assert "outer cone clamped to 85° (one perspective shadow map holds no wider cone): 'wide'" \
        in text
    for name in ("bulb", "hard"):
        assert repr(name) not in text
    # the renderable ones are rendered, in node order; the others are not there
    assert [x.name for x in scene.lights] == ["wide", "inverted", "fancy", "bulb", "hard"]
    wide, inverted, fancy, bulb, hard = scene.lights
    assert isinstance(wide, SpotLight) and wide.outer_cone_angle == pytest.approx(math.radians(85))
    assert wide.inner_cone_angle == 0.5
    assert inverted.outer_cone_angle == inverted.inner_cone_angle == 0.5  # a hard edge
    assert isinstance(fancy, PointLight) and fancy.intensity == 2
    assert isinstance(bulb, PointLight) and bulb.range == 4
    assert hard.outer_cone_angle == hard.inner_cone_angle == 0.6


def test_a_file_whose_lights_all_render_warns_nothing(tmp_path):
    lights = [{"type": "spot", "spot": {"outerConeAngle": math.radians(85)}},
              {"type": "point", "range": 2.0}, {"type": "directional"}]
    path = _write(tmp_path, _document(lights, [0, 1, 2]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = load_scene(path)
    assert [type(x) for x in scene.lights] == [SpotLight, PointLight, DirectionalLight]


def test_a_light_on_two_nodes_is_two_lights_and_listed_once(tmp_path):
    lights = [{"type": "spot", "name": "twin", "spot": {"outerConeAngle": math.radians(89)}}]
    path = _write(tmp_path, _document(lights, [0, 0]))
    with pytest.warns(UserWarning) as caught:
        scene = load_scene(path)
    assert len(caught) == 1 and str(caught[0].message).count("'twin'") == 1, caught[0].message
    assert len(scene.lights) == 2


def test_malformed_light_numbers_are_still_errors(tmp_path):
    from wgpu_il.errors import SceneError

    for bad, says in ((dict(intensity=-1), "non-negative"),
                      (dict(spot={"outerConeAngle": float("nan")}), "cone angles"),
                      (dict(spot={"innerConeAngle": -0.1}), "cone angles")):
        lights = [dict({"type": "spot"}, **bad)]
        path = _write(tmp_path, json.loads(json.dumps(_document(lights, [0]))))
        with pytest.raises(SceneError, match=says):
            load_scene(path)


def test_the_command_line_prints_the_light_warning_as_one_line(tmp_path, capsys):
    from wgpu_il.cli import main

    path = _write(tmp_path, _every_case_document())
    out = tmp_path / "out.png"
    code = main(["render", str(path), "-o", str(out), "--width", "16", "--height", "16",
                 "--rsm-size", "64", "--il", "off"])
    err = capsys.readouterr().err
    assert code == 0 and out.exists(), err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "wgpu-il: warning: lights.gltf: 7 of the file's 9 lights are not rendered in full. "
        "not rendered: 'panel'"), lines
    assert lines[0].endswith("rendered without the light's own extensions: 'fancy' "
                             "(lights[4]: EXT_light_ies)"), lines  # whole: not cut short
    for raw in ("Traceback", "UserWarning", "warnings.warn"):
        assert raw not in err


def test_a_file_with_only_an_unknown_light_type_is_an_error_naming_the_fix(tmp_path, capsys):
    from wgpu_il.cli import main

    path = _write(tmp_path, _document([{"type": "area"}], [0]), "area.gltf")
    with pytest.warns(UserWarning, match="type 'area'"):
        scene = load_scene(path)
    from wgpu_il.errors import SceneError

    with pytest.raises(SceneError, match="has no light"):
        require_camera_and_light(scene)
    code = main(["render", str(path), "-o", str(tmp_path / "o.png"), "--width", "16",
                 "--height", "16"])
    lines = capsys.readouterr().err.splitlines()
    assert code == 1 and len(lines) == 2, lines
    assert lines[0].startswith("wgpu-il: warning: area.gltf: 1 of the file's 1 lights")
    assert lines[1].startswith("wgpu-il: error: scene 'area.gltf' has no light")


def test_many_lights_and_long_names_keep_the_warning_one_short_line(tmp_path):
    """A file of 40 area lights with 300-character names: one warning, under the line limit,
    naming the first few and counting the rest."""
    from wgpu_il.core.messages import MAX_LINE, one_line

    lights = [{"type": "area", "name": f"{k:02d}" + "x" * 300} for k in range(40)]
    path = _write(tmp_path, _document(lights + [{"type": "point"}], [40] + list(range(40))))
    with pytest.warns(UserWarning) as caught:
        load_scene(path)
    assert len(caught) == 1
    text = str(caught[0].message)
    assert len(text) < MAX_LINE and one_line(text) == text, len(text)
    assert text.startswith("lights.gltf: 40 of the file's 41 lights") and "and 34 more" in text


@pytest.mark.parametrize("outer, beyond", [
    (math.pi / 2, False), (1.5707964, False),  # 90° and its float32 as Blender writes it
    (float(np.float32(math.pi / 2)), False), (math.radians(90.01), True), (math.radians(120), True),
])
def test_a_float32_right_angle_cone_is_not_beyond_gltfs_90(tmp_path, outer, beyond):
    """A spot cone of exactly 90° stored as float32 (1.5707964 > π/2 in float64) was warned
    "(lights[0]: 90°, beyond glTF's 90°)": a valid file called invalid, in a message that
    contradicts itself. Both are clamped to 85°, said once."""
    path = _write(tmp_path, _document([{"type": "spot", "name": "half",
                                        "spot": {"outerConeAngle": outer}}], [0]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene(path)
    (text,) = [str(w.message) for w in caught]
    assert "clamped to 85°" in text and ("beyond glTF's 90°" in text) == beyond, text
