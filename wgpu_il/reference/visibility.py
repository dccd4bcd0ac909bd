"""Numpy references for indirect shadows (float64, written independently of the WGSL):

- `voxelize`: the (cell, triangle) pairs of a grid, by an exact separating-axis test per
  candidate cell, with each pair's separation margin so tests can tell rounding from bugs;
- `plane_crossings`: where segments cross triangles' planes, and the barycentrics there;
- `segment_hits`: brute-force segment/triangle visibility with a grazing margin per segment;
- `blocked_il`: Σ of the blocked VPL contributions of every low-res pixel, from read-back
  G-buffer and RSM buffers, with the kernel's weights (docs/PIPELINE.md "The smooth kernel");
  `near_group` / `near_stride`: the kernel's texels merged in G×G groups and thinned one in S
  (settings.py near_shadows, passes/blocked.py NEAR_SHADOW_UNITS).
"""

from __future__ import annotations

import numpy as np

# ----------------------------------------------------------------------------- voxelisation


def _axes(tri: np.ndarray) -> np.ndarray:
    """The 13 candidate separating axes of triangles (M, 3, 3) against an axis-aligned box:
    (M, 13, 3) — the box's 3 face normals, the triangle normal, the 9 cross products of the box
    axes with the triangle edges."""
    m = len(tri)
    edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], 1)
    normal = np.cross(edges[:, 0], edges[:, 1])
    box = np.broadcast_to(np.eye(3), (m, 3, 3))
    crosses = np.cross(box[:, :, None, :], edges[:, None, :, :]).reshape(m, 9, 3)
    return np.concatenate([box, normal[:, None], crosses], axis=1)


def triangle_box_separation(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed separation of triangles (M, 3, 3) from boxes [lo, hi] (M, 3): the largest gap
    between their projections over the 13 axes, in metres (> 0 separated, ≤ 0 overlapping or
    touching). Zero-length axes (parallel edges) separate nothing and are skipped."""
    axes = _axes(tri)  # (M, 13, 3)
    length = np.linalg.norm(axes, axis=-1)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    # Unnormalised axes: for coordinates on a binary grid every product here is exact, so a
    # triangle touching a cell face gives a gap of exactly 0; the length only scales the result.
    proj = np.einsum("mak,mvk->mav", axes, tri - centre[:, None, :])  # (M, 13, 3 vertices)
    radius = np.einsum("mak,mk->ma", np.abs(axes), half)
    gap = np.maximum(proj.min(-1) - radius, -radius - proj.max(-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = np.where(length > 0, gap / length, -np.inf)
    return gap.max(axis=1)


def voxelize(points: np.ndarray, triangles: np.ndarray, origin, cell, n: int, tri_ids=None):
    """(cells, triangle ids, margins) of every candidate (cell, triangle) pair within one cell of
    a triangle's bounding box, with margin = the separation from triangle_box_separation in units
    of the smallest cell side; a pair is in the grid when margin ≤ 0. cell = (z·N + y)·N + x."""
    origin, cell = np.asarray(origin, np.float64), np.asarray(cell, np.float64)
    tri_ids = np.arange(len(triangles)) if tri_ids is None else np.asarray(tri_ids)
    v = np.asarray(points, np.float64)[np.asarray(triangles)[tri_ids]]  # (T, 3, 3)
    a = np.clip(np.floor((v.min(1) - origin) / cell).astype(np.int64) - 1, 0, n - 1)
    b = np.clip(np.floor((v.max(1) - origin) / cell).astype(np.int64) + 1, 0, n - 1)
    cells_out, tris_out, margins_out = [], [], []
    for t in range(len(tri_ids)):
        xs, ys, zs = (np.arange(a[t, k], b[t, k] + 1) for k in range(3))
        z, y, x = np.meshgrid(zs, ys, xs, indexing="ij")
        c = np.stack([x.ravel(), y.ravel(), z.ravel()], -1)
        lo = origin + c * cell
        hi = origin + (c + 1) * cell
        gap = triangle_box_separation(np.broadcast_to(v[t], (len(c), 3, 3)), lo, hi)
        cells_out.append((c[:, 2] * n + c[:, 1]) * n + c[:, 0])
        tris_out.append(np.full(len(c), tri_ids[t]))
        margins_out.append(gap / cell.min())
    return (np.concatenate(cells_out), np.concatenate(tris_out), np.concatenate(margins_out))


# ----------------------------------------------------------------------------- visibility


def plane_crossings(p0, p1, tris, chunk: int):
    """Segments p0 → p1 (S, 3) against triangles (T, 3, 3) in float64, the textbook plane form
    rather than Möller–Trumbore, `chunk` segments at a time: (the chunk's first segment, t, u,
    v, valid), each (≤ chunk, T): t the segment parameter where it crosses the triangle's plane,
    (u, v) the crossing's barycentrics along v1 − v0 and v2 − v0, valid where the segment is not
    parallel to the plane and the triangle not degenerate."""
    p0, p1, tris = (np.asarray(a, np.float64) for a in (p0, p1, tris))
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    normal = np.cross(e1, e2)
    nn = np.sum(normal * normal, -1)
    for s in range(0, len(p0), chunk):
        o, d = p0[s:s + chunk, None, :], (p1 - p0)[s:s + chunk, None, :]
        denom = np.einsum("sk,tk->st", d[:, 0], normal)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.einsum("tk,stk->st", normal, v0[None] - o) / denom
            x = o + t[..., None] * d - v0[None]
            u = np.einsum("stk,tk->st", np.cross(x, e2[None]), normal) / nn
            v = np.einsum("stk,tk->st", np.cross(e1[None], x), normal) / nn
        # outside the errstate: the caller runs between the chunks
        yield s, t, u, v, (denom != 0) & np.isfinite(t) & (nn > 0)


def segment_hits(p0: np.ndarray, p1: np.ndarray, tris: np.ndarray, eps_t: float = 1e-4,
                 edge_tol: float = 2e-5, t_tol: float = 2e-5, chunk: int = 2048):
    """Brute force: does segment p0 → p1 (S, 3) hit any triangle (T, 3, 3) at a parameter
    t ∈ (eps_t, 1 − eps_t)? Returns (hit (S,) bool, graze (S,) float).

    graze measures how far the segment is from a decision boundary, normalised so that below 1
    float32 may decide either way: over all triangles, the smaller of (a) the distance of a
    plane crossing within the span to the triangle's boundary, in units of edge_tol metres, and
    (b) for a crossing on (or within edge_tol of) the triangle, the distance of its parameter t
    to eps_t or 1 − eps_t, in units of t_tol. The defaults are ~100 float32 ulps of a metre-sized
    scene (Möller–Trumbore's u, v, t carry a few ulps of error)."""
    p0, p1, tris = (np.asarray(a, np.float64) for a in (p0, p1, tris))
    hit = np.zeros(len(p0), bool)
    graze = np.full(len(p0), np.inf)
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    normal = np.cross(e1, e2)
    area2 = np.sqrt(np.sum(normal * normal, -1))  # |n| = 2·area
    # heights: distance from the edge line where a barycentric is 0 to where it is 1
    with np.errstate(divide="ignore", invalid="ignore"):
        heights = area2[:, None] / np.stack([np.linalg.norm(e2, axis=-1), np.linalg.norm(e1, axis=-1),
                                             np.linalg.norm(e2 - e1, axis=-1)], -1)
    for s, t, u, v, valid in plane_crossings(p0, p1, tris, chunk):
        with np.errstate(divide="ignore", invalid="ignore"):
            w = 1 - u - v
            inside = valid & (u >= 0) & (v >= 0) & (w >= 0)
            hit[s:s + chunk] = np.any(inside & (t > eps_t) & (t < 1 - eps_t), axis=1)
            # signed distance of the crossing to the triangle's boundary: |min| of the three
            # edge distances (inside: the nearest edge; outside: the most violated edge)
            edge = np.abs(np.minimum(np.minimum(u * heights[None, :, 0], v * heights[None, :, 1]),
                                     w * heights[None, :, 2]))
            ends = np.minimum(np.abs(t - eps_t), np.abs(t - (1 - eps_t))) / t_tol
            near_span = valid & (t > eps_t - t_tol) & (t < 1 - eps_t + t_tol)
            near_triangle = valid & (inside | (edge < edge_tol))
            margin = np.minimum(np.where(near_span, edge / edge_tol, np.inf),
                                np.where(near_triangle, ends, np.inf))
        graze[s:s + chunk] = margin.min(axis=1)
    return hit, graze


# ----------------------------------------------------------------------------- blocked IL


def vpl_irradiance(x, n, xj, nj, phi, d_min, area=0.0):
    """docs/PIPELINE.md: E = Φ/π · max(0, nj·ω) · max(0, −n·ω) / max(d² + A/π, d_min²), ω = (x − xj)/d
    (A: the VPL's patch area, docs/VPL_FORM_FACTOR.md)."""
    v = x - xj
    d2 = np.sum(v * v, -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = v / np.sqrt(d2)[..., None]
    cosines = np.maximum(0, np.sum(nj * w, -1)) * np.maximum(0, -np.sum(n * w, -1))
    g = cosines / np.maximum(d2 + np.asarray(area) / np.pi, d_min ** 2)
    g = np.where(d2 > 0, g, 0.0)
    return phi * (g / np.pi)[..., None]


def kernel_texels(light_clip, x, rsm_size: int, kernel: int):
    """Per receiver x (P, 3): the union's (K+1)² texels (P, (K+1)², 2) as (tx, ty), their
    nine-block weights (P, (K+1)²), the sub-texel position (P, 2) and validity (P,)."""
    clip = np.c_[x, np.ones(len(x))] @ np.asarray(light_clip, np.float64).T
    valid = clip[:, 3] > 0
    ndc = clip[:, :2] / np.maximum(clip[:, 3:4], 1e-20)
    texel = np.stack([ndc[:, 0] * 0.5 + 0.5, 0.5 - ndc[:, 1] * 0.5], -1) * rsm_size - 0.5
    texel = np.where(valid[:, None] & np.isfinite(texel), texel, 0.0)  # behind the light: no VPLs
    t0 = np.floor(texel)
    sub = texel - t0
    origin = t0.astype(np.int64) - (kernel - 1) // 2
    j, i = np.meshgrid(np.arange(kernel + 1), np.arange(kernel + 1), indexing="ij")
    ij = np.stack([i.ravel(), j.ravel()], -1)  # row-major over (j, i)

    def weight(k, s):  # first column (row) 1 − s, last s, inner 1
        return np.where(k == 0, 1 - s, np.where(k == kernel, s, 1.0))

    w = weight(ij[None, :, 0], sub[:, None, 0]) * weight(ij[None, :, 1], sub[:, None, 1])
    return origin[:, None, :] + ij[None], w, sub, valid


def _luminance(e):
    return e @ np.array([0.2126, 0.7152, 0.0722])


def near_units(e, ends, kernel: int, group: int) -> dict:
    """The kernel's (K+1)² VPLs (P, (K+1)², ...) as units of group×group texels: per receiver
    and unit (P, U) the summed contribution "e" (P, U, 3) and the segment's far "end" (P, U, 3),
    the contributing texels' ends weighted by luminance(e) (one texel: its own end exactly),
    their "count" and the diagonal of their ends' bounds ("extent"); "row" units a row and
    "unit" the unit of each texel of the union."""
    side = kernel + 1
    row = -(-side // group)
    j, i = np.divmod(np.arange(side * side), side)
    unit = (j // group) * row + i // group  # the union's texels in row-major (j, i) order
    p = len(e)
    live = np.any(e != 0, axis=-1)
    lum = np.where(live, np.maximum(_luminance(e), 1e-30), 0.0)
    ue = np.zeros((p, row * row, 3))
    weighted = np.zeros((p, row * row, 3))
    total = np.zeros((p, row * row))
    count = np.zeros((p, row * row), np.int64)
    single = np.zeros((p, row * row, 3))
    lo = np.full((p, row * row, 3), np.inf)
    hi = np.full((p, row * row, 3), -np.inf)
    for t in range(side * side):
        u = unit[t]
        ue[:, u] += e[:, t]
        weighted[:, u] += lum[:, t, None] * ends[:, t]
        total[:, u] += lum[:, t]
        count[:, u] += live[:, t]
        single[:, u] = np.where(live[:, t, None], ends[:, t], single[:, u])
        lo[:, u] = np.where(live[:, t, None], np.minimum(lo[:, u], ends[:, t]), lo[:, u])
        hi[:, u] = np.where(live[:, t, None], np.maximum(hi[:, u], ends[:, t]), hi[:, u])
    with np.errstate(invalid="ignore", divide="ignore"):
        end = np.where((count > 1)[..., None], weighted / total[..., None], single)
    extent = np.where(count > 1, np.linalg.norm(np.where(count[..., None] > 1, hi - lo, 0.0),
                                                axis=-1), 0.0)
    return {"e": ue, "end": end, "count": count, "extent": extent, "row": row, "unit": unit}


def blocked_il(receivers, normals, rsm_position, rsm_normal, rsm_flux, points, triangles, *,
               mode: str, light_clip=None, kernel: int = 15, d_min: float = 0.01,
               offset: float = 0.0, eps_t: float = 1e-4, near_group: int = 1,
               near_stride: int = 1, near_split: float = 0.0, pixels=None, chunk: int = 64):
    """Σ_j w_j·E_j·[segment j blocked] for receivers (P, 3) with normals (P, 3), VPLs from the
    read-back RSM (R, R, 4) textures, blockers = all `triangles` of `points`.

    mode "kernel" (the kernel's union, as the kernel, naive4 and hybrid gathers trace it) with
    `near_group` G > 1: the union's texels in G×G groups, one segment per group to its
    contribution-weighted centroid, blocking the group's summed contribution; `near_stride`
    S > 1: of the units, those with (ux + uy) % S == (px + py) % S are traced (`pixels`: (P, 2)
    low-res pixel (x, y) of each receiver), the others blocked in the ratio (per channel) of the
    traced ones of the same invocation (`chunk` units each, as passes/blocked.py spreads them);
    `near_split` > 0: a group whose contributing VPLs' ends span (their bounds' diagonal) more
    than near_split × the distance from the lifted receiver to its centroid is traced texel by
    texel.

    Returns a dict: "blocked" (P, 3) with grazing segments counted as unblocked, "ambiguous"
    (P, 3) the contribution of grazing segments (segment_hits' graze < 1: either answer is
    right in float32; thinned: with the share of the untraced ones their ratio moves), "segments"
    (P,) segments traced (units with a non-zero contribution, thinned: traced ones),
    "marginal_segments" (P,) units float32 may find a contribution in or not (every VPL of
    them at a cosine within 1e-4 of 0: coplanar neighbours), "near_texel_edge" (P,) receivers
    whose RSM projection lies within 1e-3 texels of a texel boundary (the GPU's kernel anchor
    may then differ by one texel)."""
    receivers, normals = np.asarray(receivers, np.float64), np.asarray(normals, np.float64)
    rsm = len(rsm_position)
    tris = np.asarray(points, np.float64)[np.asarray(triangles)]
    p = len(receivers)
    if mode == "full":
        ty, tx = np.meshgrid(np.arange(rsm), np.arange(rsm), indexing="ij")
        texels = np.broadcast_to(np.stack([tx.ravel(), ty.ravel()], -1), (p, rsm * rsm, 2))
        weights = np.ones((p, rsm * rsm))
        near = np.zeros(p, bool)
    else:
        texels, weights, sub, valid = kernel_texels(light_clip, receivers, rsm, kernel)
        weights = np.where(valid[:, None], weights, 0.0)
        near = valid & np.any(np.minimum(sub, 1 - sub) < 1e-3, axis=-1)
    inside = np.all((texels >= 0) & (texels < rsm), axis=-1)
    tc = np.clip(texels, 0, rsm - 1)
    xj = rsm_position[tc[..., 1], tc[..., 0]].astype(np.float64)
    nj = rsm_normal[tc[..., 1], tc[..., 0], :3].astype(np.float64)
    phi = rsm_flux[tc[..., 1], tc[..., 0], :3].astype(np.float64)
    area = rsm_flux[tc[..., 1], tc[..., 0], 3].astype(np.float64)
    present = inside & (xj[..., 3] != 0)
    e = weights[..., None] * vpl_irradiance(receivers[:, None], normals[:, None], xj[..., :3],
                                            nj, phi, d_min, area)
    e = np.where(present[..., None], e, 0.0)
    ends = xj[..., :3] + offset * nj
    v = receivers[:, None] - xj[..., :3]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = v / np.linalg.norm(v, axis=-1, keepdims=True)
    cosine = np.minimum(np.sum(nj * w, -1), -np.sum(normals[:, None] * w, -1))
    robust = np.any(e != 0, axis=-1) & (cosine >= 1e-4)
    unsure_texel = present & (weights > 0) & (np.abs(cosine) < 1e-4)
    lifted = receivers + offset * normals
    texel_e, texel_unsure = e, unsure_texel
    split = None
    if mode == "full" or (near_group == 1 and near_stride == 1):
        units, row = ends, None
    else:
        # a unit is robust if one of its VPLs is, unsure if one is and none robust
        robust, unsure_texel = (near_units(np.repeat(a[..., None], 3, -1).astype(float), ends,
                                           kernel, near_group)["e"][..., 0] > 0
                                for a in (robust, unsure_texel))
        u = near_units(e, ends, kernel, near_group)
        e, units, row, unit_of = u["e"], u["end"], u["row"], u["unit"]
        if near_split > 0:
            reach = near_split * np.linalg.norm(units - lifted[:, None], axis=-1)
            split = (u["count"] > 1) & (u["extent"] > reach)
            # float32 may decide a group on the threshold either way: its texels' segments
            borderline = (u["count"] > 1) & (np.abs(u["extent"] - reach) < 1e-4 * reach + 1e-6)
    live = np.any(e > 0, axis=-1)
    u_index = np.arange(e.shape[1])[None]
    if row is not None and near_stride > 1:
        px = np.asarray(pixels)
        phase = (u_index % row + u_index // row) % near_stride
        traced = live & (phase == (px[:, 0:1] + px[:, 1:2]) % near_stride)
    else:
        traced = live
    # the segments: (pixel, unit, contribution, far end) of every traced unit, or of every
    # contributing texel of a traced unit that is split
    if split is None:
        pi, vi = np.nonzero(traced)
        seg_e, seg_end = e[pi, vi], units[pi, vi]
    else:
        mp, mu = np.nonzero(traced & ~split)
        texel_live = np.any(texel_e != 0, axis=-1)
        sp, st = np.nonzero((traced & split)[:, unit_of] & texel_live)
        pi, vi = np.concatenate([mp, sp]), np.concatenate([mu, unit_of[st]])
        seg_e = np.concatenate([e[mp, mu], texel_e[sp, st]])
        seg_end = np.concatenate([units[mp, mu], ends[sp, st]])
    hit, graze = segment_hits(lifted[pi], seg_end, tris, eps_t)
    sure = hit & (graze >= 1)
    unsure = graze < 1
    blocked_unit = np.zeros(e.shape)
    ambiguous_unit = np.zeros(e.shape)
    np.add.at(blocked_unit, (pi[sure], vi[sure]), seg_e[sure])
    np.add.at(ambiguous_unit, (pi[unsure], vi[unsure]), seg_e[unsure])
    blocked, ambiguous = blocked_unit.sum(axis=1), ambiguous_unit.sum(axis=1)
    if row is not None and near_stride > 1:
        # the untraced units of each invocation's chunk, blocked in its traced ones' ratio
        chunks = -(-e.shape[1] // chunk)
        c_of = np.arange(e.shape[1]) // chunk
        t_sum, b_sum, a_sum, skipped = (np.zeros((p, chunks, 3)) for _ in range(4))
        for sums, source, mask in ((t_sum, e, traced), (b_sum, blocked_unit, traced),
                                   (a_sum, ambiguous_unit, traced), (skipped, e, live & ~traced)):
            mp_, mu_ = np.nonzero(mask)
            np.add.at(sums, (mp_, c_of[mu_]), source[mp_, mu_])
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(t_sum > 0, b_sum / t_sum, 0.0)
            moves = np.where(t_sum > 0, a_sum / t_sum, 0.0)
        # a chunk whose traced units include one float32 may find a contribution in or not
        # (marginal, below) may get any ratio: its untraced units' light is ambiguous
        flips = np.zeros((p, chunks))
        fp, fu = np.nonzero((unsure_texel & ~robust) & (phase == (px[:, 0:1] + px[:, 1:2])
                                                         % near_stride))
        np.add.at(flips, (fp, c_of[fu]), 1.0)
        moves = np.where(flips[..., None] > 0, 1.0, moves)
        blocked += (skipped * ratio).sum(axis=1)
        ambiguous += (skipped * moves).sum(axis=1)
    segments = np.bincount(pi, minlength=p)
    # units whose every VPL sees the receiver (or is seen) at a cosine within 1e-4 of 0, which
    # float32 positions decide either way: the GPU may trace them or not
    marginal = (unsure_texel & ~robust).sum(axis=1)
    if split is not None:
        # and in groups traced texel by texel (or that may be), each unsure texel
        marginal = marginal + np.where(borderline & traced, u["count"] - 1, 0).sum(axis=1)
        maybe_split = (traced & (split | borderline))[:, unit_of]
        marginal = marginal + (maybe_split & texel_unsure).sum(axis=1)
    return {"blocked": blocked, "ambiguous": ambiguous, "segments": segments,
            "marginal_segments": marginal, "near_texel_edge": near, "segment_count": len(pi),
            "grazing_segments": int(unsure.sum())}
