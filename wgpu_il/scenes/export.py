"""Writing a Scene as a standard glTF 2.0 file (.gltf with an embedded buffer, or .glb).

The output is meant for other tools as much as for `load_scene`: materials are written as
non-metallic (glTF's default metallicFactor is 1, which would turn our diffuse albedo into a
black metal in any PBR viewer), emission is emissiveFactor in [0, 1] (the spec's range) times
KHR_materials_emissive_strength for the rest, lights use KHR_lights_punctual, and every node
carries its transform as a `matrix`.
"""

from __future__ import annotations

import base64
import io
import json
import os
import struct
from pathlib import Path

import numpy as np

from ..core.arguments import check_scene_argument
from ..errors import SceneError
from ..output.files import OutputError, save_bytes, written_path
from ..scene import Camera, DirectionalLight, PointLight, Scene, SpotLight, look_at_matrix
from .cameras import unique_camera_names
from .gltf_extensions import EMISSIVE_STRENGTH

_FLOAT, _UINT32 = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def export_gltf(scene: Scene, path) -> Path:
    """Write `scene` to `path` (.gltf: JSON with a base64 buffer; .glb: binary) atomically."""
    # the arguments' types in one line, as Renderer.render's: a scene's name ("cornell") was
    # "'str' object has no attribute 'name'", a path of None a TypeError from pathlib
    check_scene_argument(scene, "export_gltf()")
    if not isinstance(path, (str, os.PathLike)):
        raise SceneError(f"export_gltf() writes to a path (a str or Path), got "
                         f"{type(path).__name__}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb"):
        raise SceneError(f"cannot export to '{path}': the file name must end in .gltf or .glb")
    doc, blob = _GltfBuilder(scene).build()
    if suffix == ".glb":
        data = _glb_bytes(doc, blob)
    else:
        if blob:
            doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                        + base64.b64encode(blob).decode("ascii"))
        data = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    _write_atomically(path, data)
    return path


def _gltf_matrix(m: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(m, np.float64).T.reshape(-1)]  # column-major


class _GltfBuilder:
    """Collects the JSON arrays and one binary buffer; `build()` returns (doc, bytes)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0", "generator": "wgpu_il.gltf_export"},
                    "scene": 0, "scenes": [{"name": scene.name, "nodes": []}], "nodes": [],
                    "bufferViews": [], "accessors": []}

    def build(self):
        self._materials()
        # Loaded glTF scenes keep their node hierarchy: write it (same node indices, so the
        # animations' channels stay valid), with what hangs on each node.
        self._attached: dict[int, tuple[int, np.ndarray]] = {}  # id(obj) → (node, node world)
        if self.scene.nodes:
            self._hierarchy()
        for mesh in self.scene.meshes:
            if id(mesh) not in self._attached:
                self._mesh(mesh)
        names = unique_camera_names((cam.name, i) for i, cam in enumerate(self.scene.cameras))
        for i, (cam, name) in enumerate(zip(self.scene.cameras, names)):
            self._camera(i, cam, name)
        if self.scene.lights:
            self._lights()
        if self.scene.animations:
            self._animations()
        if self.blob:
            self.doc["buffers"] = [{"byteLength": len(self.blob)}]
        # glTF forbids empty arrays: drop whatever stayed empty.
        doc = {k: v for k, v in self.doc.items() if v != []}
        return doc, bytes(self.blob)

    # --- binary data

    def _view(self, data: bytes, target: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)  # float32/uint32 accessors need 4-byte alignment
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob += data
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def _accessor(self, array: np.ndarray, component: int, kind: str, target: int,
                  min_max: bool = False) -> int:
        dtype = np.float32 if component == _FLOAT else np.uint32
        a = np.ascontiguousarray(array, dtype)
        acc = {"bufferView": self._view(a.astype(a.dtype.newbyteorder("<")).tobytes(), target),
               "componentType": component, "count": len(a), "type": kind}
        if min_max:  # required for POSITION (glTF 3.7.2.1)
            acc["min"] = [float(v) for v in a.min(axis=0)]
            acc["max"] = [float(v) for v in a.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def _node(self, node: dict, parent: int | None = None) -> int:
        """Add a node: a root of the scene, or a child of `parent`."""
        self.doc["nodes"].append(node)
        index = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(index)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(index)
        return index

    def _attach(self, obj, node: dict) -> int:
        """A node for `obj`: a root, or (for objects of the hierarchy) a child of its node with
        the local matrix that keeps its world pose."""
        pose = np.asarray(node.pop("world"), np.float64)
        if id(obj) not in self._attached:
            return self._node(node)
        parent, world = self._attached[id(obj)]
        local = np.linalg.inv(world) @ pose
        node["matrix"] = _gltf_matrix(local)
        return self._node(node, parent)

    # --- content

    def _materials(self):
        self.doc["materials"], self.doc["textures"], self.doc["images"] = [], [], []
        for mat in self.scene.materials:
            pbr = {"baseColorFactor": [float(c) for c in mat.base_color],
                   "metallicFactor": 0.0, "roughnessFactor": 1.0}
            if mat.texture is not None:
                pbr["baseColorTexture"] = {"index": self._texture(mat.texture)}
            material = {"name": mat.name, "pbrMetallicRoughness": pbr,
                        "doubleSided": bool(mat.double_sided)}
            if mat.emits:
                material.update(self._emission(mat))
            self.doc["materials"].append(material)

    def _emission(self, mat) -> dict:
        """emissiveFactor (glTF: each in [0, 1]), emissiveTexture and, for radiance above 1,
        KHR_materials_emissive_strength: the largest channel of emissive × strength becomes
        the strength, so that factor × strength is the material's L_e again."""
        radiance = mat.emissive_radiance.astype(np.float64)
        peak = float(radiance.max())
        strength = max(peak, 1.0)
        out = {"emissiveFactor": [float(c) for c in radiance / strength]}
        if mat.emissive_texture is not None:
            out["emissiveTexture"] = {"index": self._texture(mat.emissive_texture)}
        if strength != 1.0:
            out["extensions"] = {EMISSIVE_STRENGTH: {"emissiveStrength": strength}}
            used = self.doc.setdefault("extensionsUsed", [])
            if EMISSIVE_STRENGTH not in used:
                used.append(EMISSIVE_STRENGTH)
        return out

    def _texture(self, pixels: np.ndarray) -> int:
        from PIL import Image

        png = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(pixels), "RGBA").save(png, "PNG")
        self.doc["images"].append({"bufferView": self._view(png.getvalue()), "mimeType": "image/png"})
        self.doc["textures"].append({"source": len(self.doc["images"]) - 1})
        return len(self.doc["textures"]) - 1

    def _mesh(self, mesh):
        primitive = self._primitive(mesh)
        if primitive is None:
            return
        self.doc.setdefault("meshes", []).append({"name": mesh.name, "primitives": [primitive]})
        self._node({"name": mesh.name, "mesh": len(self.doc["meshes"]) - 1,
                    "matrix": _gltf_matrix(mesh.transform)})

    def _primitive(self, mesh) -> dict | None:
        if mesh.triangle_count == 0:
            return None  # glTF accessors must have count ≥ 1; an empty mesh draws nothing anyway
        normals = mesh.normals.astype(np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        # glTF requires unit normals; zero ones (degenerate input) become +Y.
        normals = np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
        attributes = {
            "POSITION": self._accessor(mesh.positions, _FLOAT, "VEC3", _ARRAY_BUFFER, min_max=True),
            "NORMAL": self._accessor(normals, _FLOAT, "VEC3", _ARRAY_BUFFER)}
        material = self.scene.materials[mesh.material]
        if (np.any(mesh.uvs) or material.texture is not None
                or (material.emits and material.emissive_texture is not None)):
            attributes["TEXCOORD_0"] = self._accessor(mesh.uvs, _FLOAT, "VEC2", _ARRAY_BUFFER)
        return {"attributes": attributes, "mode": 4, "material": mesh.material,
                "indices": self._accessor(mesh.indices.reshape(-1), _UINT32, "SCALAR",
                                          _ELEMENT_ARRAY_BUFFER)}

    def _hierarchy(self):
        """scene.nodes as glTF nodes 0..n−1 (TRS or matrix, children); a node's meshes whose
        transform is the node's world matrix become its glTF mesh (one primitive each), any
        other mesh, camera or light a child node (written later, by _mesh/_camera/_lights)."""
        from .animation import world_matrices

        nodes = self.scene.nodes
        worlds = world_matrices(nodes)
        for n in nodes:
            node = {"name": n.name}
            if n.matrix is not None:
                node["matrix"] = _gltf_matrix(n.matrix)
            else:
                for key, default in (("translation", [0, 0, 0]), ("rotation", [0, 0, 0, 1]),
                                     ("scale", [1, 1, 1])):
                    value = [float(v) for v in getattr(n, key)]
                    if value != default:
                        node[key] = value
            if n.children:
                node["children"] = [int(c) for c in n.children]
            self.doc["nodes"].append(node)
        for i, n in enumerate(nodes):
            if n.parent is None:
                self.doc["scenes"][0]["nodes"].append(i)
        for i, (n, world) in enumerate(zip(nodes, worlds)):
            own = [m for m in n.meshes if np.allclose(m.transform, world, rtol=0, atol=1e-9)]
            primitives = [p for p in map(self._primitive, own) if p is not None]
            if primitives:
                self.doc.setdefault("meshes", []).append({"name": n.name, "primitives": primitives})
                self.doc["nodes"][i]["mesh"] = len(self.doc["meshes"]) - 1
            for obj in n.meshes + n.cameras + n.lights:
                self._attached[id(obj)] = (i, world)
            for m in n.meshes:  # moved off its node (set_transform): a child with its offset
                if not any(m is o for o in own):
                    self._child_mesh(m)

    def _child_mesh(self, mesh):
        primitive = self._primitive(mesh)
        if primitive is None:
            return
        self.doc.setdefault("meshes", []).append({"name": mesh.name, "primitives": [primitive]})
        self._attach(mesh, {"name": mesh.name, "mesh": len(self.doc["meshes"]) - 1,
                            "world": mesh.transform})

    def _animations(self):
        out = []
        for anim in self.scene.animations:
            samplers, index, channels = [], {}, []
            for ch in anim.channels:
                if id(ch.sampler) not in index:
                    s = ch.sampler
                    values = s.output.reshape(-1, s.output.shape[-1])  # CUBICSPLINE: 3 per key
                    kind = {3: "VEC3", 4: "VEC4"}[values.shape[1]]
                    samplers.append({"input": self._accessor(s.input.reshape(-1, 1), _FLOAT,
                                                             "SCALAR", None, min_max=True),
                                     "output": self._accessor(values, _FLOAT, kind, None),
                                     "interpolation": s.interpolation})
                    index[id(ch.sampler)] = len(samplers) - 1
                channels.append({"sampler": index[id(ch.sampler)],
                                 "target": {"node": int(ch.node), "path": ch.path}})
            if channels:
                out.append({"name": anim.name, "samplers": samplers, "channels": channels})
        if out:
            self.doc["animations"] = out

    def _camera(self, index: int, cam: Camera, name: str):
        """`name`: unique among the scene's cameras (the loader's names: unique_camera_names),
        the name --camera NAME picks it by when loaded."""
        perspective = {"yfov": float(cam.yfov), "znear": float(cam.znear)}
        if cam.aspect is not None:
            perspective["aspectRatio"] = float(cam.aspect)
        if cam.zfar is not None:
            perspective["zfar"] = float(cam.zfar)
        self.doc.setdefault("cameras", []).append(
            {"name": name, "type": "perspective", "perspective": perspective})
        # world_from_camera already maps local −Z to the view direction (glTF's convention).
        self._attach(cam, {"name": name, "camera": index,
                           "matrix": _gltf_matrix(cam.world_from_camera),
                           "world": cam.world_from_camera})

    def _lights(self):
        defs = []
        for i, light in enumerate(self.scene.lights):
            d = {"name": light.name, "color": [float(c) for c in light.color],
                 "intensity": float(light.intensity)}
            if isinstance(light, SpotLight):
                d["type"] = "spot"
                d["spot"] = {"innerConeAngle": float(light.inner_cone_angle),
                             "outerConeAngle": float(light.outer_cone_angle)}
                if light.range is not None:
                    d["range"] = float(light.range)
                origin = light.position
            elif isinstance(light, DirectionalLight):
                d["type"] = "directional"
                origin = np.zeros(3)  # a directional light's position is irrelevant
            elif isinstance(light, PointLight):
                d["type"] = "point"
                if light.range is not None:
                    d["range"] = float(light.range)
                origin = light.position
            else:
                raise SceneError(f"cannot export light {i} of type {type(light).__name__}")
            defs.append(d)
            # The node's rotation maps local −Z (where glTF lights shine) to the direction.
            # (a point light shines every way: its node only places it)
            direction = getattr(light, "direction", np.array([0.0, 0.0, -1.0]))
            matrix = look_at_matrix(origin, origin + direction)
            self._attach(light, {"name": light.name, "matrix": _gltf_matrix(matrix),
                                 "world": matrix,
                                 "extensions": {"KHR_lights_punctual": {"light": i}}})
        self.doc["extensions"] = {"KHR_lights_punctual": {"lights": defs}}
        self.doc.setdefault("extensionsUsed", []).append("KHR_lights_punctual")


def _glb_bytes(doc: dict, blob: bytes) -> bytes:
    """GLB container (glTF 4.4): header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if blob:
        blob = blob + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def _write_atomically(path: Path, data: bytes):
    """Write `data` whole or not at all through output.files.save_bytes, as every output of the package
    is: a registered temporary beside the target (removed on a signal), its size checked, then
    output.files.publish (fsync'd, where the file system can sync: one that cannot, EINVAL, is no reason
    to fail a write that worked; the replaced file's permissions kept; a symlink's target
    replaced). Export had its own copy of that, whose bare os.fsync failed the export on such
    a file system."""
    if path.is_dir():
        raise SceneError(f"cannot export to '{path}': it is a directory")
    folder = written_path(path).parent  # a symlink's target's folder is the one written in
    if not folder.exists():  # what render's -o says of a missing folder
        raise SceneError(f"cannot export to '{path}': folder '{folder}' does not exist; "
                         f"create it (mkdir -p {folder}) or write elsewhere")
    try:
        save_bytes(path, [data])
    except OutputError as e:  # "cannot write PATH: why": export's own words for the same
        raise SceneError(f"cannot export to '{path}': "
                         f"{str(e).removeprefix(f'cannot write {path}: ')}") from None
