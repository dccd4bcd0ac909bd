"""Numpy mirror of the RSM, the VPL map and the indirect-light gather (docs/PIPELINE.md "Radiometry",
"The smooth kernel"), computed from read-back buffers in float64 — all but the receiver's
projection into texel space, which is done in float32 as the GPU does it (see `kernel_anchor`).

Deliberately plain: one receiver at a time, every formula written out as the brief states it,
no tricks shared with the shaders. The GPU passes it mirrors:

- `spot_rsm_flux`      wgsl/rsm.wgsl             Φ_j = ρ·c·I·f(α_j)·a²cos³β_j
- `downsample_vpls`    wgsl/vpl_downsample.wgsl  merge of 2^L×2^L RSM blocks into one VPL
- `gather`             wgsl/indirect.wgsl        kernel (nine blocks), naive4, full

`gather(..., sensitivity=True)` also bounds, per pixel, what float32 rounding alone can do to
the GPU's sum (`vpl_rounding`, `anchor_rounding`): tests compare within 1e-4 on top of it.
"""

from __future__ import annotations

import math

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


# ----------------------------------------------------------------------------- radiometry


def cone_falloff(light, cos_alpha):
    """glTF KHR_lights_punctual reference falloff f(α) = t², as docs/PIPELINE.md states it."""
    ci, co = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
    scale = 1.0 / max(1e-3, ci - co)
    t = np.clip(np.asarray(cos_alpha, float) * scale - co * scale, 0.0, 1.0)
    return t * t


def spot_cone_integral(light) -> float:
    """∫ f(α) dΩ over the sphere for the glTF falloff, in closed form (dΩ = 2π d(cos α)):
    between the cones t = (u − cos θo)/(cos θi − cos θo), so ∫ t² du = (cos θi − cos θo)/3;
    inside the inner cone f = 1. (Valid while cos θi − cos θo ≥ 1e-3, where scale is exact.)"""
    ci, co = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
    if ci - co < 1e-3:
        raise ValueError("cone too thin for the closed form: the glTF scale is clamped")
    return 2 * math.pi * ((1 - ci) + (ci - co) / 3)


def vpl_irradiance(x, n, xj, nj, phi, d_min, area=0.0):
    """E_j(x) = Φ_j/π · max(0, n_j·ω) · max(0, −n·ω) / max(d² + A_j/π, d_min²),
    ω = (x − x_j)/|x − x_j|, for one receiver (x, n) and arrays of VPLs (..., 3) standing for
    patches of area A_j (`area`, (...) or a scalar; 0: the point form). docs/VPL_FORM_FACTOR.md
    derives the bounded (disk) denominator. A VPL at the receiver gives 0."""
    v = np.asarray(x, float) - np.asarray(xj, float)
    d2 = np.sum(v * v, axis=-1)
    safe = np.where(d2 > 0, d2, 1.0)
    w = v / np.sqrt(safe)[..., None]
    cos_j = np.maximum(0.0, np.sum(np.asarray(nj, float) * w, axis=-1))
    cos_x = np.maximum(0.0, -np.sum(np.asarray(n, float) * w, axis=-1))
    denominator = np.maximum(d2 + np.asarray(area, float) / math.pi, d_min * d_min)
    geometry = np.where(d2 > 0, cos_j * cos_x / denominator, 0.0)
    return np.asarray(phi, float) * (geometry / math.pi)[..., None]


def vpl_rounding(x, n, xj, nj, phi, d_min, area=0.0):
    """A first-order bound on how far float32 arithmetic can move E_j (same shapes as
    `vpl_irradiance`), given float32 inputs: x − x_j is then rounded once, so each cosine
    carries an absolute error δ ≈ 6u (normalise, dot) whatever the distance. A VPL seen at a
    grazing angle (cos ≈ 0) thus has a relative error of δ/cos, and one at cos ∈ (−δ, δ) may
    switch on or off: Φ/π·[(|c_j| + δ)(|c_x| + δ) − |c_j||c_x| + 2δ·|c_j||c_x|]/max(d², d_min²)."""
    x, xj, n, nj = (np.asarray(a, float) for a in (x, xj, n, nj))
    v = x - xj
    d2 = np.sum(v * v, axis=-1)
    w = v / np.sqrt(np.where(d2 > 0, d2, 1.0))[..., None]
    cj, cx = np.sum(nj * w, axis=-1), -np.sum(n * w, axis=-1)
    delta = 6 * UNIT_ROUNDOFF
    near = (cj > -delta) & (cx > -delta) & (d2 > 0)
    inv = 1.0 / np.maximum(d2 + np.asarray(area, float) / math.pi, d_min * d_min)
    pj, px = np.maximum(cj, 0.0), np.maximum(cx, 0.0)
    spread = ((pj + delta) * (px + delta) - pj * px + 2 * delta * pj * px) * inv / math.pi
    return np.asarray(phi, float) * np.where(near, spread, 0.0)[..., None]


UNIT_ROUNDOFF = 2.0 ** -24  # float32


# ----------------------------------------------------------------------------- RSM and VPL map


def spot_texel_cosines(light, resolution: int) -> np.ndarray:
    """cos β_j of each RSM texel's central ray (R×R, row 0 at the top of the light's view).
    The RSM's axis is the light's axis, so β_j is also the cone angle α_j of that ray."""
    tan_half = math.tan(light.outer_cone_angle)
    c = (np.arange(resolution) + 0.5) / resolution * 2 - 1  # texel centres in NDC
    u = c[None, :] * tan_half  # image plane at distance 1: x to the right
    v = -c[:, None] * tan_half  # y up, rows go down
    return 1.0 / np.sqrt(1.0 + u * u + v * v)


def spot_rsm_flux(light, resolution: int, albedo, covered) -> np.ndarray:
    """Reflected flux per RSM texel of a spot light: Φ_j = ρ_j · c·I · f(α_j) · a² cos³β_j,
    a = 2·tan(θo)/R. `albedo`: ρ per texel (R×R×3) or one colour; `covered`: R×R mask of the
    texels that see a surface. Returns R×R×3 watts (per unit RGB)."""
    a = 2 * math.tan(light.outer_cone_angle) / resolution
    cos_beta = spot_texel_cosines(light, resolution)
    measure = cone_falloff(light, cos_beta) * a * a * cos_beta ** 3
    rho = np.broadcast_to(np.asarray(albedo, float), (resolution, resolution, 3))
    flux = rho * np.asarray(light.radiant_color, float) * measure[..., None]
    return np.where(np.asarray(covered, bool)[..., None], flux, 0.0)


def spot_rsm_area(light, resolution: int, position, normal, covered,
                  min_cosine: float = 0.1) -> np.ndarray:
    """The patch area each RSM texel of a spot light stands for (rsm.wgsl, flux.w):
    A_j = ΔΩ_j · r_j² / max(|cos θ_s|, min_cosine), ΔΩ_j = a² cos³β_j, r_j the distance from the
    light, θ_s the angle between the surface normal and the light ray. R×R, 0 where uncovered."""
    a = 2 * math.tan(light.outer_cone_angle) / resolution
    omega = a * a * spot_texel_cosines(light, resolution) ** 3
    v = np.asarray(light.position, float) - np.asarray(position, float)[..., :3]
    r2 = np.sum(v * v, axis=-1)
    cos_s = np.abs(np.sum(np.asarray(normal, float)[..., :3] * v, axis=-1)) / np.sqrt(np.maximum(r2, 1e-30))
    area = omega * r2 / np.maximum(cos_s, min_cosine)
    return np.where(np.asarray(covered, bool), area, 0.0)


def downsample_vpls(position, normal, flux, level: int, snap: bool = False):
    """The VPL map: each 2^L×2^L block of RSM texels merged into one VPL, as vpl_downsample.wgsl
    does it: flux and patch area (flux.w) summed; position and normal weighted by the flux's
    luminance (the plain mean position, and a zero normal, when the block's flux is black); w = 1 where any texel of the
    block is covered, else all zeros. `snap` (as the renderer merges): the position moves to the
    block's covered texel nearest that mean. Inputs R×R×4, outputs (R/2^L)×(R/2^L)×4."""
    b = 1 << level
    size = position.shape[0] // b
    out_p, out_n, out_f = (np.zeros((size, size, 4)) for _ in range(3))
    for ty in range(size):
        for tx in range(size):
            p = position[ty * b:(ty + 1) * b, tx * b:(tx + 1) * b].reshape(-1, 4).astype(float)
            nn = normal[ty * b:(ty + 1) * b, tx * b:(tx + 1) * b].reshape(-1, 4).astype(float)
            f = flux[ty * b:(ty + 1) * b, tx * b:(tx + 1) * b].reshape(-1, 4).astype(float)
            on = p[:, 3] != 0
            if not on.any():
                continue
            phi = f[on, :3]
            w = phi @ LUMINANCE
            total = w.sum()
            if total > 0:
                pos = (w[:, None] * p[on, :3]).sum(0) / total
                nsum = (w[:, None] * nn[on, :3]).sum(0)
                length = np.linalg.norm(nsum)
                nrm = nsum / length if length > 0 else np.zeros(3)
            else:
                pos, nrm = p[on, :3].mean(0), np.zeros(3)
            if snap:
                pos = p[on, :3][np.argmin(np.sum((p[on, :3] - pos) ** 2, axis=1))]
            out_p[ty, tx] = [*pos, 1.0]
            out_n[ty, tx] = [*nrm, 0.0]
            out_f[ty, tx] = [*phi.sum(0), f[on, 3].sum()]
    return out_p, out_n, out_f


# ----------------------------------------------------------------------------- the gather


def il_size(full_size, il_scale) -> tuple[int, int]:
    """Low-res (width, height) for an IL scale (as RenderSettings.il_size: ceil(full/step))."""
    step = round(1 / il_scale)
    return (-(-full_size[0] // step), -(-full_size[1] // step))


def receiver_pixel(low_xy, low_size, full_size) -> tuple[int, int]:
    """Full-res pixel (x, y) that low-res pixel (x, y) samples: floor((q + ½)·step), clamped,
    step = ceil(full/low − 1e-4), the integer ratio (rsm_kernel.wgsl receiver_pixel with the
    step of passes/indirect.py; upsample.wgsl sample_pixel assumes the same)."""
    out = []
    for q, lo, hi in zip(low_xy, low_size, full_size):
        step = math.ceil(hi / lo - 1e-4)
        out.append(min(int(math.floor((q + 0.5) * step)), hi - 1))
    return out[0], out[1]


def lowres_receivers(gbuffer_position, gbuffer_normal, low_size):
    """(qx, qy, x, n) of every low-res pixel with a surface, in float64: the G-buffer at its
    receiver_pixel (wgsl/common/lowres_receiver.wgsl); background pixels (w = 0) are skipped."""
    full_h, full_w = gbuffer_position.shape[:2]
    low_w, low_h = low_size
    for qy in range(low_h):
        for qx in range(low_w):
            px, py = receiver_pixel((qx, qy), (low_w, low_h), (full_w, full_h))
            pos = gbuffer_position[py, px].astype(float)
            if pos[3] == 0:
                continue
            yield qx, qy, pos[:3], gbuffer_normal[py, px, :3].astype(float)


def kernel_anchor(clip_from_world, map_size: int, x, dtype=np.float32):
    """Project x into the texel space of a map_size² VPL map. Returns (t0, sub, valid):
    t0 = (tx, ty) the texel centre to its upper left, sub = (stx, sty) ∈ [0,1)², valid = the
    receiver is in front of the light (clip w > 0). Done in float32 by default, as the GPU
    does it (its clip_from_world is a float32 uniform; mat4x4 × vec4 sums the columns)."""
    m = np.asarray(clip_from_world, dtype)
    xh = np.array([*x, 1.0], dtype)
    clip = np.array([sum(m[r, c] * xh[c] for c in range(4)) for r in range(4)], dtype)
    if not clip[3] > 0:
        return None, None, False
    ndc = clip[:2] / clip[3]
    half = dtype(0.5)
    texel = np.array([ndc[0] * half + half, half - ndc[1] * half], dtype) * dtype(map_size) - half
    t0 = np.floor(texel)
    return t0.astype(np.int64), (texel - t0).astype(float), True


def anchor_rounding(clip_from_world, map_size: int, x) -> float:
    """How far two float32 evaluations of `kernel_anchor` (the GPU's and ours, which may order
    and fuse the operations differently) can differ in texel space: each clip component by
    ≈ 3u·Σ_c|m_rc·x_c|, the divide by u·|ndc|, the final offset by u·|texel|.

    The kernel modes are ill-conditioned there, and only there: a receiver about to cross into
    the next texel (stx ≈ 0 or 1) whose light comes through the one edge column weighted by
    stx itself has a relative IL error of ≈ (this bound)/stx, whatever the precision of the
    sum. `gather(..., sensitivity=True)` turns it into an allowance per pixel."""
    m32 = np.asarray(clip_from_world, np.float32).astype(float)
    xh = np.array([*x, 1.0], np.float32).astype(float)
    err = 3 * UNIT_ROUNDOFF * (np.abs(m32) @ np.abs(xh))
    clip = m32 @ xh
    w = clip[3]
    ndc = np.abs(clip[:2] / w)
    d_ndc = (err[:2] + ndc * err[3]) / w + UNIT_ROUNDOFF * ndc
    texel = (ndc + 1) * map_size / 2 + 0.5
    return float(np.max(map_size / 2 * d_ndc + 2 * UNIT_ROUNDOFF * texel))


def _vpls_at(vpls, tx, ty):
    """VPL arrays (position, normal, flux, area) at integer texel coordinates (any shape);
    texels outside the map or not covered get zero flux (contribute nothing)."""
    position, normal, flux = vpls
    size = position.shape[0]
    inside = (tx >= 0) & (tx < size) & (ty >= 0) & (ty < size)
    cx, cy = np.clip(tx, 0, size - 1), np.clip(ty, 0, size - 1)
    p, n, f = position[cy, cx].astype(float), normal[cy, cx].astype(float), flux[cy, cx].astype(float)
    live = inside & (p[..., 3] != 0)
    return p[..., :3], n[..., :3], np.where(live[..., None], f[..., :3], 0.0), f[..., 3]


def kernel_sum(x, n, vpls, t0, k: int, d_min: float, corner=(0, 0)):
    """Σ E_j over the K×K kernel centred on texel t0 + corner."""
    half = (k - 1) // 2
    offs = np.arange(k) - half
    ty, tx = np.meshgrid(t0[1] + corner[1] + offs, t0[0] + corner[0] + offs, indexing="ij")
    p, nj, phi, area = _vpls_at(vpls, tx, ty)
    return vpl_irradiance(x, n, p, nj, phi, d_min, area).reshape(-1, 3).sum(0)


def naive4(x, n, vpls, t0, sub, k: int, d_min: float):
    """Four K×K kernels at t0, t0+(1,0), t0+(0,1), t0+(1,1), blended bilinearly (4·K² VPLs)."""
    k0, k1, k2, k3 = (kernel_sum(x, n, vpls, t0, k, d_min, c) for c in ((0, 0), (1, 0), (0, 1), (1, 1)))
    sx, sy = sub
    return (1 - sy) * ((1 - sx) * k0 + sx * k1) + sy * ((1 - sx) * k2 + sx * k3)


def nine_blocks(x, n, vpls, t0, sub, k: int, d_min: float):
    """The talk's nine-block form, written with the blocks themselves: the (K+1)×(K+1) union
    splits into corners B0, B2, B6, B8, edges B1, B7 (top/bottom rows less corners), B3, B5
    (left/right columns less corners) and the centre B4; each VPL is evaluated once and
    IL = (1−sty)·(((1−stx)·(B0+B3) + stx·(B2+B5)) + B1)
       + sty·(((1−stx)·(B6+B3) + stx·(B8+B5)) + B7) + B4   (docs/PIPELINE.md, verbatim)."""
    half = (k - 1) // 2
    offs = np.arange(k + 1) - half
    ty, tx = np.meshgrid(t0[1] + offs, t0[0] + offs, indexing="ij")
    p, nj, phi, area = _vpls_at(vpls, tx, ty)
    e = vpl_irradiance(x, n, p, nj, phi, d_min, area)  # (K+1, K+1, 3), [row, column]
    first, inner, last = slice(0, 1), slice(1, k), slice(k, k + 1)

    def block(rows, cols):
        return e[rows, cols].reshape(-1, 3).sum(0)

    b0, b1, b2 = block(first, first), block(first, inner), block(first, last)
    b3, b4, b5 = block(inner, first), block(inner, inner), block(inner, last)
    b6, b7, b8 = block(last, first), block(last, inner), block(last, last)
    sx, sy = sub
    return ((1 - sy) * (((1 - sx) * (b0 + b3) + sx * (b2 + b5)) + b1)
            + sy * (((1 - sx) * (b6 + b3) + sx * (b8 + b5)) + b7) + b4)


def full_sum(x, n, vpls, d_min: float):
    """Σ E_j over every texel of the map."""
    position, normal, flux = vpls
    live = position[..., 3] != 0
    return vpl_irradiance(x, n, position[live][:, :3], normal[live][:, :3],
                          flux[live][:, :3], d_min, flux[live][:, 3]).sum(0)


def gather(mode: str, gbuffer_position, gbuffer_normal, vpls, clip_from_world, k: int,
           d_min: float, il_scale: float = 1.0, sensitivity: bool = False):
    """The IL buffer (irradiance E, low-res H×W×3) the GPU's indirect pass should produce.

    `vpls`: (position, normal, flux) read back, each S×S×4 (the RSM, or the VPL map that the
    kernel modes gather from); `clip_from_world`: the light's projection (the same for every
    VPL-map level: only the texel space scales). Background receivers (w = 0) get 0.

    With `sensitivity`, also returns how far float32 rounding alone may move each pixel's E:
    Σ_j w_j·`vpl_rounding` (grazing VPLs), plus for the kernel modes the projection's rounding
    δ·(|∂E/∂stx| + |∂E/∂sty|), δ = `anchor_rounding` (the blend is bilinear in (stx, sty),
    so the derivatives are differences of K0…K3). Where E is well-conditioned this stays far
    below 1e-4·E."""
    full_h, full_w = gbuffer_position.shape[:2]
    low_w, low_h = il_size((full_w, full_h), il_scale)
    map_size = vpls[0].shape[0]
    out = np.zeros((low_h, low_w, 3))
    slack = np.zeros((low_h, low_w, 3))
    for qx, qy, x, n in lowres_receivers(gbuffer_position, gbuffer_normal, (low_w, low_h)):
        if mode == "full":
            out[qy, qx] = full_sum(x, n, vpls, d_min)
            if sensitivity:
                position, normal, flux = vpls
                live = position[..., 3] != 0
                slack[qy, qx] = vpl_rounding(x, n, position[live][:, :3], normal[live][:, :3],
                                             flux[live][:, :3], d_min, flux[live][:, 3]).sum(0)
            continue
        t0, sub, valid = kernel_anchor(clip_from_world, map_size, x)
        if not valid:
            continue
        if mode == "kernel":
            out[qy, qx] = nine_blocks(x, n, vpls, t0, sub, k, d_min)
        elif mode == "naive4":
            out[qy, qx] = naive4(x, n, vpls, t0, sub, k, d_min)
        else:
            raise ValueError(f"unknown IL mode {mode!r}")
        if sensitivity:
            k0, k1, k2, k3 = (kernel_sum(x, n, vpls, t0, k, d_min, c)
                              for c in ((0, 0), (1, 0), (0, 1), (1, 1)))
            sx, sy = sub
            dx = (1 - sy) * (k1 - k0) + sy * (k3 - k2)
            dy = (1 - sx) * (k2 - k0) + sx * (k3 - k1)
            slack[qy, qx] = anchor_rounding(clip_from_world, map_size, x) * (np.abs(dx) + np.abs(dy))
            # the union's texels, each with its weight in the blend (both forms agree)
            wx = np.ones(k + 1)
            wx[0], wx[-1] = 1 - sx, sx
            wy = np.ones(k + 1)
            wy[0], wy[-1] = 1 - sy, sy
            offs = np.arange(k + 1) - (k - 1) // 2
            ty, tx = np.meshgrid(t0[1] + offs, t0[0] + offs, indexing="ij")
            p, nj, phi, area = _vpls_at(vpls, tx, ty)
            weights = (wy[:, None] * wx[None, :])[..., None]
            slack[qy, qx] += (weights * vpl_rounding(x, n, p, nj, phi, d_min, area)).reshape(-1, 3).sum(0)
    return (out, slack) if sensitivity else out
