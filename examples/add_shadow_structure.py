"""Adding an indirect-shadow structure: one Python module (this file), one WGSL file
(boxed_brute.wgsl, next to it) and one registry line (`register(BoxedBrutePass)` below).

The toy structure "boxed-brute" is brute force with one bounding box per blocker mesh: a
segment tests a mesh's triangles only when it passes through the mesh's box. It is exact (a
hit lies inside its mesh's box), so it must give brute force's blocked IL; it tests fewer
triangles whenever meshes are spread out.

    python examples/add_shadow_structure.py [WIDTH HEIGHT]

renders the Cornell box with shadows="boxed-brute" and with shadows="brute" and prints how far
apart the two blocked-IL buffers are (0) and the triangle tests per segment of each.

How it is tested: tests/test_example_structure.py imports this file, renders with the new
structure on lavapipe and checks its answers against brute force, in the frame and segment by
segment (blocked.trace_segments).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import wgpu

from wgpu_il.gpu import resources as g
from wgpu_il.gpu.bindings import Storage
from wgpu_il.gpu.layouts import GRID_PARAMS
from wgpu_il.passes.structures import register
from wgpu_il.passes.structures.base import BRUTE_BINDINGS, ShadowStructure, scene_offset


class BoxedBrutePass(ShadowStructure):
    mode = "boxed-brute"              # the `shadows` setting that selects it
    name = None                       # nothing to build on the GPU: boxes come from the CPU
    label = "boxed-brute"
    trace_shader = Path(__file__).resolve().with_name("boxed_brute.wgsl")
    #: brute force's bindings (grid uniform, positions, indices, blocker_ranges: here one range
    #: per mesh, not merged) plus the mesh boxes
    trace_bindings = BRUTE_BINDINGS + (Storage("mesh_boxes", "array<vec4f>"),)
    loop_advice = "Use shadows='grid', or fewer shadow_blockers"

    def __init__(self, gpu, storage_limit: int | None = None):
        self.gpu = gpu
        self.device = gpu.device
        self.max_groups = gpu.limit("max-compute-workgroups-per-dimension")
        self.params = g.uniform_buffer(self.device, GRID_PARAMS, "boxed-brute params")
        self.ranges = self.boxes = None
        self.setup = None
        self._geometry = None
        self._key = None

    def prepare_frame(self, ctx):
        scene, gpu_scene, blockers = ctx.scene, ctx.gpu_scene, ctx.settings.shadow_blockers
        key = (id(gpu_scene), gpu_scene.version, blockers)
        if key != self._key:  # boxes follow the geometry (moving meshes change the version)
            names = [m.name for m in scene.meshes]
            ranges, boxes = [], []
            for mesh_index, draw in enumerate(gpu_scene.draws):  # one draw per mesh
                if draw.index_count and (blockers is None or names[mesh_index] in blockers):
                    first, count = draw.first_index // 3, draw.index_count // 3
                    v = gpu_scene.world_positions[gpu_scene.world_triangles[first:first + count]]
                    v = v.reshape(-1, 3)
                    ranges.append([first, count])
                    boxes += [[*v.min(0), 0.0], [*v.max(0), 0.0]]
            ranges = np.array(ranges or [[0, 0]], np.uint32)
            boxes = np.array(boxes or [[0.0] * 4] * 2, np.float32)
            storage = wgpu.BufferUsage.STORAGE
            self.ranges = self.device.create_buffer_with_data(data=ranges, usage=storage)
            self.boxes = self.device.create_buffer_with_data(data=boxes, usage=storage)
            self.setup = dict(meshes=len(ranges), triangles=int(ranges[:, 1].sum()))
            self._key = key
        self._geometry = (gpu_scene.positions, gpu_scene.indices)
        self.offset_m = scene_offset(gpu_scene)
        self.write_params()

    @property
    def offset(self) -> float:
        return self.offset_m

    def write_params(self):
        s = self.setup
        self.device.queue.write_buffer(self.params, 0, GRID_PARAMS.pack(
            origin=[0.0, 0.0, 0.0, self.offset_m], cell=[0.0] * 4, inv_cell=[0.0] * 4,
            dims=[0, 0, s["triangles"], 0], walk=[0, s["meshes"], 0, 0]))

    def trace_resources(self) -> dict:
        positions, indices = self._geometry
        return {"grid": self.params, "positions": positions, "indices": indices,
                "blocker_ranges": self.ranges, "mesh_boxes": self.boxes}

    def stats(self) -> dict:
        return {"boxed_meshes": self.setup["meshes"]}

    def memory_bytes(self) -> int:
        return sum(int(b.size) for b in (self.params, self.ranges, self.boxes))


register(BoxedBrutePass)  # the one registry line: now shadows="boxed-brute" is a valid setting


def main(width: int = 96, height: int = 80):
    from wgpu_il import Renderer, load_scene

    scene = load_scene("cornell")
    kw = dict(il="kernel", rsm_size=64, kernel=7, vpl_level=1, shadow_scale=0.5)
    out = {}
    for mode in ("boxed-brute", "brute"):
        frame = Renderer(width, height, shadows=mode, **kw).render(
            scene, buffers=["shadow.blocked_lowres"])
        out[mode] = frame
        print(f"{mode}: {frame.stats['segments_traced']} segments, "
              f"{frame.stats['mean_triangle_tests']:.1f} triangle tests per segment")
    a = out["boxed-brute"].buffers["shadow.blocked_lowres"][..., :3]
    b = out["brute"].buffers["shadow.blocked_lowres"][..., :3]
    print(f"max |boxed-brute − brute| = {np.abs(a - b).max():.3g} (Σ blocked {b.sum():.4f})")
    return out


if __name__ == "__main__":
    from wgpu_il.cli.script import run_with_arguments, whole

    run_with_arguments(main, whole(1), whole(1))  # bad input: one line, exit status 1
