"""Numpy mirror of the hybrid gather's far field (wgsl/far_field.wgsl, common/far_field.wgsl;
PIPELINE.md "Hybrid gather: a partition of unity"), in float64 and written out plainly: every
fine texel of every cluster is weighed, with none of the shader's shortcuts for clusters wholly
inside or outside the kernel.

- `kernel_weights`  w(t) of every fine texel for one receiver: the nine-block weights in the
                    (K+1)² union, 0 elsewhere (0 everywhere when the receiver has no kernel)
- `far_fluxes`      Φ_c − Σ_{t∈c} w(t)·Φ_t per cluster and channel (= Φ_c·(1 − w̄_c))
- `live_clusters`   each cluster's live fine texels, in the order the split reads them
- `split_clusters`  the coarse VPL map (far_vpl_split.wgsl): up to two orientation groups of
                    fine texels per cluster, 2C×C
- `group_fluxes`    Φ_g − Σ_{t∈g} w(t)·Φ_t per group and channel
- `far_field`       the far-field buffer the GPU pass should produce
"""

from __future__ import annotations

import numpy as np

from .indirect import il_size, kernel_anchor, lowres_receivers, vpl_irradiance


def kernel_weights(t0, sub, valid: bool, k: int, size: int) -> np.ndarray:
    """size×size [row, column] weights of the fine VPL map's texels in the smooth kernel."""
    w = np.zeros((size, size))
    if not valid:
        return w
    origin = np.asarray(t0) - (k - 1) // 2

    def axis(s):
        a = np.ones(k + 1)
        a[0], a[-1] = 1 - s, s
        return a

    wx, wy = axis(sub[0]), axis(sub[1])
    for j in range(k + 1):
        for i in range(k + 1):
            tx, ty = origin[0] + i, origin[1] + j
            if 0 <= tx < size and 0 <= ty < size:
                w[ty, tx] = wx[i] * wy[j]
    return w


def far_fluxes(fine_flux, weights, cluster: int) -> np.ndarray:
    """C×C×3: each cluster's flux less what the kernel gathers of its q×q fine texels
    (fine_flux: S×S×4 of the fine VPL map; the cluster's Φ_c is the sum of its texels')."""
    size = fine_flux.shape[0]
    c = size // cluster
    phi = fine_flux[..., :3].astype(float)
    total = phi.reshape(c, cluster, c, cluster, 3).sum((1, 3))
    near = (weights[..., None] * phi).reshape(c, cluster, c, cluster, 3).sum((1, 3))
    return total - near


#: far_vpl_split.wgsl SPLIT_COS: group A holds the texels within 60° of the brightest one's normal
SPLIT_COS = 0.5
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def texel_groups(normals, na, nb, has_b: bool) -> np.ndarray:
    """far_group: 0 (A) where a normal is at least as near na as nb (or there is no B), else 1."""
    if not has_b:
        return np.zeros(len(normals), int)
    return np.where(normals @ na >= normals @ nb, 0, 1)


def _mean_normal(w, normals, sel, fallback):
    """The flux-weighted mean normal of the selected texels, unit length (fallback if 0)."""
    m = (w[sel, None] * normals[sel]).sum(0)
    length = np.linalg.norm(m)
    return m / length if length > 0 else fallback


def live_clusters(fine_vpls, cluster: int):
    """Each C×C cluster of the fine VPL map (position, normal, flux: S×S×4 each) that holds a
    live texel (position w ≠ 0), in row order: (cy, cx, positions N×4, normals N×3, fluxes
    N×4) of its N live texels, in the texels' row order."""
    fp, fn, ff = (np.asarray(a, float) for a in fine_vpls)
    c = fp.shape[0] // cluster
    for cy in range(c):
        for cx in range(c):
            block = (slice(cy * cluster, (cy + 1) * cluster), slice(cx * cluster, (cx + 1) * cluster))
            p, n, f = (a[block].reshape(-1, 4) for a in (fp, fn, ff))
            live = p[:, 3] != 0
            if live.any():
                yield cy, cx, p[live], n[live, :3], f[live]


def split_clusters(fine_vpls, cluster: int):
    """The 2C×C coarse VPL map from the fine one (position, normal, flux: S×S×4 each): cluster c's
    group A at [cy, cx], group B at [cy, cx + C]. Returns (position, normal, flux) and, per
    cluster, (na, nb, has_b) as the far field's group test reads them."""
    c = len(fine_vpls[0]) // cluster
    pos, nor, flux = (np.zeros((c, 2 * c, 4)) for _ in range(3))
    for cy, cx, p, n, f in live_clusters(fine_vpls, cluster):
        w = f[:, :3] @ LUMINANCE
        seed = n[int(np.argmax(w))]  # the first brightest texel in row order, as the shader
        in_a = n @ seed >= SPLIT_COS

        na = _mean_normal(w, n, in_a, seed)
        nb, has_b = _mean_normal(w, n, ~in_a, -seed), bool((~in_a).any())
        groups = texel_groups(n, na, nb, has_b)
        for g, normal in ((0, na), (1, nb)):
            out = (cy, cx + g * c)
            nor[out][:3] = normal
            sel = groups == g
            if not sel.any():
                continue
            ws = w[sel]
            mean = ((ws[:, None] * p[sel, :3]).sum(0) / ws.sum() if ws.sum() > 0
                    else p[sel, :3].mean(0))
            members = p[sel, :3]
            pos[out] = [*members[np.argmin(((members - mean) ** 2).sum(1))], 1.0]
            flux[out] = f[sel].sum(0)
    return pos, nor, flux


def group_fluxes(fine_vpls, coarse_normal, coarse_position, weights, cluster: int) -> np.ndarray:
    """C×2C×3: each group's flux less what the kernel gathers of its fine texels (the group of a
    texel by texel_groups with the cluster's stored normals, as common/far_field.wgsl)."""
    fp, fn, ff = (np.asarray(a, float) for a in fine_vpls)
    c = fp.shape[0] // cluster
    out = np.zeros((c, 2 * c, 3))
    for cy in range(c):
        for cx in range(c):
            block = (slice(cy * cluster, (cy + 1) * cluster), slice(cx * cluster, (cx + 1) * cluster))
            n, f, w = fn[block][..., :3].reshape(-1, 3), ff[block][..., :3].reshape(-1, 3), weights[block].ravel()
            live = fp[block][..., 3].ravel() != 0
            has_b = coarse_position[cy, cx + c, 3] != 0
            groups = texel_groups(n, coarse_normal[cy, cx, :3], coarse_normal[cy, cx + c, :3], has_b)
            for g in (0, 1):
                sel = live & (groups == g)
                out[cy, cx + g * c] = ((1 - w[sel, None]) * f[sel]).sum(0)
    return out


def far_field(gbuffer_position, gbuffer_normal, fine_vpls, coarse_vpls, clip_from_world,
              k: int, d_min: float, scale: float = 0.25) -> np.ndarray:
    """The far field (low-res H×W×3 irradiance) at `scale` of the G-buffer's size.
    fine_vpls / coarse_vpls: (position, normal, flux) read back, S×S×4 and C×2C×4 (the GPU's
    coarse map, whose groups split_clusters checks separately)."""
    full_h, full_w = gbuffer_position.shape[:2]
    low_w, low_h = il_size((full_w, full_h), scale)
    size, c = fine_vpls[0].shape[0], coarse_vpls[0].shape[0]
    cp, cn, cf = (a.astype(float) for a in coarse_vpls)
    live = cp[..., 3] != 0
    out = np.zeros((low_h, low_w, 3))
    for qx, qy, x, n in lowres_receivers(gbuffer_position, gbuffer_normal, (low_w, low_h)):
        t0, sub, valid = kernel_anchor(clip_from_world, size, x)
        w = kernel_weights(t0, sub, valid, k, size)
        phi = group_fluxes(fine_vpls, cn, cp, w, size // c)
        out[qy, qx] = vpl_irradiance(x, n, cp[live][:, :3], cn[live][:, :3], phi[live],
                                     d_min, cf[live][:, 3]).sum(0)
    return out
