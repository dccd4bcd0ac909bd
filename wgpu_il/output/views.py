"""Debug views: every buffer mapped to a displayable sRGB image with a sensible mapping."""

from __future__ import annotations

import math

import numpy as np

from ..frame.readback import VOLUME_BUFFERS


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def to_uint8(x: np.ndarray) -> np.ndarray:
    return (np.clip(x, 0, 1) * 255 + 0.5).astype(np.uint8)


def heat(v: np.ndarray) -> np.ndarray:
    """0..1 → a black-red-yellow-white ramp, for counts and depths."""
    v = np.clip(v, 0, 1)[..., None]
    return np.concatenate([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], -1)


def debug_view(name: str, array: np.ndarray, exposure_ev: float = 0.0) -> np.ndarray:
    """H×W×3 uint8 picture of buffer `name` (H×W×C, or H×W for one channel such as the
    light map's per-texel list lengths)."""
    if array.ndim == 2:
        array = array[..., None]
    a = np.nan_to_num(np.asarray(array, np.float64))
    kind = name.rsplit(".", 1)[-1]
    if array.dtype == np.uint8:
        return array[..., :3]
    if kind == "normal":
        covered = np.linalg.norm(a[..., :3], axis=-1, keepdims=True) > 0
        return to_uint8(np.where(covered, a[..., :3] * 0.5 + 0.5, 0))
    if kind == "position":
        covered = a[..., 3:4] > 0
        p = a[..., :3]
        lo = np.where(covered, p, np.inf).reshape(-1, 3).min(0)
        hi = np.where(covered, p, -np.inf).reshape(-1, 3).max(0)
        span = np.where(np.isfinite(hi - lo) & (hi > lo), hi - lo, 1)
        return to_uint8(np.where(covered, (p - np.where(np.isfinite(lo), lo, 0)) / span, 0))
    if kind == "albedo":
        return to_uint8(srgb_encode(a[..., :3]))
    if kind == "depth" or a.shape[-1] == 1:
        v = a[..., 0]
        finite = v[(v > 0) & (v < 1)] if kind == "depth" else v[v > 0]
        if finite.size:
            v = (v - finite.min()) / max(finite.max() - finite.min(), 1e-30)
        return to_uint8(heat(v))
    # radiance, irradiance and flux: scale to the 99th percentile, then sRGB
    rgb = a[..., :3] * 2.0 ** exposure_ev
    positive = rgb[rgb > 0]
    scale = np.percentile(positive, 99) if positive.size else 1.0
    return to_uint8(srgb_encode(rgb / max(scale, 1e-30)))


def picture(name: str, array: np.ndarray, exposure_ev: float = 0.0) -> np.ndarray:
    """The H×W×3 uint8 picture of a buffer: `output.views.debug_view`, except for 3D cell-count
    volumes (grid.occupancy, N×N×N [z, y, x]), shown as a mosaic of their horizontal slices.
    A volume is known by its name: by its shape alone, a grid of N = 1, 3 or 4 was drawn as an
    N×N image of N channels."""
    if name in VOLUME_BUFFERS and array.ndim == 3:
        return occupancy_mosaic(array)
    return debug_view(name, array, exposure_ev)


def occupancy_mosaic(counts: np.ndarray) -> np.ndarray:
    """Triangles per cell as a heat map (log scale, black = empty): one tile per horizontal
    layer y (bottom layer first, left to right, top to bottom), each seen from above with +X to
    the right and +Z down; tiles separated by grey lines."""
    nz, ny, nx = counts.shape
    c = np.asarray(counts, np.float64)
    top = float(c.max())
    v = np.log1p(c) / math.log1p(top) if top > 0 else c
    cols = math.ceil(math.sqrt(ny))
    rows = math.ceil(ny / cols)
    out = np.full((rows * (nz + 1) + 1, cols * (nx + 1) + 1, 3), 0.2)
    for y in range(ny):
        r, q = divmod(y, cols)
        y0, x0 = 1 + r * (nz + 1), 1 + q * (nx + 1)
        out[y0:y0 + nz, x0:x0 + nx] = heat(v[:, y, :])
    return to_uint8(out)
