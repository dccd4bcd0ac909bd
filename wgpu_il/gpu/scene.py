"""The scene on the GPU: world-space vertex/index buffers, draw ranges and material bindings.

Transforms are applied on upload so every pass (rasterisation, grid build, ray tests) sees the
same world-space triangles. Mirroring transforms have their winding reversed here, so a single
counter-clockwise front-face convention holds on the GPU.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
import wgpu

from ..core.arrays import freeze
from ..core.limits import check_scene_for_gpu, mib
from ..core.messages import warn
from ..errors import DeviceLimitError, SceneError
from ..lights.kinds import UNIFORM_BYTES
from ..lights.near_plane import NearGeometry
from ..scene import Scene, matrix4, normal_matrix
from .bindings import Group, Sampler, Texture, Uniform
from .layouts import CAMERA, EMISSIVE_NONE, MATERIAL

VERTEX_BUFFERS = [
    {"array_stride": 12, "attributes": [{"shader_location": 0, "format": "float32x3", "offset": 0}]},
    {"array_stride": 12, "attributes": [{"shader_location": 1, "format": "float32x3", "offset": 0}]},
    {"array_stride": 8, "attributes": [{"shader_location": 2, "format": "float32x2", "offset": 0}]},
]

#: render bundles kept per GpuScene (draw_bundled): one per raster pass's pipelines and view
#: slot; 512 covers 85 point lights' six faces for the RSM and the shadow map
MAX_BUNDLES = 512
#: lavapipe (llvmpipe, Mesa 22.3) drops parts of very large triangles: a floor of two triangles
#: ±2e5 m wide rendered whole (camera 3.5 m away), ±5e5 m and ±1e6 m black, and the same floor
#: subdivided into 49,152 triangles rendered at ±1e6 m. On a CPU adapter a scene with a longer
#: triangle edge is warned about (audit 10 #4: a silently black image otherwise)
CPU_MAX_EDGE_M = 1e5

#: group 1 of the scene rasterisation (G-buffer, RSM): one bind group per material
MATERIAL_GROUP = Group((Uniform("material", MATERIAL), Texture("base_color_texture", "filterable"),
                        Sampler("base_color_sampler"), Texture("emissive_texture", "filterable")),
                       "material", visibility=wgpu.ShaderStage.FRAGMENT)
_RASTER = wgpu.ShaderStage.VERTEX | wgpu.ShaderStage.FRAGMENT
#: group 0 of the scene rasterisation: the view it is drawn from (camera for the G-buffer,
#: light for the RSM; the light's struct is its kind's, aliased by `<light>`), slots of the
#: frame's uniforms at dynamic offsets (gpu/uniforms.py)
CAMERA_VIEW = Group((Uniform("camera", CAMERA, dynamic=True),), "camera view", visibility=_RASTER)
LIGHT_VIEW = Group((Uniform("light", "LightUniforms", dynamic=True, size=UNIFORM_BYTES),),
                   "light view", visibility=_RASTER)


def material_layout(device):
    return MATERIAL_GROUP.layout(device)


def frame_uniform_layout(device):
    return CAMERA_VIEW.layout(device)


@dataclass
class Draw:
    first_index: int
    index_count: int
    material: int
    double_sided: bool


@dataclass
class MeshRange:
    """Where one mesh lives in the shared buffers (vertices and triangles, not bytes)."""

    first_vertex: int
    vertex_count: int
    first_triangle: int
    triangle_count: int


def emissive_code(materials, index: int) -> int:
    """The G-buffer's emissive code of material `index` (gpu.layouts.EMISSIVE_NONE: it does not
    emit): 16 bits of the packed texel, so at most 65,534 materials can emit."""
    if not materials[index].emits:
        return EMISSIVE_NONE
    if index + 1 >= EMISSIVE_NONE:
        raise SceneError(f"material {materials[index].name!r} (number {index}) emits light, but "
                         f"only the first {EMISSIVE_NONE - 1} materials can: reorder or merge "
                         "materials")
    return index + 1


def emission_table(materials) -> np.ndarray:
    """One vec4f per material, which the composite reads at the G-buffer's emissive code − 1:
    rgb = emissive × strength (W/(sr·m²)), w = 1 when it is multiplied by the emissive texture's
    texel (gbuffer.emissive_texel). Never empty (a storage binding needs one element)."""
    table = np.zeros((max(1, len(materials)), 4), np.float32)
    for i, m in enumerate(materials):
        table[i, :3] = m.emissive_radiance
        table[i, 3] = float(m.emits and m.emissive_texture is not None)
    return table


def _mesh_triangles(mesh, base: int) -> np.ndarray:
    tri = mesh.indices.astype(np.int64) + base
    return tri[:, [0, 2, 1]] if mesh.flips_winding() else tri  # Fortran-ordered when swapped


def world_attributes(mesh) -> tuple[np.ndarray, np.ndarray]:
    """World-space float32 positions and unit normals of `mesh` (what Mesh.world_positions /
    world_normals give, with fewer temporaries: this runs for every moved mesh every frame).
    Both the full upload and the per-mesh update use it, so a mesh moved back to where it was
    gets bit-identical vertices."""
    # checked here too (GpuScene.sync checks a moved mesh first, but a tool may call this
    # directly): an assigned 3×3 rotation ended in an IndexError below
    m = matrix4(mesh.transform, f"mesh {mesh.name!r}: transform")
    positions = mesh.positions @ m[:3, :3].T  # float32 @ float64: computed in float64
    positions += m[:3, 3]
    # (M⁻¹)ᵀ applied to row vectors; defined for zero-scale nodes too (scene.normal_matrix)
    normals = mesh.normals @ normal_matrix(m[:3, :3]).T
    length = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    normals *= (1.0 / np.maximum(length, 1e-30))[:, None]
    return positions.astype(np.float32), normals.astype(np.float32)


def world_geometry(scene: Scene):
    """Concatenated world-space positions, normals, uvs, triangle indices and per-mesh ranges."""
    positions, normals, uvs, triangles, draws = [], [], [], [], []
    base = first = 0
    for mesh in scene.meshes:
        tri = _mesh_triangles(mesh, base)
        p, n = world_attributes(mesh)
        positions.append(p)
        normals.append(n)
        uvs.append(mesh.uvs)
        triangles.append(tri)
        material = scene.materials[mesh.material]
        draws.append(Draw(first * 3, len(tri) * 3, mesh.material, material.double_sided))
        base += len(mesh.positions)
        first += len(tri)
    if first == 0:
        raise SceneError(f"scene {scene.name!r} has no triangles to render")
    # C order, which the upload needs: np.concatenate keeps its inputs' layout when all are
    # Fortran-ordered (a scene of only mirrored meshes: "memoryview: casts are restricted to
    # C-contiguous views"), and so does astype
    p, n, uv, tri = (np.ascontiguousarray(np.concatenate(parts))
                     for parts in (positions, normals, uvs, triangles))
    return p, n, uv, tri.astype(np.uint32), draws


def warn_of_huge_triangles(scene: Scene, positions: np.ndarray, triangles: np.ndarray):
    """Warn where lavapipe would drop parts of the scene's triangles (CPU_MAX_EDGE_M)."""
    if float(np.max(positions.max(axis=0) - positions.min(axis=0))) <= CPU_MAX_EDGE_M:
        return  # no edge can be longer than the scene's box (what nearly every scene takes)
    corners = positions[triangles]  # T×3×3
    longest = float(np.max(np.abs(corners - np.roll(corners, 1, axis=1)).max(axis=2), initial=0))
    if longest > CPU_MAX_EDGE_M:
        warn(f"scene {scene.name!r} has triangles with edges up to {longest:.3g} m: "
             f"lavapipe (llvmpipe) drops parts of triangles this large (a 1e6 m floor "
             f"of two triangles rendered black); subdivide them to under "
             f"{CPU_MAX_EDGE_M:g} m (e.g. trimesh's subdivide_to_size), or render on "
             "a GPU")


def _structure_key(scene: Scene) -> tuple:
    """What forces a full re-upload: the mesh list, their arrays (by identity) or materials.
    Arrays are compared by identity: assign new arrays to a Mesh rather than editing them in
    place (or call `GpuScene.upload_geometry`)."""
    materials = scene.materials
    try:
        return [(id(m), id(m.positions), id(m.normals), id(m.uvs), id(m.indices),
                 len(m.positions), len(m.indices), m.material, materials[m.material].double_sided)
                for m in scene.meshes]
    except (IndexError, TypeError, AttributeError):
        # a material index (or array) the Python API assigned that no upload has: a key that
        # differs, so that GpuScene.sync's check names it before anything is uploaded
        return None


def material_key(materials) -> tuple:
    """What the GPU copy holds of the materials (its material bind groups, emission table and
    emissive VPLs): factors, strength, sides, textures by identity (assign a new image rather
    than editing one in place). Renderer.upload compares it every frame: 29 µs for the atrium's 7 (lavapipe machine)."""
    try:
        return tuple((np.asarray(m.base_color, np.float32).tobytes(),
                      np.asarray(m.emissive, np.float32).tobytes(), float(m.emissive_strength),
                      bool(m.double_sided), id(m.texture), id(m.emissive_texture))
                     for m in materials)
    except (TypeError, ValueError):
        # a value the Python API assigned that is no number ("red"): a key no upload has, so
        # that Renderer.upload checks the materials (core.numeric.check_material names it)
        return None


#: GpuScene versions, unique across every GpuScene of the process: passes key what they derive
#: from the geometry on (id(gpu_scene), version), and a new GpuScene may reuse a freed one's id
_versions = itertools.count(1)


@dataclass
class UploadStats:
    """What the last `sync` / `upload_geometry` sent to the GPU."""

    full: bool = False  # True: every buffer was (re)written
    meshes: int = 0  # meshes whose vertex ranges were written
    bytes: int = 0
    cpu_ms: float = 0.0  # CPU time: world-space transform plus the queue writes


class GpuScene:
    """World-space geometry of a Scene in four shared buffers (positions, normals, uvs,
    indices), one contiguous range per mesh.

    `sync(scene)` brings the buffers up to date between frames: meshes whose `transform`
    changed are transformed on the CPU and written into their own ranges with
    `queue.write_buffer` (the buffers, and any bind group on them, stay); a change of the mesh
    list, of a mesh's arrays (by identity) or of its material rebuilds everything, reusing
    the buffers when the sizes match. `version` increases with every geometry change, so a
    pass that derives data from the geometry (a grid, a BVH) knows when to rebuild it.
    """

    def __init__(self, gpu, scene: Scene, material_bgl):
        check_scene_for_gpu(scene, gpu)  # textures and sizes past the GPU's limits: one line
        self.gpu = gpu
        self.device = device = gpu.device
        self.material_bgl = material_bgl
        self.sampler = device.create_sampler(mag_filter="linear", min_filter="linear",
                                             address_mode_u="repeat", address_mode_v="repeat")
        self._white = self._upload_texture(np.full((1, 1, 4), 255, np.uint8), "white")
        self.materials = [self._material(scene.materials, i) for i in range(len(scene.materials))]
        #: the G-buffer draws the emissive texture's texel into a second target (gbuffer.py)
        self.emissive_textured = any(m.emits and m.emissive_texture is not None
                                     for m in scene.materials)
        self.emits = any(m.emits for m in scene.materials)
        self.emission = device.create_buffer_with_data(
            label="emission", data=emission_table(scene.materials),
            usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST)
        self.positions = self.normals = self.uvs = self.indices = None
        self.version = 0
        #: the light views' near planes from these triangles (lights/near_plane.py)
        self.near_geometry = NearGeometry(self)
        self.material_key = material_key(scene.materials)
        self.last_upload = UploadStats()
        self._bundles = {}  # (id(pipelines), view offset) → (what the bundle was recorded from, render bundle)
        self.upload_geometry(scene)

    # -- keeping the GPU copy current ----------------------------------------------------------

    def sync(self, scene: Scene, check_all=None, check_moved=None) -> list[int]:
        """Upload what changed since the last call; returns the indices of the meshes written
        (empty when nothing changed). `check_all(scene)` before a full upload, `check_moved(mesh)`
        before a moved mesh's (the renderer's numeric checks: before, not after, so that what
        the Python API assigned since is refused by name rather than failing in the upload:
        a mesh's material set to 7 ended in "list index out of range", a list assigned as its
        transform or uvs in a TypeError or "Invalid data_length")."""
        if _structure_key(scene) != self._structure:
            if check_all is not None:
                check_all(scene)
            self.upload_geometry(scene)
            return list(range(len(scene.meshes)))
        transforms = [np.asarray(m.transform).tobytes() for m in scene.meshes]
        # compared as one list first: a still scene (most frames) makes no per-mesh test
        changed = ([] if transforms == self._transforms else
                   [i for i, raw in enumerate(transforms) if raw != self._transforms[i]])
        if changed:
            for i in changed if check_moved is not None else ():
                check_moved(scene.meshes[i])
            self.update_meshes(scene, changed)
        else:
            self.last_upload = UploadStats()
        return changed

    def update_meshes(self, scene: Scene, changed) -> None:
        """Re-transform the meshes `changed` (indices into scene.meshes) and write only their
        vertex ranges (and, when a transform starts or stops mirroring, their index range)."""
        t0 = time.perf_counter()
        queue, nbytes = self.device.queue, 0
        for i in changed:
            mesh, r = scene.meshes[i], self.ranges[i]
            self._transforms[i] = np.asarray(mesh.transform).tobytes()
            if r.vertex_count == 0:
                continue
            positions, normals = world_attributes(mesh)
            queue.write_buffer(self.positions, r.first_vertex * 12, positions)
            queue.write_buffer(self.normals, r.first_vertex * 12, normals)
            nbytes += positions.nbytes + normals.nbytes
            self.world_positions[r.first_vertex:r.first_vertex + r.vertex_count] = positions
            self._mesh_bounds[i] = (positions.min(axis=0), positions.max(axis=0))
            flipped = mesh.flips_winding()
            if flipped != self._flipped[i] and r.triangle_count:
                tri = np.ascontiguousarray(_mesh_triangles(mesh, r.first_vertex), np.uint32)
                queue.write_buffer(self.indices, r.first_triangle * 12, tri)
                self.world_triangles[r.first_triangle:r.first_triangle + r.triangle_count] = tri
                nbytes += tri.nbytes
            self._flipped[i] = flipped
        self._update_bounds()
        self.version = next(_versions)
        for i in changed:
            self.mesh_versions[i] = self.version
        self.last_upload = UploadStats(False, len(changed), nbytes,
                                       (time.perf_counter() - t0) * 1e3)

    def upload_geometry(self, scene: Scene):
        """Write every mesh: into the existing buffers when their sizes still fit exactly,
        else into new ones."""
        t0 = time.perf_counter()
        positions, normals, uvs, triangles, self.draws = world_geometry(scene)
        top = self.gpu.limit("max-storage-buffer-binding-size")
        if triangles.nbytes > top or positions.nbytes > top:
            need = max(triangles.nbytes, positions.nbytes)
            raise DeviceLimitError(
                f"scene {scene.name!r}: {len(triangles)} triangles need {mib(need)} buffers, "
                f"beyond this GPU's {mib(top)} storage binding limit: decimate "
                f"it to under {len(triangles) * top // need} triangles (e.g. trimesh's "
                "simplify_quadric_decimation) or render on a GPU with a larger limit")
        reuse = (self.positions is not None and self.positions.size == positions.nbytes
                 and self.indices.size == triangles.nbytes)
        if reuse:
            queue = self.device.queue
            for buffer, data in ((self.positions, positions), (self.normals, normals),
                                 (self.uvs, uvs), (self.indices, triangles)):
                queue.write_buffer(buffer, 0, data)
        else:
            # COPY_DST: moved meshes are written in place; COPY_SRC: tests and tools read back
            copy = wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.COPY_SRC
            usage = wgpu.BufferUsage.VERTEX | wgpu.BufferUsage.STORAGE | copy
            d = self.device
            self.positions = d.create_buffer_with_data(label="positions", data=positions, usage=usage)
            self.normals = d.create_buffer_with_data(label="normals", data=normals, usage=usage)
            self.uvs = d.create_buffer_with_data(label="uvs", data=uvs, usage=usage)
            self.indices = d.create_buffer_with_data(
                label="indices", data=triangles,
                usage=wgpu.BufferUsage.INDEX | wgpu.BufferUsage.STORAGE | copy)
        if self.gpu.info.get("adapter_type") == "CPU":
            warn_of_huge_triangles(scene, positions, triangles)
        self.triangle_count = len(triangles)
        self.vertex_count = len(positions)
        self.world_positions = positions  # kept for the CPU references and the grid's bounds
        self.world_triangles = triangles
        self.ranges, vertex, triangle = [], 0, 0
        for m in scene.meshes:
            self.ranges.append(MeshRange(vertex, len(m.positions), triangle, len(m.indices)))
            vertex, triangle = vertex + len(m.positions), triangle + len(m.indices)
        self._structure = _structure_key(scene)
        # the upload compares a mesh's arrays and a material's textures by identity (hashing
        # them every frame would cost more than the frame): read-only, an edit in place fails
        # at its line instead of rendering the old geometry. A Mesh's own arrays are read-only
        # since it was made (core.arrays.own_array); this covers what bypassed it (object.__setattr__)
        for m in scene.meshes:
            freeze(m.positions, m.normals, m.uvs, m.indices)
        self._transforms = [np.asarray(m.transform).tobytes() for m in scene.meshes]
        self._flipped = [m.flips_winding() for m in scene.meshes]
        self._mesh_bounds = [
            (positions[r.first_vertex:r.first_vertex + r.vertex_count].min(axis=0),
             positions[r.first_vertex:r.first_vertex + r.vertex_count].max(axis=0))
            if r.vertex_count else None for r in self.ranges]
        self._update_bounds()
        self.version = next(_versions)
        #: per mesh, the `version` at which its vertices were last written (lights/near_plane.py
        #: keeps per-triangle boxes until it changes)
        self.mesh_versions = [self.version] * len(scene.meshes)
        nbytes = positions.nbytes + normals.nbytes + uvs.nbytes + triangles.nbytes
        self.last_upload = UploadStats(True, len(scene.meshes), nbytes,
                                       (time.perf_counter() - t0) * 1e3)

    @property
    def mesh_bounds(self) -> list:
        """Per mesh, its world-space (lo, hi) box, or None for a mesh without vertices."""
        return self._mesh_bounds

    def _update_bounds(self):
        boxes = [b for b in self._mesh_bounds if b is not None]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        self.bounds = (lo.astype(np.float64), hi.astype(np.float64))

    def _upload_texture(self, image: np.ndarray, label: str):
        freeze(image)
        h, w = image.shape[:2]
        tex = self.device.create_texture(
            label=label, size=(w, h, 1), format="rgba8unorm-srgb",
            usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
        self.device.queue.write_texture({"texture": tex}, np.ascontiguousarray(image),
                                        {"bytes_per_row": 4 * w, "rows_per_image": h}, (w, h, 1))
        return tex

    def _material(self, materials, index: int):
        material = materials[index]
        has_texture = material.texture is not None
        tex = self._upload_texture(material.texture, material.name) if has_texture else self._white
        emissive_textured = material.emits and material.emissive_texture is not None
        emissive_tex = (self._upload_texture(material.emissive_texture, f"{material.name} emissive")
                        if emissive_textured else self._white)
        flags = [int(has_texture), emissive_code(materials, index), int(emissive_textured), 0]
        ubuf = self.device.create_buffer_with_data(
            label=f"material {material.name}",
            data=MATERIAL.pack(base_color=material.base_color, flags=flags),
            usage=wgpu.BufferUsage.UNIFORM)
        return MATERIAL_GROUP.bind_group(self.device, {
            "material": ubuf, "base_color_texture": tex.create_view(),
            "base_color_sampler": self.sampler, "emissive_texture": emissive_tex.create_view()})

    def draw_bundled(self, render_pass, pipelines, view_group, color_formats,
                     depth_format: str = "depth32float", view_offset: int | None = None):
        """draw() with `view_group` as group 0 (`view_offset`: its dynamic uniform's slot),
        from a render bundle recorded once and replayed while the pass's pipelines, the view
        group, its offset and the geometry buffers stay the same (moved meshes are written into
        the same buffers, so the bundle stays valid): one call instead of 3 per mesh plus 5
        (the Python side of a frame is mostly such calls). One bundle is kept per (pipelines,
        offset): the light views of a frame (a point light's six faces) each keep theirs."""
        key = (pipelines, view_group, self.positions, self.normals, self.uvs, self.indices,
               self.draws, self.materials)
        slot = (id(pipelines), view_offset)
        cached = self._bundles.get(slot)
        if cached is None or any(a is not b for a, b in zip(cached[0], key)):
            if len(self._bundles) >= MAX_BUNDLES:
                self._bundles.clear()  # offsets of views gone (fewer lights): start over
            encoder = self.device.create_render_bundle_encoder(
                label="scene draws", color_formats=list(color_formats),
                depth_stencil_format=depth_format)
            encoder.set_bind_group(0, view_group, () if view_offset is None else (view_offset,))
            self.draw(encoder, pipelines)
            cached = self._bundles[slot] = (key, encoder.finish())
        render_pass.execute_bundles([cached[1]])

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
