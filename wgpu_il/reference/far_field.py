"""Numpy mirror of the hybrid gather's far field (wgsl/far_field.wgsl, common/far_field.wgsl;
PIPELINE.md "Hybrid gather: a partition of unity"), in float64 and written out plainly: every
fine texel of every cluster is weighed, with none of the shader's shortcuts for clusters wholly
inside or outside the kernel.

- `kernel_weights`  w(t) of every fine texel for one receiver: the nine-block weights in the
                    (K+1)² union, 0 elsewhere (0 everywhere when the receiver has no kernel)
- `far_fluxes`      Φ_c − Σ_{t∈c} w(t)·Φ_t per cluster and channel (= Φ_c·(1 − w̄_c))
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


def far_field(gbuffer_position, gbuffer_normal, fine_vpls, coarse_vpls, clip_from_world,
              k: int, d_min: float, scale: float = 0.25) -> np.ndarray:
    """The far field (low-res H×W×3 irradiance) at `scale` of the G-buffer's size.
    fine_vpls / coarse_vpls: (position, normal, flux) read back, S×S×4 and C×C×4."""
    full_h, full_w = gbuffer_position.shape[:2]
    low_w, low_h = il_size((full_w, full_h), scale)
    size, c = fine_vpls[0].shape[0], coarse_vpls[0].shape[0]
    cp, cn, cf = (a.astype(float) for a in coarse_vpls)
    live = cp[..., 3] != 0
    out = np.zeros((low_h, low_w, 3))
    for qx, qy, x, n in lowres_receivers(gbuffer_position, gbuffer_normal, (low_w, low_h)):
        t0, sub, valid = kernel_anchor(clip_from_world, size, x)
        w = kernel_weights(t0, sub, valid, k, size)
        phi = np.maximum(far_fluxes(fine_vpls[2], w, size // c), 0.0)
        out[qy, qx] = vpl_irradiance(x, n, cp[live][:, :3], cn[live][:, :3], phi[live],
                                     d_min, cf[live][:, 3]).sum(0)
    return out
