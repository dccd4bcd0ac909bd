"""numpy mirror of the second bounce (passes/bounce2.py): the secondary VPLs of G×G screen tiles
(wgsl/bounce2_vpls.wgsl), their dense list (wgsl/bounce2_compact.wgsl) and its gather
(wgsl/bounce2_gather.wgsl), in float64."""

from __future__ import annotations

import math

import numpy as np

from ..core.projection import camera_ray_basis
from .indirect import lowres_receivers, vpl_irradiance

SPLIT_COS = 0.5
MIN_VIEW_COSINE = 0.1
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def pixel_patches(position, normal, albedo, e1, camera, width: int, height: int):
    """Per pixel (H×W): valid, flux ρ·E1·A (…×3) and footprint A (m²): the pixel's solid angle
    a_x·a_y·cos³β from the eye, × r² / max(|cos θ|, 0.1)."""
    basis = camera_ray_basis(camera, width / height)
    right, up = (np.asarray(basis[k][:3]) for k in ("ray_right", "ray_up"))
    forward = np.asarray(basis["ray_forward"][:3])
    forward = forward / np.linalg.norm(forward)
    x = position[..., :3].astype(float)
    n = normal[..., :3].astype(float)
    valid = position[..., 3] != 0
    v = x - np.asarray(camera.position, float)
    r2 = np.maximum(np.sum(v * v, -1), 1e-12)
    direction = v / np.sqrt(r2)[..., None]
    cos_beta = direction @ forward
    plane_area = 4 * np.linalg.norm(right) * np.linalg.norm(up) / (width * height)
    cos_view = np.maximum(np.abs(np.sum(n * direction, -1)), MIN_VIEW_COSINE)
    area = plane_area * cos_beta ** 3 * r2 / cos_view
    flux = albedo[..., :3].astype(float) * np.maximum(e1[..., :3].astype(float), 0) * area[..., None]
    return valid, np.where(valid[..., None], flux, 0), np.where(valid, area, 0)


#: a pixel as near the group's mean as the nearest, to within float32 rounding of the distance
#: (the GPU sums and compares in float32): either is the group's position
NEAREST_TIE = 1e-4


def secondary_vpls(position, normal, albedo, e1, camera, grid: int, ties: dict | None = None):
    """The 2G×G secondary VPL maps (position with w = 1 for a VPL, normal, flux with w = area),
    as bounce2_vpls.wgsl builds them: per tile the brightest pixel's normal seeds group A (within
    60°), B the rest, each pixel then to the nearer group normal; sums of flux and area, the
    luminance-weighted mean normal, the position of the group's pixel nearest its
    luminance-weighted mean. `e1`: the shadowed first-bounce irradiance (H×W×3). `ties`, when
    given, gets (row, column) → the positions (k × 3) of every pixel of that slot's group as
    near its mean as the nearest (NEAREST_TIE): two pixels equidistant from the mean (seen:
    d² 0.00506165 both) are both right."""
    height, width = position.shape[:2]
    valid, flux, area = pixel_patches(position, normal, albedo, e1, camera, width, height)
    tw, th = -(-width // grid), -(-height // grid)
    out_p = np.zeros((grid, 2 * grid, 4))
    out_n = np.zeros((grid, 2 * grid, 4))
    out_f = np.zeros((grid, 2 * grid, 4))
    for ty in range(grid):
        for tx in range(grid):
            ys, xs = slice(ty * th, min((ty + 1) * th, height)), slice(tx * tw, min((tx + 1) * tw, width))
            ok = valid[ys, xs].ravel()
            if not ok.any():
                continue
            p = position[ys, xs, :3].reshape(-1, 3).astype(float)[ok]
            n = normal[ys, xs, :3].reshape(-1, 3).astype(float)[ok]
            f = flux[ys, xs].reshape(-1, 3)[ok]
            a = area[ys, xs].ravel()[ok]
            w = f @ LUMINANCE
            seed = n[int(np.argmax(w))]
            in_a = n @ seed >= SPLIT_COS
            na = _mean_normal((w[in_a, None] * n[in_a]).sum(0), seed)
            has_b = not in_a.all()
            nb = _mean_normal((w[~in_a, None] * n[~in_a]).sum(0), -seed)
            group_b = (n @ na < n @ nb) if has_b else np.zeros(len(n), bool)
            for g, members, normal_g in ((0, ~group_b, na), (1, group_b, nb)):
                out = (ty, tx + g * grid)
                out_n[out][:3] = normal_g
                weight = w[members].sum()
                if not members.any() or (f[members] @ LUMINANCE).sum() <= 0 or weight <= 0:
                    continue
                mean = (w[members, None] * p[members]).sum(0) / weight
                d2 = np.sum((p[members] - mean) ** 2, -1)
                nearest = p[members][int(np.argmin(d2))]
                out_p[out] = [*nearest, 1.0]
                if ties is not None:
                    ties[out] = p[members][d2 <= d2.min() * (1 + NEAREST_TIE) + 1e-12]
                out_f[out] = [*f[members].sum(0), a[members].sum()]
    return out_p, out_n, out_f


def _mean_normal(weighted, fallback):
    length = np.linalg.norm(weighted)
    return weighted / length if length > 0 else fallback


def vpl_list(vpl_position, vpl_normal, vpl_flux):
    """The map's VPLs as bounce2_compact.wgsl packs them: (position, normal, flux), each N × 4,
    of the slots with position.w ≠ 0 in row-major order of the 2G×G map (tile row by tile row,
    each row's group A VPLs, then its group B VPLs)."""
    used = vpl_position[..., 3] != 0
    return vpl_position[used], vpl_normal[used], vpl_flux[used]


def gather(gbuffer_position, gbuffer_normal, vpl_position, vpl_normal, vpl_flux, low_size,
           d_min: float = 0.0):
    """E2 at every low-res pixel (low_h × low_w × 3): Σ over the secondary VPLs (the map's, or
    the list's: N × 4 each) of the disk form factor (reference/indirect.vpl_irradiance),
    background 0."""
    if vpl_position.ndim == 3:
        vpl_position, vpl_normal, vpl_flux = vpl_list(vpl_position, vpl_normal, vpl_flux)
    xj, nj = vpl_position[:, :3], vpl_normal[:, :3]
    phi, area = vpl_flux[:, :3], vpl_flux[:, 3]
    out = np.zeros((low_size[1], low_size[0], 3))
    for qx, qy, x, n in lowres_receivers(gbuffer_position, gbuffer_normal, low_size):
        out[qy, qx] = vpl_irradiance(x, n, xj, nj, phi, d_min, area).sum(0)
    return out


def plate_irradiance(exitance: float, x, n, corner, u, v, samples: int = 400) -> float:
    """Irradiance at (x, n) from a uniformly emitting Lambertian rectangle corner + s·u + t·v
    (s, t ∈ [0, 1]) of exitance M, facing the normal u × v: M/π ∫ cos θ_e cos θ / r² dA by
    the midpoint rule on samples² cells (the analytic case of tests/test_bounce2.py)."""
    s = (np.arange(samples) + 0.5) / samples
    grid = (np.asarray(corner, float) + s[:, None, None] * np.asarray(u, float)
            + s[None, :, None] * np.asarray(v, float))
    emitter_normal = np.cross(u, v)
    cell = np.linalg.norm(emitter_normal) / samples ** 2
    emitter_normal = emitter_normal / np.linalg.norm(emitter_normal)
    d = np.asarray(x, float) - grid
    r2 = np.sum(d * d, -1)
    cos_e = np.maximum(d @ emitter_normal, 0) / np.sqrt(r2)
    cos_r = np.maximum(-(d @ np.asarray(n, float)), 0) / np.sqrt(r2)
    return float(exitance / math.pi * np.sum(cos_e * cos_r / r2) * cell)
