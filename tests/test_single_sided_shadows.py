"""Single-sided surfaces block light from both sides (docs/FIDELITY.md "single-sided"): glTF's
doubleSided says whether the back of a surface is drawn and lit for the viewer, not whether
light passes through it; a wall is opaque, and Mitsuba (the reference) and the traced direct
shadows (every triangle blocks a segment) treat it so. The shadow map used to cull single-sided
back faces as the G-buffer does, so a light outside the Cornell box shone through the ceiling's
back."""

import numpy as np
import pytest


@pytest.mark.gpu
def test_shadow_map_agrees_with_the_trace_through_a_single_sided_ceiling():
    """Lights above the Cornell box (its ceiling single-sided, facing down into the box): a
    directional light slanting down through the ceiling and the open front, a spot and a point
    light above the ceiling. The shadow map's lit pixels match the trace's within its edge
    resolution. Measured (40×32 pixels): before, map / traced = 671 / 211 (directional), 740 / 7
    (spot), 739 / 7 (point); after 213 / 211, 7 / 7, 7 / 7."""
    from wgpu_il import Renderer
    from wgpu_il.scene import DirectionalLight, PointLight, SpotLight
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    lights = {"directional": DirectionalLight(direction=(0.2, -1.0, -0.3), intensity=1.0),
              "spot": SpotLight(position=(0.0, 0.8, 0.0), direction=(0, -1, 0), intensity=1.0,
                                outer_cone_angle=np.radians(60), inner_cone_angle=np.radians(45)),
              "point": PointLight(position=(0.0, 0.8, 0.0), intensity=1.0)}
    renderers = {mode: Renderer(40, 32, il="off", shadows="off", direct_shadows=mode)
                 for mode in ("map", "traced")}
    lit = {}
    for kind, light in lights.items():
        for mode, renderer in renderers.items():
            direct = renderer.render(scene, light=light, buffers=["direct"]).buffers["direct"]
            lit[kind, mode] = int((direct[..., :3].max(-1) > 0).sum())
    for kind in lights:
        traced, mapped = lit[kind, "traced"], lit[kind, "map"]
        # the shadow map's edges: a few % of the lit pixels, and a few pixels on small counts
        assert abs(mapped - traced) <= max(0.05 * traced, 4), (kind, mapped, traced)
    assert lit["directional", "traced"] > 100  # the light through the open front: can fail


@pytest.mark.gpu
def test_no_vpls_behind_a_single_sided_ceiling():
    """The RSM draws single-sided back faces too, reflecting nothing: a spot and a point light
    above the Cornell box see the outsides of its single-sided ceiling and walls, so no VPL lies
    inside the box, which gets no IL from them as it gets no direct light. Measured (R = 32,
    32×24): before, the RSM saw the floor and boxes through the ceiling: the spot's held
    2.42 W of flux per unit intensity (309 texels) and gave a mean IL of 0.219, the point
    light's −y face 2.53 W (804 texels); after, 0 and 0. The point light's side faces keep
    one texel row on each wall's inside just under the ceiling's edge, 0.28 W, before and after:
    the RSM's slope bias pushes the ceiling, seen edge-on there, behind the wall's top."""
    from wgpu_il import Renderer
    from wgpu_il.scene import PointLight, SpotLight
    from wgpu_il.scenes.builtins import make_cornell
    from wgpu_il.viewer.light_views import LightCapture

    scene = make_cornell()
    lights = [SpotLight(position=(0.0, 0.8, 0.0), direction=(0, -1, 0), intensity=1.0,
                        outer_cone_angle=np.radians(60), inner_cone_angle=np.radians(45)),
              PointLight(position=(0.0, 0.8, 0.0), intensity=1.0)]
    renderer = Renderer(32, 24, rsm_size=32, il="full", shadows="off")
    capture = LightCapture(renderer)
    for light in lights:
        capture.aim(light, ["rsm.flux", "rsm.position"])
        frame = renderer.render(scene, light=light, buffers=["il.upsampled"])
        faces = capture.arrays()
        # the view looking down (the spot's, the point light's −y face) sees only the outside
        down = 0 if isinstance(light, SpotLight) else 3
        covered = int((faces[down, "rsm.position"][..., 3] == 1).sum())
        assert covered > 300, covered  # the ceiling's and walls' backs are drawn
        assert faces[down, "rsm.flux"][..., :3].max() == 0
        if isinstance(light, SpotLight):
            assert frame.buffers["il.upsampled"][..., :3].max() == 0
        else:
            total = sum(float(t[..., :3].sum()) for (_, n), t in faces.items() if n == "rsm.flux")
            assert total < 0.4, total  # the three wall-top rows (0.28 W)
    capture.detach()
