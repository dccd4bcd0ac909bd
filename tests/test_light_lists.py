"""`scene.lights` is a list and `render(scene, lights=[...])` renders the ones given (issue 15);
`export-scene` writes every light of a scene, each kind with its range, and they load back."""

import math

import numpy as np
import pytest

from wgpu_il.errors import SceneError


def _lights_equal(a, b):
    assert type(a) is type(b) and a.name == b.name
    assert a.intensity == pytest.approx(b.intensity)
    np.testing.assert_allclose(a.color, b.color)
    for attr in ("position", "direction"):
        if hasattr(a, attr):
            np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), atol=1e-6)
    for attr in ("range", "inner_cone_angle", "outer_cone_angle"):
        if hasattr(a, attr):
            assert getattr(a, attr) == pytest.approx(getattr(b, attr)), attr


@pytest.mark.gpu
def test_scene_lights_list_and_lights_argument_render_the_same():
    """scene.lights edited as a list, render(scene, lights=[...]) and render(scene, light=[...])
    give bit-identical frames; lights=[] of one light is render(light=...)."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    bulb = PointLight(position=[0.1, 0.3, 0.1], intensity=0.05, range=2.0, name="bulb")
    r = Renderer(24, 24, rsm_size=64)
    given = r.render(scene, lights=[scene.light, bulb], buffers=["hdr"])
    as_light = r.render(scene, light=[scene.light, bulb], buffers=["hdr"])
    scene.lights.append(bulb)
    assert isinstance(scene.lights, list) and len(scene.lights) == 2
    own = r.render(scene, buffers=["hdr"])
    assert own.stats["lights"] == given.stats["lights"] == 2
    assert own.stats["light_views"] == 7
    np.testing.assert_array_equal(own.buffers["hdr"], given.buffers["hdr"])
    np.testing.assert_array_equal(own.buffers["hdr"], as_light.buffers["hdr"])
    alone = r.render(scene, lights=[bulb], buffers=["hdr"]).buffers["hdr"]
    np.testing.assert_array_equal(alone, r.render(scene, light=bulb, buffers=["hdr"]).buffers["hdr"])
    assert not np.array_equal(alone, own.buffers["hdr"])
    with pytest.raises(SceneError, match="not both"):
        r.render(scene, light=bulb, lights=[bulb])


def test_export_scene_writes_every_light_and_it_loads_back(tmp_path, capsys):
    """cornell4 (2 spots, 1 point, 1 directional) through `wgpu-il export-scene` and back."""
    from wgpu_il.cli import main
    from wgpu_il.scenes.load import load_scene

    out = tmp_path / "four.gltf"
    assert main(["export-scene", "cornell4", str(out)]) == 0
    assert "4 light(s)" in capsys.readouterr().out
    original, loaded = load_scene("cornell4"), load_scene(out)
    assert len(loaded.lights) == 4
    for a, b in zip(original.lights, loaded.lights):
        _lights_equal(a, b)


def test_export_keeps_spot_and_point_ranges(tmp_path):
    from wgpu_il import DirectionalLight, SpotLight
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.scenes.export import export_gltf
    from wgpu_il.scenes.load import load_scene

    scene = make_cornell()
    scene.lights = [SpotLight(position=[0, 0.5, 0], direction=[0.1, -1, 0.2], intensity=2.0,
                              inner_cone_angle=0.3, outer_cone_angle=math.radians(85),
                              range=1.25, name="ranged spot"),
                    PointLight(position=[0.1, 0.2, -0.1], intensity=0.5, color=[1, 0.5, 0.2],
                               range=0.75, name="ranged bulb"),
                    PointLight(position=[-0.1, 0.2, 0.1], name="unranged bulb"),
                    DirectionalLight(direction=[0, -1, 0.3], intensity=0.2, name="sun")]
    path = tmp_path / "ranged.glb"
    export_gltf(scene, path)
    loaded = load_scene(path)
    assert len(loaded.lights) == 4
    for a, b in zip(scene.lights, loaded.lights):
        _lights_equal(a, b)
    assert loaded.lights[2].range is None
