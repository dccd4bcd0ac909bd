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
