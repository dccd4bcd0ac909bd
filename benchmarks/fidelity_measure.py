"""Fidelity figures of the direct and indirect light on the built-in scenes at 256², until the
path-traced references (wgpu_il.fidelity, reference helper) exist: direct light against an exact
CPU evaluation (ρ/π·c·I·f·cos/r² with visibility ray-cast against every triangle, at the pixel
centres the G-buffer shades), indirect light against the full gather at full resolution with a
fine RSM (one-bounce diffuse, d → 0, without visibility: compared with shadows off).

Measures, edge pixels masked (a pixel counts when its 3×3 neighbours are all surface with the
same normal): relative RMSE sqrt(Σ(a − b)²/Σb²) of the radiance, and the indirect energy share
Σa/Σb per horizontal third of the image.

    .venv/bin/python benchmarks/fidelity_measure.py [cornell occluder] [--size 256]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import wgpu_il
from wgpu_il import Renderer
from wgpu_il.reference.indirect import cone_falloff
from wgpu_il.reference.visibility import segment_hits


def interior_mask(position, normal):
    covered = position[..., 3] != 0
    n = normal[..., :3]
    mask = covered.copy()
    h, w = covered.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shifted_c = np.zeros_like(covered)
            shifted_n = np.zeros_like(n)
            ys, yd = slice(max(dy, 0), h + min(dy, 0)), slice(max(-dy, 0), h + min(-dy, 0))
            xs, xd = slice(max(dx, 0), w + min(dx, 0)), slice(max(-dx, 0), w + min(-dx, 0))
            shifted_c[yd, xd] = covered[ys, xs]
            shifted_n[yd, xd] = n[ys, xs]
            mask &= shifted_c & (np.sum(shifted_n * n, -1) > 0.999)
    return mask


def exact_direct(frame, scene, gpu_scene):
    light = scene.light
    x = frame.buffers["gbuffer.position"][..., :3].astype(float)
    n = frame.buffers["gbuffer.normal"][..., :3].astype(float)
    albedo = frame.buffers["gbuffer.albedo"][..., :3].astype(float)
    covered = frame.buffers["gbuffer.position"][..., 3] != 0
    v = np.asarray(light.position, float) - x
    r2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(np.maximum(r2, 1e-30))[..., None]
    f = cone_falloff(light, np.sum(-to_light * np.asarray(light.direction, float), -1))
    cos = np.maximum(np.sum(n * to_light, -1), 0)
    radiance = albedo / math.pi * np.asarray(light.radiant_color) * (f * cos / np.maximum(r2, 1e-30))[..., None]
    lit = covered & (radiance.sum(-1) > 0)
    tris = gpu_scene.world_positions[gpu_scene.world_triangles].astype(float)
    idx = np.nonzero(lit.ravel())[0]
    p0 = x.reshape(-1, 3)[idx] + 1e-4 * n.reshape(-1, 3)[idx]
    hit, _ = segment_hits(p0, np.broadcast_to(np.asarray(light.position, float), p0.shape), tris)
    vis = np.zeros(lit.size)
    vis[idx] = ~hit
    return radiance * vis.reshape(lit.shape)[..., None]


def rel_rmse(a, b, mask):
    return float(np.sqrt(np.sum((a[mask] - b[mask]) ** 2) / np.sum(b[mask] ** 2)))


def thirds(a, b, mask):
    h = a.shape[0]
    out = []
    for i in range(3):
        rows = slice(h * i // 3, h * (i + 1) // 3)
        m = mask[rows]
        out.append(float(a[rows][m].sum() / max(b[rows][m].sum(), 1e-30)))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*", default=["cornell", "occluder"])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--reference-rsm", type=int, default=256)
    args = ap.parse_args()
    size = args.size
    for name in args.scenes:
        scene = wgpu_il.load_scene(name)
        ref_renderer = Renderer(size, size, il="full", il_scale=1.0, rsm_size=args.reference_rsm)
        reference = ref_renderer.render(scene)
        mask = interior_mask(reference.buffers["gbuffer.position"], reference.buffers["gbuffer.normal"])
        direct_ref = exact_direct(reference, scene, ref_renderer.upload(scene))
        indirect_ref = reference.buffers["indirect"][..., :3].astype(float)
        print(f"{name} {size}²: {mask.sum()} interior pixels; reference indirect = full gather, "
              f"il_scale 1, R = {args.reference_rsm}")
        for label, settings in [
                ("rsm depth as shadow map (before: shadow_map_size=256)", dict(shadow_map_size=256, il="kernel")),
                ("shadow_map_size=1024 (lavapipe default)", dict(shadow_map_size=1024)),
                ("shadow_map_size=2048 (GPU default)", dict(shadow_map_size=2048))]:
            f = Renderer(size, size, **settings).render(scene, buffers=["direct"])
            print(f"  direct, {label}: rel. RMSE {rel_rmse(f.buffers['direct'][..., :3], direct_ref, mask):.4f}")
        for label, settings in [("kernel, d_min 0.05 (before)", dict(il="kernel", d_min=0.05)),
                                ("kernel", dict(il="kernel")),
                                ("hybrid (default)", dict()),
                                ("hybrid, d_min 0.05", dict(d_min=0.05)),
                                ("full, il_scale 0.5", dict(il="full"))]:
            f = Renderer(size, size, **settings).render(scene, buffers=["indirect"])
            a = f.buffers["indirect"][..., :3].astype(float)
            t = thirds(a, indirect_ref, mask)
            print(f"  indirect, {label}: rel. RMSE {rel_rmse(a, indirect_ref, mask):.4f}, energy share "
                  f"by third (top→bottom) {', '.join(f'{x:.3f}' for x in t)}")


if __name__ == "__main__":
    main()
