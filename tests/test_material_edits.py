"""A scene's materials edited between frames of one Renderer (GpuScene keeps a GPU copy of
them): the next frame must show the edit. Reference: the same renderer's frame of a new Scene
object holding the same meshes and copies of the edited materials (a new scene is uploaded
whole), bit for bit."""

import dataclasses

import numpy as np
from test_emissive_vpls import lamp_scene


def uploaded_afresh(renderer, scene):
    """`scene`'s frame from a GPU copy made for it alone (a new Scene object)."""
    copy = dataclasses.replace(scene, materials=[dataclasses.replace(m) for m in scene.materials])
    return renderer.render(copy, buffers=())


def test_edited_emission_and_base_colour_show_in_the_next_frame():
    """The material table, emission table and emissive VPLs were made once per scene object:
    a lamp brightened between frames (a flicker, a dimmer) or a floor repainted rendered as
    before, without a word."""
    from wgpu_il import Material, Renderer

    scene = lamp_scene(light=False)
    r = Renderer(32, 24, il="hybrid", shadows="off")
    before = r.render(scene, buffers=())
    scene.materials[1].emissive_strength *= 2.0  # the lamp twice as bright
    brighter = r.render(scene, buffers=())
    np.testing.assert_array_equal(brighter.color, uploaded_afresh(r, scene).color)
    assert brighter.color.max() > 1.5 * before.color.max()

    r.render(scene, buffers=())  # the scene's own GPU copy again
    scene.materials[0] = Material("red", [0.5, 0.0, 0.0, 1])  # the floor repainted
    red = r.render(scene, buffers=())
    np.testing.assert_array_equal(red.color, uploaded_afresh(r, scene).color)
