"""Numpy mirror of the unshadowed direct light (docs/PIPELINE.md "Radiometry"): the radiance
L = ρ/π · Σ c·I · f(α) · w(d) · max(0, n·l) / r² of G-buffer pixels lit by spot, point and
directional lights with visibility 1 (the lights beyond both budgets: wgsl/direct_batch.wgsl,
direct.wgsl with SHADOWED = false), in float64, from read-back G-buffers. Every formula written
out as the brief and glTF state them, nothing shared with the shaders: f the glTF cone falloff
(1 for point and directional lights), w the range window clamp(1 − (d/range)⁴, 0, 1)²
(common/lighting.wgsl range_window), r² 1 for a directional light."""

from __future__ import annotations

import math

import numpy as np

from ..scene import DirectionalLight, PointLight, SpotLight


def _direction(light) -> np.ndarray:
    d = np.asarray(light.direction, np.float64)
    return d / np.linalg.norm(d)


def light_irradiance(light, x: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(…, 3) irradiance of `light` at points `x` with unit normals `n` (…, 3), unshadowed."""
    radiant = np.asarray(light.radiant_color, np.float64)
    if isinstance(light, DirectionalLight):
        cos_theta = np.maximum(np.sum(n * -_direction(light), -1), 0.0)
        return radiant * cos_theta[..., None]
    if not isinstance(light, (SpotLight, PointLight)):
        raise TypeError(f"no reference for {type(light).__name__}")
    v = np.asarray(light.position, np.float64) - x
    r2 = np.maximum(np.sum(v * v, -1), 1e-12)
    to_light = v / np.sqrt(r2)[..., None]
    falloff = np.ones_like(r2)
    if isinstance(light, SpotLight):
        ci, co = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
        scale = 1 / max(1e-3, ci - co)
        cos_alpha = np.sum(-to_light * _direction(light), -1)
        falloff = np.clip(cos_alpha * scale - co * scale, 0, 1) ** 2
    r = getattr(light, "range", None)
    if r is not None and r > 0 and np.isfinite(r):
        falloff = falloff * np.clip(1 - (r2 / (r * r)) ** 2, 0, 1) ** 2
    cos_theta = np.maximum(np.sum(n * to_light, -1), 0.0)
    return radiant * (falloff * cos_theta / r2)[..., None]


def unshadowed_direct(lights, position: np.ndarray, normal: np.ndarray,
                      albedo: np.ndarray) -> np.ndarray:
    """(h, w, 3) radiance of the G-buffer (read-back gbuffer.position, .normal, .albedo: (h, w,
    4)) lit by `lights` with visibility 1; 0 where no surface was drawn (position.w = 0)."""
    x = position[..., :3].astype(np.float64)
    n = normal[..., :3].astype(np.float64)
    irradiance = sum(light_irradiance(light, x, n) for light in lights)
    out = albedo[..., :3].astype(np.float64) / math.pi * irradiance
    return np.where((position[..., 3] != 0)[..., None], out, 0.0)
