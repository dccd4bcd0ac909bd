"""Numpy references for the light map and the occupancy grid (float64, written independently of
the WGSL; shares nothing with wgpu_il.passes but the conventions of docs/PIPELINE.md):

- `lightmap_footprint`: the (texel, triangle) pairs of a light map — each triangle's part in
  front of the near region, projected with the light's clip_from_world, against every candidate
  texel square by an exact 2D separating-axis test — with each pair's separation in texels and
  the exact depth range of the triangle inside the texel's pyramid (homogeneous clipping), the
  triangles that reach into the near region, and each triangle's light-space depth range;
- `segment_hit_params`: every (segment, t) where a segment crosses a triangle (brute force);
- `segment_cells`: the ordered cells of an N³ grid a segment passes through (exact crossing
  parameters), for the occupancy grid's end-cell rule.
"""

from __future__ import annotations

import numpy as np

from .visibility import plane_crossings


def _clip_polygon(v: np.ndarray, w_clip: float | None) -> np.ndarray:
    """Sutherland–Hodgman of one triangle (3, K) whose column 2 is clip w against w ≥ w_clip;
    None keeps the triangle. Returns the polygon (M ≤ 4, K)."""
    if w_clip is None:
        return v
    out = []
    for k in range(3):
        a, b = v[k], v[(k + 1) % 3]
        if a[2] >= w_clip:
            out.append(a)
        if (a[2] >= w_clip) != (b[2] >= w_clip):
            out.append(a + (w_clip - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out).reshape(-1, v.shape[1])


def _clip_halfspace(poly: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman of a convex polygon (M, K) against f ≥ 0, f (M,) linear per vertex."""
    out = []
    for k in range(len(poly)):
        a, b, fa, fb = poly[k], poly[(k + 1) % len(poly)], f[k], f[(k + 1) % len(poly)]
        if fa >= 0:
            out.append(a)
        if (fa >= 0) != (fb >= 0):
            out.append(a + fa / (fa - fb) * (b - a))
    return np.array(out).reshape(-1, poly.shape[1])


def texel_depth_range(poly: np.ndarray, i: int, j: int, size: int):
    """Depth range (min, max) of a polygon given in clip (x, y, w, depth) inside the pyramid of
    texel (i, j) — border texels open outwards — or None when it has no area there."""
    a0, a1 = 2 * i / size - 1, 2 * (i + 1) / size - 1          # NDC x of the texel's columns
    b0, b1 = 1 - 2 * (j + 1) / size, 1 - 2 * j / size           # NDC y of its rows
    planes = []
    if i > 0:
        planes.append(lambda v: v[:, 0] - a0 * v[:, 2])
    if i < size - 1:
        planes.append(lambda v: a1 * v[:, 2] - v[:, 0])
    if j < size - 1:
        planes.append(lambda v: v[:, 1] - b0 * v[:, 2])
    if j > 0:
        planes.append(lambda v: b1 * v[:, 2] - v[:, 1])
    for f in planes:
        poly = _clip_halfspace(poly, f(poly))
        if len(poly) < 3:
            return None
    return float(poly[:, 3].min()), float(poly[:, 3].max())


def _polygon_box_gap(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed separation (max over the separating axes of the normalised gap) of a convex
    polygon (M, 2) from boxes [lo, hi] (C, 2): > 0 separated, ≤ 0 touching or overlapping."""
    gaps = [np.maximum(poly[:, 0].min() - hi[:, 0], lo[:, 0] - poly[:, 0].max()),
            np.maximum(poly[:, 1].min() - hi[:, 1], lo[:, 1] - poly[:, 1].max())]
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    for k in range(len(poly)):
        e = poly[(k + 1) % len(poly)] - poly[k]
        length = np.hypot(*e)
        if length == 0:
            continue
        axis = np.array([-e[1], e[0]]) / length
        p = (poly - 0.0) @ axis  # (M,)
        c = centre @ axis
        r = half @ np.abs(axis)
        gaps.append(np.maximum(p.min() - (c + r), (c - r) - p.max()))
    return np.max(np.stack(gaps), axis=0)


def light_clip(points: np.ndarray, clip_from_world) -> np.ndarray:
    """Clip coordinates (P, 4) of world points with the light's matrix as the GPU holds it (f32)."""
    m = np.asarray(clip_from_world, np.float32).astype(np.float64)
    p = np.asarray(points, np.float64)
    return np.c_[p, np.ones(len(p))] @ m.T


def lightmap_footprint(points, triangles, clip_from_world, size: int, w_near: float | None,
                       depth_plane=None):
    """The exact texel footprint of every triangle in an S×S map over the light's NDC square.

    w_near: the near region's end (spot light; None for a directional light): only the part
    with clip w ≥ w_near is projected. Border texels reach to infinity outwards. Returns a dict:
    "texel" (y·S + x), "triangle", "margin" (separation in texels; ≤ 0: the projection touches the
    texel) for every candidate pair within one texel of a triangle's bounds; "near_w" (T,) the
    smallest clip w of each triangle; "depth" (T, 2) the depth range (depth_plane·(p, 1)) of the
    projected part (NaN when none); "texel_depth" (P, 2) the depth range of the triangle inside
    each touching candidate texel's pyramid (NaN when not touching or without area there)."""
    pts = np.asarray(points, np.float64)
    tris = np.asarray(triangles)
    c = light_clip(pts, clip_from_world)
    depth = None if depth_plane is None else np.c_[pts, np.ones(len(pts))] @ np.asarray(depth_plane, np.float64)
    texels, tri_ids, margins, texel_depth = [], [], [], []
    near_w = np.zeros(len(tris))
    depth_range = np.full((len(tris), 2), np.nan)
    for t, idx in enumerate(tris):
        v = c[idx][:, [0, 1, 3]]
        if depth is not None:
            v = np.c_[v, depth[idx]]
        near_w[t] = v[:, 2].min()
        poly = _clip_polygon(v, w_near)
        if len(poly) == 0:
            continue
        uv = np.stack([(poly[:, 0] / poly[:, 2]) * 0.5 + 0.5,
                       0.5 - (poly[:, 1] / poly[:, 2]) * 0.5], -1) * size
        if depth is not None:
            depth_range[t] = poly[:, 3].min(), poly[:, 3].max()
        lo = np.clip(np.floor(uv.min(0)) - 1, 0, size - 1).astype(int)
        hi = np.clip(np.floor(uv.max(0)) + 1, 0, size - 1).astype(int)
        ys, xs = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        cells = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float64)
        box_lo, box_hi = cells.copy(), cells + 1
        # the border texels stand for everything outside the map
        far_lo, far_hi = uv.min(0) - 1, uv.max(0) + 1
        box_lo = np.where(cells == 0, np.minimum(box_lo, far_lo), box_lo)
        box_hi = np.where(cells == size - 1, np.maximum(box_hi, far_hi), box_hi)
        gap = _polygon_box_gap(uv, box_lo, box_hi)
        texels.append(ys.ravel() * size + xs.ravel())
        tri_ids.append(np.full(len(cells), t))
        margins.append(gap)
        ranges = np.full((len(cells), 2), np.nan)
        if depth is not None:
            for k in np.nonzero(gap <= 0)[0]:
                r = texel_depth_range(poly, int(cells[k, 0]), int(cells[k, 1]), size)
                if r is not None:
                    ranges[k] = r
        texel_depth.append(ranges)
    def cat(a, dt):
        return np.concatenate(a) if a else np.zeros(0, dt)

    return {"texel": cat(texels, np.int64), "triangle": cat(tri_ids, np.int64),
            "margin": cat(margins, np.float64), "near_w": near_w, "depth": depth_range,
            "texel_depth": np.concatenate(texel_depth) if texel_depth else np.zeros((0, 2))}


def segment_hit_params(p0, p1, tris, eps_t: float = 1e-4):
    """Every crossing of segments p0 → p1 (S, 3) with triangles (T, 3, 3) at t ∈ (eps_t, 1 − eps_t):
    (segment index, triangle index, t) arrays, float64 plane/barycentric form."""
    out_s, out_t, out_param = [], [], []
    for s, t, u, v, valid in plane_crossings(p0, p1, tris, 1024):
        with np.errstate(invalid="ignore"):
            hit = valid & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps_t) & (t < 1 - eps_t)
        si, ti = np.nonzero(hit)
        out_s.append(si + s)
        out_t.append(ti)
        out_param.append(t[si, ti])
    return np.concatenate(out_s), np.concatenate(out_t), np.concatenate(out_param)


def segment_cells(p0, p1, origin, cell, n: int):
    """The cells (x, y, z) of an N³ grid the segment p0 → p1 passes through, in order, with the
    parameter interval of each, the segment clipped to the grid box: (cells (M, 3) int, t (M, 2)),
    and whether p0 / p1 lie inside the box."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    origin, cell = np.asarray(origin, np.float64), np.asarray(cell, np.float64)
    d = p1 - p0
    lo, hi = origin, origin + cell * n
    t_enter, t_exit = 0.0, 1.0
    for k in range(3):
        if d[k] == 0:
            if not lo[k] <= p0[k] <= hi[k]:
                return np.zeros((0, 3), int), np.zeros((0, 2)), False, False
            continue
        a, b = sorted(((lo[k] - p0[k]) / d[k], (hi[k] - p0[k]) / d[k]))
        t_enter, t_exit = max(t_enter, a), min(t_exit, b)
    if t_enter > t_exit:
        return np.zeros((0, 3), int), np.zeros((0, 2)), False, False
    ts = [t_enter, t_exit]
    for k in range(3):
        if d[k] != 0:
            planes = origin[k] + cell[k] * np.arange(1, n)
            tk = (planes - p0[k]) / d[k]
            ts += list(tk[(tk > t_enter) & (tk < t_exit)])
    ts = np.unique(ts)
    mids = (ts[:-1] + ts[1:]) / 2 if len(ts) > 1 else ts
    cells = np.clip(np.floor((p0 + mids[:, None] * d - origin) / cell), 0, n - 1).astype(int)
    spans = np.stack([ts[:-1], ts[1:]], -1) if len(ts) > 1 else np.array([[ts[0], ts[0]]])
    keep = np.r_[True, np.any(cells[1:] != cells[:-1], axis=1)]  # zero-length steps merged
    return cells[keep], spans[keep], t_enter <= 0.0, t_exit >= 1.0
