"""The emissive light view against Mitsuba 3 (issue 15): the built-in `cornell_lamp`, lit by its
ceiling lamp alone, against its committed path-traced reference (fidelity/references/
cornell_lamp.*: reference.render_emitter_reference, 256², 1210 spp, noise 0.17 %), and the
emitter reference itself against the form-factor integral of a square lamp. docs/FIDELITY.md
"Emissive meshes against Mitsuba" has the figures and what the residual is."""

import math

import numpy as np
import pytest

#: the emissive view's light (our `indirect`) against Mitsuba's, default settings (256 VPLs,
#: shadows auto = grid, blocked IL at ¼ resolution): 0.0425 measured on lavapipe; the residual
#: is the blocked IL's ¼ resolution at the boxes' contact shadows (0.0088 at shadow_scale 1)
DEFAULT_REL_RMSE = 0.05
#: each image third's energy share: 99.9 / 99.9 / 100.6 % measured
SHARE_TOLERANCE = 0.02


@pytest.mark.gpu
def test_cornell_lamp_emissive_light_matches_mitsuba():
    """Default settings at the reference's 256²: the emitters' light within 5 % rel. RMSE and
    every third's energy within 2 %; the emission seen to 10⁻³. Without indirect shadows the
    lamp lights the floor behind the boxes: far off (the comparison can fail)."""
    from wgpu_il import Renderer
    from wgpu_il.fidelity.compare import compare
    from wgpu_il.fidelity.reference import load_reference
    from wgpu_il.scenes.builtins import make_cornell_lamp

    scene = make_cornell_lamp()
    ref = load_reference("cornell_lamp")
    assert ref.info["emitters"] and ref.info["indirect_noise_rel_rmse"] < 0.005
    r = Renderer(*ref.size)
    result = compare(scene, ref, r)  # checks the fingerprint: the scene has not changed
    shares = result["indirect_share"]
    print(f"cornell_lamp vs Mitsuba: emitters' light rel. RMSE {result['indirect_rel_rmse']:.4f}, "
          + ", ".join(f"{k} {100 * shares[k]:.1f} %" for k in ("whole", "top", "middle", "bottom"))
          + f"; emission seen {result['direct_rel_rmse']:.2e}")
    assert result["indirect_rel_rmse"] < DEFAULT_REL_RMSE
    for third in ("whole", "top", "middle", "bottom"):
        assert abs(shares[third] - 1) < SHARE_TOLERANCE, (third, shares[third])
    assert result["direct_rel_rmse"] < 1e-3
    unshadowed = compare(scene, ref, r, shadows="off")
    print(f"without indirect shadows: rel. RMSE {unshadowed['indirect_rel_rmse']:.4f}, bottom "
          f"third {100 * unshadowed['indirect_share']['bottom']:.0f} %")
    assert unshadowed["indirect_rel_rmse"] > 0.2 and unshadowed["indirect_share"]["bottom"] > 1.2


def test_emitter_reference_matches_the_form_factor_integral():
    """render_emitter_reference of a floor under a square lamp (no punctual light): its
    one-bounce light is ρ/π·L_e∫cos cos/r² dA (midpoint rule), within its own noise; its
    direct part is the lamp's L_e where seen (nothing else emits)."""
    from test_emissive_vpls import L_E, lamp_irradiance, lamp_scene
    from test_fidelity import _mitsuba

    from wgpu_il import Camera
    from wgpu_il.fidelity.reference import render_emitter_reference

    _mitsuba()
    scene = lamp_scene(light=False)
    scene.cameras = [Camera.look_at((0.0, 0.3, 1.4), (0, 0.2, 0), yfov_degrees=70)]
    ref = render_emitter_reference(scene, 32, 24, 256, seed=3)
    floor = ref.valid & (ref.mesh == 0) & (np.hypot(ref.position[..., 0], ref.position[..., 2]) < 1.2)
    x = ref.position[floor].astype(np.float64)
    expected = 0.5 / math.pi * lamp_irradiance(x)
    got = ref.indirect[floor].astype(np.float64)
    rel_rmse = np.sqrt(np.mean((got - expected) ** 2) / np.mean(expected ** 2))
    print(f"Mitsuba emitter reference vs the form-factor integral: rel. RMSE {rel_rmse:.4f} "
          f"(its noise {ref.info['indirect_noise_rel_rmse']:.4f}, {floor.sum()} pixels)")
    assert floor.sum() > 200 and rel_rmse < 0.02
    assert abs(got.sum() / expected.sum() - 1) < 0.01
    lamp = ref.mesh == 1  # seen nearly edge-on: no pixel of it is edge-free
    assert lamp.sum() >= 8 and np.allclose(ref.direct[lamp], L_E, rtol=1e-6)
    assert np.all(ref.direct[ref.mesh == 0] == 0)


def test_emitters_only_direct_only_reference_is_refused_in_one_line():
    """--direct-only of an emitters-only scene would hold none of its light: refused (before
    Mitsuba is needed), as is a scene of emitters and punctual lights (test_emissive.py)."""
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.fidelity.reference import render_reference
    from wgpu_il.scenes.builtins import make_cornell_lamp

    with pytest.raises(WgpuIlError, match=r"lit by its emitters alone.*leave --direct-only out"):
        render_reference(make_cornell_lamp(), 8, 8, 2, indirect=False)
