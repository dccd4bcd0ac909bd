"""The bounded VPL (disk) form factor, docs/VPL_FORM_FACTOR.md: E = Φ/π·cos θ_j·cos θ_i/(d² + R²),
R² = A/π, against numeric integration over a Lambertian disk; and the patch areas A_j the RSM
and the VPL map carry in flux.w."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wgpu_il.reference import indirect as ref


def disk_irradiance(x, n, radius, flux, rings=400, sectors=400):
    """Irradiance at (x, n) from a one-sided Lambertian disk of `flux` W, centred at the origin
    with normal +z, by midpoint quadrature in polar coordinates: radiance L = Φ/(π·πR²),
    E = ∫ L cos θ_e cos θ_r / s² dA."""
    u = (np.arange(rings) + 0.5) / rings  # r = R·u²: rings crowd the centre, where s² is smallest
    t = (np.arange(sectors) + 0.5) / sectors * 2 * math.pi
    uu, tt = np.meshgrid(u, t, indexing="ij")
    rr = radius * uu * uu
    area = rr * (2 * radius * uu / rings) * (2 * math.pi / sectors)
    y = np.stack([rr * np.cos(tt), rr * np.sin(tt), np.zeros_like(rr)], -1)
    v = np.asarray(x, float) - y
    s2 = np.sum(v * v, -1)
    w = v / np.sqrt(s2)[..., None]
    cos_e = np.maximum(0.0, w[..., 2])
    cos_r = np.maximum(0.0, -np.sum(w * np.asarray(n, float), -1))
    radiance = flux / (math.pi * math.pi * radius * radius)
    return float(np.sum(radiance * cos_e * cos_r / s2 * area))


def bounded(x, n, radius, flux):
    return float(ref.vpl_irradiance(x, n, np.zeros(3), np.array([0, 0, 1.0]),
                                    np.array([flux, flux, flux]), 0.0,
                                    math.pi * radius * radius)[0])


@pytest.mark.parametrize("distance", [0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 4.0])
def test_on_axis_it_is_exact(distance):
    """Facing the disk on its axis the bounded form is the exact irradiance at every distance,
    d → 0 included (where it tends to the exitance Φ/(πR²)); the point form Φ/(πd²) is not."""
    radius, flux = 1.0, 2.0
    x, n = np.array([0, 0, distance]), np.array([0, 0, -1.0])
    exact = disk_irradiance(x, n, radius, flux)
    assert bounded(x, n, radius, flux) == pytest.approx(exact, rel=3e-4)  # quadrature error
    point = flux / (math.pi * distance ** 2)
    print(f"d/R = {distance}: disk {exact:.6g}, bounded {bounded(x, n, radius, flux):.6g}, "
          f"point {point:.6g}")
    if distance <= 1:
        assert point > 1.9 * exact  # the singularity the d_min clamp used to hide


def test_off_axis_it_tends_to_the_point_form():
    """Off the axis, with the receiver tilted, the cosines are the centre's: an approximation
    whose error falls with d/R (measured worst over 40 random placements each: 77 % at d = R,
    11 % at 4R, 3 % at 8R), while its value stays bounded where the point form's grows as 1/d²."""
    rng = np.random.default_rng(7)
    worst = {}
    for d in (1.0, 4.0, 8.0):
        errors = []
        for _ in range(40):
            direction = rng.normal(size=3)
            direction[2] = abs(direction[2]) + 0.3
            direction /= np.linalg.norm(direction)
            x = direction * d
            while True:  # a receiver tilted up to ~70° from facing the disk's centre
                n = -direction + 0.5 * rng.normal(size=3)
                n /= np.linalg.norm(n)
                if n @ -direction > 0.35:
                    break
            exact = disk_irradiance(x, n, 1.0, 1.0, 200, 200)
            if exact > 1e-9:
                errors.append(abs(bounded(x, n, 1.0, 1.0) / exact - 1))
        worst[d] = max(errors)
    print("worst relative error by d/R:", {d: round(e, 4) for d, e in worst.items()})
    assert worst[8.0] < 0.05 and worst[4.0] < 0.2 and worst[8.0] < worst[4.0] < worst[1.0]


def test_rsm_and_vpl_map_carry_the_patch_areas(spot_over_plane):
    """rsm.flux.w = A_j = ΔΩ_j·r_j²/cos θ_s per texel (the numpy mirror); over a plane that fills
    the light's view they tile the square the frustum cuts from it, (2h·tan θo)²; and each
    merged VPL carries the sum of its texels' areas."""
    from wgpu_il import Renderer

    scene = spot_over_plane
    light = scene.light
    height = light.position[1]
    square = (2 * height * math.tan(light.outer_cone_angle)) ** 2
    for r in (32, 64):
        frame = Renderer(16, 16, rsm_size=r, kernel=1, vpl_level=2, poison=True).render(scene)
        pos, normal, flux = (frame.buffers[f"rsm.{k}"] for k in ("position", "normal", "flux"))
        expected = ref.spot_rsm_area(light, r, pos, normal, pos[..., 3] == 1)
        np.testing.assert_allclose(flux[..., 3], expected, rtol=1e-4)
        total = flux[..., 3].astype(float).sum()
        print(f"R={r}: Σ A_j = {total:.5f} m², the frustum's square {square:.5f} m²")
        assert total == pytest.approx(square, rel=2e-3)
        vpl = frame.buffers["vpl.flux"]
        merged = flux[..., 3].astype(float).reshape(r // 4, 4, r // 4, 4).sum((1, 3))
        np.testing.assert_allclose(vpl[..., 3], merged, rtol=1e-5)
