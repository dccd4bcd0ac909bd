"""The scene on the GPU: world-space vertex/index buffers, draw ranges and material bindings.

Transforms are applied on upload so every pass (rasterisation, grid build, ray tests) sees the
same world-space triangles. Mirroring transforms have their winding reversed here, so a single
counter-clockwise front-face convention holds on the GPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import wgpu

from .errors import DeviceLimitError, SceneError
from .layouts import MATERIAL
from .scene import Scene

VERTEX_BUFFERS = [
    {"array_stride": 12, "attributes": [{"shader_location": 0, "format": "float32x3", "offset": 0}]},
    {"array_stride": 12, "attributes": [{"shader_location": 1, "format": "float32x3", "offset": 0}]},
    {"array_stride": 8, "attributes": [{"shader_location": 2, "format": "float32x2", "offset": 0}]},
]


def material_layout(device):
    return device.create_bind_group_layout(label="material", entries=[
        {"binding": 0, "visibility": wgpu.ShaderStage.FRAGMENT, "buffer": {"type": "uniform"}},
        {"binding": 1, "visibility": wgpu.ShaderStage.FRAGMENT,
         "texture": {"sample_type": "float", "view_dimension": "2d"}},
        {"binding": 2, "visibility": wgpu.ShaderStage.FRAGMENT, "sampler": {"type": "filtering"}},
    ])


def frame_uniform_layout(device):
    return device.create_bind_group_layout(label="frame uniforms", entries=[
        {"binding": 0, "visibility": wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT,
         "buffer": {"type": "uniform"}}])


@dataclass
class Draw:
    first_index: int
    index_count: int
    material: int
    double_sided: bool


def world_geometry(scene: Scene):
    """Concatenated world-space positions, normals, uvs, triangle indices and per-mesh ranges."""
    positions, normals, uvs, triangles, draws = [], [], [], [], []
    base = first = 0
    for mesh in scene.meshes:
        tri = mesh.indices.astype(np.int64) + base
        if mesh.flips_winding():
            tri = tri[:, [0, 2, 1]]
        positions.append(mesh.world_positions())
        normals.append(mesh.world_normals())
        uvs.append(mesh.uvs)
        triangles.append(tri)
        material = scene.materials[mesh.material]
        draws.append(Draw(first * 3, len(tri) * 3, mesh.material, material.double_sided))
        base += len(mesh.positions)
        first += len(tri)
    if first == 0:
        raise SceneError(f"scene {scene.name!r} has no triangles to render")
    return (np.concatenate(positions), np.concatenate(normals), np.concatenate(uvs),
            np.concatenate(triangles).astype(np.uint32), draws)


class GpuScene:
    def __init__(self, gpu, scene: Scene, material_bgl):
        self.gpu = gpu
        self.device = device = gpu.device
        self.material_bgl = material_bgl
        self.sampler = device.create_sampler(mag_filter="linear", min_filter="linear",
                                             address_mode_u="repeat", address_mode_v="repeat")
        self._white = self._upload_texture(np.full((1, 1, 4), 255, np.uint8), "white")
        self.materials = [self._material(m) for m in scene.materials]
        self.upload_geometry(scene)

    def upload_geometry(self, scene: Scene):
        positions, normals, uvs, triangles, self.draws = world_geometry(scene)
        top = self.gpu.limit("max-storage-buffer-binding-size")
        if triangles.nbytes > top or positions.nbytes > top:
            raise DeviceLimitError(
                f"scene {scene.name!r}: {len(triangles)} triangles need "
                f"{max(triangles.nbytes, positions.nbytes) >> 20} MiB buffers, beyond this GPU's "
                f"{top >> 20} MiB storage binding limit")
        usage = wgpu.BufferUsage.VERTEX | wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST
        d = self.device
        self.positions = d.create_buffer_with_data(label="positions", data=positions, usage=usage)
        self.normals = d.create_buffer_with_data(label="normals", data=normals, usage=usage)
        self.uvs = d.create_buffer_with_data(label="uvs", data=uvs, usage=usage)
        self.indices = d.create_buffer_with_data(
            label="indices", data=triangles,
            usage=wgpu.BufferUsage.INDEX | wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST)
        self.triangle_count = len(triangles)
        self.vertex_count = len(positions)
        self.world_positions = positions  # kept for the CPU references and the grid's bounds
        self.world_triangles = triangles
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        self.bounds = (lo.astype(np.float64), hi.astype(np.float64))

    def _upload_texture(self, image: np.ndarray, label: str):
        h, w = image.shape[:2]
        tex = self.device.create_texture(
            label=label, size=(w, h, 1), format="rgba8unorm-srgb",
            usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
        self.device.queue.write_texture({"texture": tex}, np.ascontiguousarray(image),
                                        {"bytes_per_row": 4 * w, "rows_per_image": h}, (w, h, 1))
        return tex

    def _material(self, material):
        has_texture = material.texture is not None
        tex = self._upload_texture(material.texture, material.name) if has_texture else self._white
        ubuf = self.device.create_buffer_with_data(
            label=f"material {material.name}",
            data=MATERIAL.pack(base_color=material.base_color, flags=[int(has_texture), 0, 0, 0]),
            usage=wgpu.BufferUsage.UNIFORM)
        return self.device.create_bind_group(layout=self.material_bgl, entries=[
            {"binding": 0, "resource": {"buffer": ubuf, "offset": 0, "size": ubuf.size}},
            {"binding": 1, "resource": tex.create_view()},
            {"binding": 2, "resource": self.sampler}])

    def draw(self, render_pass, pipelines):
        """Issue every mesh's draw; `pipelines` maps double_sided → pipeline (cull none / back)."""
        render_pass.set_vertex_buffer(0, self.positions)
        render_pass.set_vertex_buffer(1, self.normals)
        render_pass.set_vertex_buffer(2, self.uvs)
        render_pass.set_index_buffer(self.indices, wgpu.IndexFormat.uint32)
        for d in self.draws:
            render_pass.set_pipeline(pipelines[d.double_sided])
            render_pass.set_bind_group(1, self.materials[d.material])
            render_pass.draw_indexed(d.index_count, 1, d.first_index, 0, 0)
