"""One Renderer reused across many scenes, as a notebook or a dataset script does (API audit
13): what a frame caches must neither grow with the number of scenes nor be found again by a
later scene that happens to reuse a freed object's id."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from wgpu_il import Camera, Material, Mesh, Scene, SpotLight


def _emitter_scene(emissive) -> Scene:
    quad = Mesh("quad", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32),
                np.array([[0, 1, 2], [0, 2, 3]]))
    return Scene([quad], [Material("lamp", emissive=emissive)],
                 [Camera.look_at((0, 0, 2), (0, 0, 0))],
                 [SpotLight.look_at((0, 0, 1.5), (0, 0, 0), intensity=0.0)])


@pytest.fixture()
def renderer(gpu):
    from wgpu_il import Renderer

    return Renderer(32, 24, il="off", shadows="off", rsm_size=32, kernel=3)


def test_a_cached_bind_group_keeps_what_it_binds(renderer):
    """The composite pass binds each scene's emission buffer and kept its bind groups by the
    buffers' ids alone: once a scene was freed, the next scene's buffer could take its id and
    be drawn with the freed scene's bind group (a fresh red emitter came out green, the colour
    of a scene rendered before it; 2 of 40 alternating scenes on lavapipe). The cache now holds
    the resources it binds, so no id it is keyed by can be reused."""
    red = _emitter_scene((1, 0, 0))
    renderer.render(red, buffers=())
    emission = weakref.ref(renderer.gpu_scene.emission)
    renderer.render(_emitter_scene((0, 1, 0)), buffers=())
    del red
    gc.collect()
    assert emission() is not None  # alive while a bind group keyed by its id is cached
    colour = renderer.render(_emitter_scene((1, 0, 0)), buffers=()).color[12, 16]
    np.testing.assert_allclose(colour, [1, 0, 0])


def test_scenes_rendered_one_after_another_leave_a_bounded_cache(renderer):
    """30 scenes through one renderer kept 30 composite bind groups (and the emission buffers
    they bind) until the image size changed."""
    from wgpu_il.passes.base import BIND_GROUPS_KEPT

    for i in range(BIND_GROUPS_KEPT + 6):
        frame = renderer.render(_emitter_scene((1, 0, 0) if i % 2 else (0, 1, 0)), buffers=())
        np.testing.assert_allclose(frame.color[12, 16], (1, 0, 0) if i % 2 else (0, 1, 0))
    assert len(renderer.passes["composite"]._bind_groups) <= BIND_GROUPS_KEPT
