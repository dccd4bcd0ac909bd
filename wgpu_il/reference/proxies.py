"""Proxy blockers in numpy (passes/structures/proxies.py, wgsl/structures/proxies.wgsl): the fit
of one oriented box or ellipsoid per mesh, and segment-against-primitive visibility."""

from __future__ import annotations

import numpy as np

#: thinnest semi-axis, as a fraction of the scene's bounding diagonal: a flat mesh (a floor)
#: becomes a slab 2e-4 of the diagonal thick, thinner than the endpoint lift (5e-4,
#: structures/base.py SHADOW_OFFSET), so that points lifted off it lie outside
MIN_HALF = 1e-4
BOX, ELLIPSOID = 0, 1
KINDS = {"boxes": BOX, "ellipsoids": ELLIPSOID}


def fit(vertices: np.ndarray, kind: int, min_half: float):
    """(centre (3,), A (3, 3): rows axis_i / semi-axis_i) of the primitive fitted to `vertices`
    (V, 3): axes from the vertices' covariance (principal axes). Box: the tightest box in those
    axes. Ellipsoid: the one whose surface has the vertices' second moments (semi-axis
    √(3·variance) along each axis: for a box's 8 corners, its circumscribed ellipsoid),
    centred on the vertices' mean."""
    v = np.asarray(vertices, np.float64)
    mean = v.mean(axis=0)
    cov = np.cov((v - mean).T) if len(v) > 1 else np.zeros((3, 3))
    _, axes = np.linalg.eigh(cov)  # columns: principal axes
    q = (v - mean) @ axes
    if kind == BOX:
        lo, hi = q.min(axis=0), q.max(axis=0)
        centre = mean + axes @ ((lo + hi) / 2)
        half = (hi - lo) / 2
    else:
        centre = mean
        half = np.sqrt(3.0 * (q ** 2).mean(axis=0))
    half = np.maximum(half, min_half)
    return centre, (axes / half).T


def blocks(centre, a, kind, p0, p1) -> np.ndarray:
    """(S,) bool: segments p0 → p1 (S, 3) cross the primitive with both ends outside it."""
    o = (np.asarray(p0, np.float64) - centre) @ a.T
    e = (np.asarray(p1, np.float64) - centre) @ a.T
    d = e - o
    if kind == BOX:
        outside = (np.abs(o).max(1) > 1) & (np.abs(e).max(1) > 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.where(d == 0, 1e-30, d)
            ta, tb = (-1 - o) * inv, (1 - o) * inv
        t_in = np.maximum(np.minimum(ta, tb).max(1), 0)
        t_out = np.minimum(np.maximum(ta, tb).min(1), 1)
        return outside & (t_in <= t_out)
    cc = (o * o).sum(1) - 1
    outside = (cc > 0) & ((e * e).sum(1) > 1)
    aa = np.maximum((d * d).sum(1), 1e-30)
    b = (o * d).sum(1)
    disc = b * b - aa * cc
    t = (-b - np.sqrt(np.maximum(disc, 0))) / aa
    return outside & (disc >= 0) & (t > 0) & (t < 1)


def visibility(prims, p0, p1) -> np.ndarray:
    """(S,) bool: blocked by any of `prims` [(centre, A, kind)]."""
    out = np.zeros(len(p0), bool)
    for centre, a, kind in prims:
        out |= blocks(centre, a, kind, p0, p1)
    return out
