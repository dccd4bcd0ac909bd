"""Which side of an emitter emits (no GPU): a single-sided emissive material emits from its
front face only, a double-sided one (glTF doubleSided, which Blender writes for every material
without backface culling) from both, as the camera sees it glow from both (the G-buffer writes
its emissive code on either face). References: the VPLs' total flux against π·L_e·A per side,
and their numpy irradiance at mirrored receivers."""

import math

import numpy as np
import pytest

from wgpu_il import Material, Mesh, Scene
from wgpu_il.gpu.scene import MeshRange, world_geometry
from wgpu_il.lights.emissive import emissive_irradiance, sample_emissive_vpls

L_E = np.array([1.0, 2.0, 3.0])


def panel_vpls(double_sided: bool, count: int = 64):
    """VPLs of a 1 m × 0.5 m emissive panel in the plane y = 0, front face +Y."""
    panel = Mesh("panel", [[0, 0, 0], [1, 0, 0], [1, 0, -0.5], [0, 0, -0.5]],
                 [[0, 1, 2], [0, 2, 3]], material=0)
    scene = Scene([panel], [Material("glow", emissive=L_E, double_sided=double_sided)])

    class Geometry:  # what sample_emissive_vpls reads of a GpuScene
        world_positions, _, _, world_triangles, _ = world_geometry(scene)
        ranges = [MeshRange(0, 4, 0, 2)]

    return sample_emissive_vpls(scene, Geometry, count)


@pytest.mark.parametrize("double_sided", [False, True])
def test_double_sided_emitters_emit_from_both_faces(double_sided):
    """A double-sided emitter's VPLs lit only its front side: the room behind a Blender panel
    facing the wall stayed dark while the camera saw the panel glow."""
    vpls = panel_vpls(double_sided)
    sides = 2 if double_sided else 1
    np.testing.assert_allclose(vpls.flux.sum(0), sides * math.pi * L_E * 0.5, rtol=1e-12)
    np.testing.assert_allclose(vpls.area.sum(), sides * 0.5, rtol=1e-12)
    up = vpls.normal[:, 1] > 0.5
    down = vpls.normal[:, 1] < -0.5
    assert np.all(up | down)
    if not double_sided:
        assert np.all(up)
        return
    assert abs(up.sum() - down.sum()) <= 1  # stratified: each side half the VPLs

    above = np.array([[0.3, 0.4, -0.2], [0.8, 0.25, -0.1], [-0.3, 0.6, 0.2]])
    below = above * [1, -1, 1]
    e_above = emissive_irradiance(vpls, above, np.tile([0.0, -1.0, 0.0], (3, 1)))
    e_below = emissive_irradiance(vpls, below, np.tile([0.0, 1.0, 0.0], (3, 1)))
    assert np.all(e_above > 0)
    # the same light on each side (the stratified VPLs differ: within their noise at 32 a side)
    np.testing.assert_allclose(e_below, e_above, rtol=0.15)
