"""What indirect shadows of the second bounce would change (they are not traced: passes/bounce2.py).

    python benchmarks/bounce2_shadows.py cornell|occluder

Renders SCENE at 256² with bounces=2 (default settings), then in numpy traces every segment
from each ¼-res receiver (the gather's) to each secondary VPL against every triangle
(reference/visibility.segment_hits, endpoints lifted 5 mm along the normals), scales the GPU's
upsampled second bounce by each receiver's unblocked fraction (nearest ¼-res pixel), and
measures both against the committed two-bounce reference: energy share (whole, thirds, per
mesh) and rel. RMSE. ~20 s for the Cornell box. docs/FIDELITY.md "Two bounces" quotes it.
"""

from __future__ import annotations

import math
import sys

import numpy as np

LIFT = 0.005  # m, both endpoints along their normals (no self-shadowing)


def main(name: str):
    from wgpu_il.fidelity.bounce2 import load_two_bounce
    from wgpu_il.fidelity.reference import load_reference
    from wgpu_il.reference.indirect import lowres_receivers, vpl_irradiance
    from wgpu_il.reference.visibility import segment_hits
    from wgpu_il.renderer import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene(name)
    ref = load_reference(name)
    two = load_two_bounce(name, scene)["indirect2"]
    renderer = Renderer(256, 256, bounces=2)
    b = renderer.render(scene).buffers
    second = b["gbuffer.albedo"][..., :3] / math.pi * (b["il.upsampled"] - b["bounce2.first"])[..., :3]
    used = b["bounce2.position"][..., 3] != 0
    xj, nj = (b[f"bounce2.{k}"][used][:, :3].astype(float) for k in ("position", "normal"))
    phi, area = b["bounce2.flux"][used][:, :3].astype(float), b["bounce2.flux"][used][:, 3].astype(float)
    gpu_scene = renderer.gpu_scene
    triangles = gpu_scene.world_positions[gpu_scene.world_triangles.astype(np.int64)].astype(float)
    low = (64, 64)
    unblocked = np.ones(low[::-1])
    for qx, qy, x, n in lowres_receivers(b["gbuffer.position"], b["gbuffer.normal"], low):
        light = vpl_irradiance(x, n, xj, nj, phi, 0.0, area).sum(-1)
        seen = light > 0
        if not seen.any():
            continue
        hit, _ = segment_hits(np.broadcast_to(x + LIFT * n, (seen.sum(), 3)),
                              xj[seen] + LIFT * nj[seen], triangles, chunk=4096)
        unblocked[qy, qx] = 1 - light[seen][hit].sum() / light.sum()
    shadowed = second * np.repeat(np.repeat(unblocked, 4, 0), 4, 1)[..., None]
    valid = ref.valid
    rows = np.arange(256)[:, None] * 3 // 256

    def report(what, ours):
        thirds = [float(ours[valid & (rows == k)].sum() / two[valid & (rows == k)].sum())
                  for k in range(3)]
        rmse = float(np.sqrt(((ours - two)[valid] ** 2).sum() / (two[valid] ** 2).sum()))
        meshes = {m.name: round(float(ours[valid & (ref.mesh == k)].sum()
                                      / two[valid & (ref.mesh == k)].sum()), 3)
                  for k, m in enumerate(scene.meshes) if (valid & (ref.mesh == k)).sum() > 50}
        print(f"{name} {what}: share {ours[valid].sum() / two[valid].sum():.3f}, thirds "
              f"{[round(t, 3) for t in thirds]}, rel. RMSE {rmse:.3f}, per mesh {meshes}")

    report("second bounce, unshadowed (as rendered)", second)
    report("second bounce, shadowed (numpy, ¼ res)", shadowed)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "cornell")
