"""Cost of moving one mesh between frames: GpuScene.sync re-transforms the changed mesh on the
CPU and writes only its vertex range (queue.write_buffer), against rebuilding every buffer
(the former behaviour, `upload_geometry` with new buffers).

    .venv/bin/python benchmarks/dynamic_upload.py [--triangles 100000] [--repeat 20]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def grid_mesh(name, triangles: int, shared: bool = True):
    """A wavy sheet of about `triangles` triangles (shared vertices, or 3 per triangle)."""
    from wgpu_il import Mesh

    n = max(1, int(math.sqrt(triangles / 2)))
    u, v = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1))
    p = np.stack([u, 0.05 * np.sin(6 * u) * np.cos(6 * v), v], -1).reshape(-1, 3)
    i = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]
    tri = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3),
                          np.stack([a, c, b], -1).reshape(-1, 3)])
    if not shared:
        p, tri = p[tri].reshape(-1, 3), np.arange(tri.size).reshape(-1, 3)
    return Mesh(name, positions=p, indices=tri)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--triangles", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()

    from wgpu_il import Camera, Scene, SpotLight
    from wgpu_il.gpu.scene import GpuScene
    from wgpu_il.renderer import Renderer

    r = Renderer(64, 48, rsm_size=64, kernel=5)
    print(f"device: {r.gpu.name}; times: median (minimum) of {args.repeat}")
    for shared in (True, False):
        big = grid_mesh("big", args.triangles, shared)
        static = grid_mesh("static", args.triangles, shared)
        static.transform[:3, 3] = (0, -0.5, 0)
        scene = Scene([static, big], cameras=[Camera.look_at((0, 2, 3), (0, 0, 0))],
                      lights=[SpotLight.look_at((0, 3, 0.1), (0, 0, 0), intensity=5.0)])
        r.render(scene, buffers=())  # pipelines, first upload
        gs = r.upload(scene)
        sync_ms, write_ms, frame_ms, static_ms, full_ms = [], [], [], [], []
        for k in range(args.repeat):
            m = np.eye(4)
            m[:3, :3] = [[math.cos(k * 0.1), 0, math.sin(k * 0.1)], [0, 1, 0],
                         [-math.sin(k * 0.1), 0, math.cos(k * 0.1)]]
            scene.set_transform("big", m)
            t0 = time.perf_counter()
            changed = gs.sync(scene)
            sync_ms.append((time.perf_counter() - t0) * 1e3)
            assert changed == [1], changed
            # the queue writes alone (world-space data already computed)
            pos, nrm = big.world_positions(), big.world_normals()
            t0 = time.perf_counter()
            r.device.queue.write_buffer(gs.positions, gs.ranges[1].first_vertex * 12, pos)
            r.device.queue.write_buffer(gs.normals, gs.ranges[1].first_vertex * 12, nrm)
            write_ms.append((time.perf_counter() - t0) * 1e3)
            scene.set_transform("big", m @ np.diag([1, 1, 1.0001, 1]))
            t0 = time.perf_counter()
            r.render(scene, buffers=())
            frame_ms.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            r.render(scene, buffers=())
            static_ms.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            GpuScene(r.gpu, scene, r.material_bgl)  # everything, new buffers (the old way)
            full_ms.append((time.perf_counter() - t0) * 1e3)
        def med(x):  # median (minimum): the minimum is the uncontended cost on a shared CPU
            return f"{np.median(x):.2f} ({np.min(x):.2f})"

        mb = (len(big.positions) * 24) / 2**20
        print(f"{'shared' if shared else 'flat'} vertices: {big.triangle_count} triangles, "
              f"{len(big.positions)} vertices ({mb:.1f} MiB positions+normals) per mesh, "
              f"scene of 2 such meshes")
        print(f"  sync of the one moved mesh (transform + write): {med(sync_ms)} ms  "
              f"[of which queue.write_buffer: {med(write_ms)} ms]")
        print(f"  frame with the mesh moved: {med(frame_ms)} ms; unchanged frame: "
              f"{med(static_ms)} ms")
        print(f"  full rebuild (new GpuScene, both meshes, new buffers): {med(full_ms)} ms")


if __name__ == "__main__":
    main()
