"""glTF 2.0 (.gltf / .glb) scenes.

The glTF reader is our own (json + struct + numpy) rather than trimesh's so that every way a
file can be broken ends in a `SceneError` that names the file and says what is wrong, and so
that we read exactly what the renderer needs: triangles, node transforms, base colours,
cameras and KHR_lights_punctual lights. Draco meshes and KHR_texture_transform are read through
gltf_extensions.py; extensions we read nothing from are warned (extensionsUsed) or refused
(extensionsRequired), each in one line naming the extension.

pygltflib was evaluated for the document and GLB chunks and not adopted: it parses the same JSON
and chunks but accepts malformed files silently (wrong chunk lengths, missing asset.version) and
materializes whole buffers before any size check, which would lose the precise one-line errors
and the resource limits (core/limits.py) this reader enforces before allocating. The tests use it as
a second, independent exporter instead.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from ..core.arrays import freeze
from ..core.limits import check_allocation, check_declared_elements
from ..core.messages import warn
from ..errors import SceneError
from ..scene import Camera, Material, Mesh, Scene, affine4
from . import gltf_deform as deform
from . import gltf_extensions as extensions
from . import gltf_nodes
from .cameras import named_cameras
from .files import NameSet, collector_paused, decode_data_uri, decode_image, read_file, resolve_inside, unique_name
from .gltf_indices import MODE_NAMES, TRIANGLE_MODES, triangle_indices
from .gltf_lights import GltfLights, node_rotation
from .gltf_not_drawn import (
    ALPHA,
    NO_POSITIONS,
    NO_UVS,
    NOT_TRIANGLES,
    SKIN_ANIMATION,
    VERTEX_COLOURS,
    NotDrawn,
)
from .transforms import posed


def instance(first: Mesh, name: str, world) -> Mesh:
    """`first` placed by `world` and named `name`: a Mesh of its arrays (the same read-only
    objects: their checks passed when `first` was made, for the same values) and material, of
    which only the transform is new and checked, as Mesh checks it (the same message)."""
    transform = affine4(world, f"mesh {name!r}: transform")
    mesh = object.__new__(Mesh)
    mesh.__dict__.update(first.__dict__)  # (what Mesh.__post_init__ made of the same input)
    mesh.__dict__.update(name=name, transform=transform)
    return mesh


def _same_matrix(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.allclose(a, b, rtol=0, atol=1e-12))


# ----------------------------------------------------------------------------- glTF

_COMPONENT_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# Normalized integers map to [0, 1] / [-1, 1] (glTF 3.11): signed ones clamp the extra value.
_NORMALIZE_DIVISOR = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0, 5125: 4294967295.0}
_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942


class GltfReader:
    def __init__(self, path: Path, raw: bytes | None = None):
        """`raw`: the file's bytes, already read (the batch's scene digest has them)."""
        self.context = "the file"  # what is being read, for errors no check anticipates
        self.path = path
        self.folder = path.parent
        self.bin_chunk: bytes | None = None
        raw = self._read_bytes() if raw is None else raw
        self.source_bytes = len(raw)  # what declared sizes are checked against (core/limits.py)
        is_glb = path.suffix.lower() == ".glb" or raw[:4] == _GLB_MAGIC
        json_bytes = self._split_glb(raw) if is_glb else raw
        self.doc = self._parse_json(json_bytes)
        self._check_asset()
        self._buffers: dict[int, memoryview] = {}
        self._accessors: dict[tuple[int, bool], np.ndarray] = {}
        self._images: dict[int, np.ndarray] = {}
        self._drawn: dict[tuple, Mesh] = {}  # a primitive's first Mesh (primitive_mesh)
        self.parents: dict[int, int | None] = {}  # walked node → its parent (walk)
        #: walked node → its (translation, rotation, scale) or matrix as read (walk)
        self.node_values: dict[int, tuple | np.ndarray] = {}
        #: what the file asks for that the renderer does not draw (warned after the whole file)
        self.not_drawn = NotDrawn(path.name)

    # --- errors and JSON access

    def error(self, message: str) -> SceneError:
        return SceneError(f"{self.path.name}: {message} (in {self.path})")

    def entries(self, key: str) -> list:
        value = self.doc.get(key, [])
        if not isinstance(value, list):
            raise self.error(f"top-level '{key}' must be an array")
        return value

    def item(self, key: str, index, what: str) -> dict:
        items = self.entries(key)
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.error(f"{what} refers to {key}[{index!r}], but the file has {len(items)}")
        item = items[index]
        if not isinstance(item, dict):
            raise self.error(f"{key}[{index}] must be a JSON object")
        return item

    # --- container

    def _read_bytes(self) -> bytes:
        try:
            return self.path.read_bytes()
        except OSError as e:
            raise self.error(f"cannot be read: {e.strerror}") from e

    def _split_glb(self, raw: bytes) -> bytes:
        """Return the JSON chunk; keep the BIN chunk (if any) for buffer 0 (glTF 4.4)."""
        if len(raw) < 20 or raw[:4] != _GLB_MAGIC:
            raise self.error("is not a valid GLB file: it does not start with the 'glTF' magic "
                             "and a 12-byte header")
        version, length = struct.unpack_from("<II", raw, 4)
        if version != 2:
            raise self.error(f"invalid GLB header: container version {version}; only glTF 2.0 "
                             "(version 2) is supported")
        if length > len(raw):
            raise self.error(f"invalid GLB header: it declares {length} bytes but the file has "
                             f"{len(raw)} (truncated?)")
        chunks, offset = [], 12
        while offset + 8 <= length:
            chunk_length, chunk_type = struct.unpack_from("<II", raw, offset)
            start, end = offset + 8, offset + 8 + chunk_length
            if end > length:
                raise self.error(f"invalid GLB chunk at byte {offset}: its length {chunk_length} "
                                 f"runs past the end of the file ({length} bytes)")
            chunks.append((chunk_type, raw[start:end]))
            offset = end + (-end % 4)  # chunks are 4-byte aligned
        if not chunks or chunks[0][0] != _CHUNK_JSON:
            raise self.error("invalid GLB chunks: the first chunk must be the JSON chunk")
        if len(chunks) > 1 and chunks[1][0] == _CHUNK_BIN:
            self.bin_chunk = chunks[1][1]
        # The JSON chunk is padded with spaces; some writers wrongly pad with NULs.
        return chunks[0][1].rstrip(b"\x00 ")

    def _parse_json(self, data: bytes) -> dict:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise self.error(f"malformed JSON: not UTF-8 at byte {e.start}") from e
        try:
            doc = json.loads(text)
        except RecursionError:
            raise self.error("malformed JSON: nested too deeply to read") from None
        except json.JSONDecodeError as e:
            raise self.error(f"malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}") from e
        if not isinstance(doc, dict):
            raise self.error("malformed glTF: the top level must be a JSON object")
        return doc

    def _check_asset(self):
        asset = self.doc.get("asset")
        version = asset.get("version") if isinstance(asset, dict) else None
        if not isinstance(version, str):
            raise self.error("has no asset.version; is it a glTF file?")
        if version.split(".")[0] != "2":
            raise self.error(f"has glTF asset.version {version!r}; only glTF 2.x is supported "
                             "(convert glTF 1.0 files with e.g. Blender or gltf-pipeline)")
        malformed = extensions.malformed_lists(self.doc)
        if malformed:
            raise self.error(malformed)
        for ext in extensions.unsupported_required(self.doc):
            if ext == extensions.MESHOPT:
                raise self.error(extensions.MESHOPT_REFUSAL)
            raise self.error(f"requires the glTF extension {ext}, which is not supported")
        # a material's own extensions are named with its material (NotDrawn.material), once
        ignored = [e for e in extensions.ignored_used(self.doc)
                   if e not in self.doc.get("extensionsRequired", [])
                   and e not in extensions.on_materials(self.doc)]
        if ignored:  # core.messages.cli_session prints this as one `wgpu-il: warning:` line
            warn(f"{self.path.name}: uses glTF extension(s) {', '.join(ignored)}, which "
                 "wgpu_il does not read: the scene may differ from the author's viewer")

    # --- buffers, views, accessors

    def buffer(self, index) -> memoryview:
        if index in self._buffers:
            return self._buffers[index]
        buf = self.item("buffers", index, "a bufferView")
        where = f"buffers[{index}]"
        uri = buf.get("uri")
        if uri is not None and not isinstance(uri, str):
            raise self.error(f"{where}.uri must be a string")
        if uri is None:
            if index != 0 or self.bin_chunk is None:
                raise self.error(f"{where} has no uri, and only buffer 0 of a .glb file may use "
                                 "the GLB BIN chunk")
            data = self.bin_chunk
        elif uri.startswith("data:"):
            data = decode_data_uri(uri, self._where(where))
        else:
            data = read_file(resolve_inside(self.folder, uri, self._where(where)), self._where(where))
        length = buf.get("byteLength")
        if not isinstance(length, int) or length < 0:
            raise self.error(f"{where} has no valid byteLength")
        if len(data) < length:
            raise self.error(f"{where} declares byteLength {length} but holds only {len(data)} "
                             "bytes (truncated?)")
        self._buffers[index] = view = memoryview(data)[:length]
        return view

    def _where(self, what: str) -> str:
        return f"{self.path.name}: {what}"

    def buffer_view(self, index, what: str) -> tuple[memoryview, int | None]:
        bv = self.item("bufferViews", index, what)
        data = self.buffer(bv.get("buffer"))
        offset, length = bv.get("byteOffset", 0), bv.get("byteLength")
        if not isinstance(length, int) or not isinstance(offset, int) or offset < 0 or length < 0:
            raise self.error(f"bufferViews[{index}] needs non-negative integer byteOffset/byteLength")
        if offset + length > len(data):
            raise self.error(f"bufferViews[{index}] (bytes {offset}..{offset + length}) is out of "
                             f"range of buffers[{bv.get('buffer')}] ({len(data)} bytes)")
        stride = bv.get("byteStride")
        if stride is not None and (not isinstance(stride, int) or not 4 <= stride <= 252):
            raise self.error(f"bufferViews[{index}] has invalid byteStride {stride!r} (4..252)")
        return data[offset:offset + length], stride

    def _elements(self, view_index, offset, dtype, ncomp, count, what, allow_stride=True):
        """Read `count` elements of `ncomp` components from a bufferView, honouring byteStride."""
        data, stride = self.buffer_view(view_index, what)
        if not allow_stride:
            stride = None  # sparse index/value views are tightly packed by definition
        itemsize = dtype.itemsize
        element = itemsize * ncomp
        stride = stride or element
        if stride < element:
            raise self.error(f"{what}: byteStride {stride} is smaller than one element ({element} bytes)")
        if not isinstance(offset, int) or offset < 0:
            raise self.error(f"{what} has an invalid byteOffset {offset!r}")
        # Misaligned offsets break the spec but not numpy, so such files are still read.
        end = offset + stride * (count - 1) + element if count else offset
        if end > len(data):
            raise self.error(f"{what} is out of range of bufferViews[{view_index}]: {count} elements "
                             f"from byte {offset} end at byte {end}, but the view has {len(data)}")
        if count == 0:
            return np.zeros((0, ncomp), dtype)
        return np.ndarray((count, ncomp), dtype, buffer=data, offset=offset,
                          strides=(stride, itemsize)).copy()

    def accessor(self, index, what: str, *, as_float: bool = True) -> np.ndarray:
        """(count, components) array: float32 (normalized if the accessor says so) or raw ints."""
        key = (index, as_float)
        if key in self._accessors:
            return self._accessors[key]
        acc = self.item("accessors", index, what)
        what = f"accessors[{index}] ({what})"
        ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if ctype not in _COMPONENT_DTYPES or atype not in _TYPE_COMPONENTS:
            raise self.error(f"{what} has unknown componentType {ctype!r} or type {atype!r}")
        if not isinstance(count, int) or count < 0:
            raise self.error(f"{what} has an invalid count {count!r}")
        dtype, ncomp = np.dtype(_COMPONENT_DTYPES[ctype]), _TYPE_COMPONENTS[atype]
        if atype.startswith("MAT") and dtype.itemsize < 4:
            raise self.error(f"{what}: {atype} of 1- or 2-byte components (column padding) "
                             "is not supported")
        if "bufferView" in acc:
            values = self._elements(acc["bufferView"], acc.get("byteOffset", 0), dtype, ncomp,
                                    count, what)
        else:  # glTF 3.6.2.4: no bufferView means all zeros (typically overridden by sparse)
            check_declared_elements(count, ncomp, dtype.itemsize, self.source_bytes, what)
            values = np.zeros((count, ncomp), dtype)
        if "sparse" in acc:
            self._apply_sparse(acc["sparse"], values, dtype, ncomp, what)
        normalized = self._normalized(acc, what)
        if as_float:
            values = values.astype(np.float32, copy=False)  # (_elements' copy is its own)
            if normalized and ctype != 5126:
                values = np.maximum(values / np.float32(_NORMALIZE_DIVISOR[ctype]), -1.0)
        self._accessors[key] = values
        return values

    def _normalized(self, acc: dict, what: str) -> bool:
        value = acc.get("normalized", False)
        if not isinstance(value, bool):  # "false" was truthy: the integers divided by 255
            raise self.error(f"{what}: normalized must be true or false, got "
                             f"{json.dumps(value)[:40]}")
        return value

    def _apply_sparse(self, sparse, values, dtype, ncomp, what):
        n = sparse.get("count")
        idx, val = sparse.get("indices") or {}, sparse.get("values") or {}
        index_dtype = _COMPONENT_DTYPES.get(idx.get("componentType"))
        if not isinstance(n, int) or n < 1 or index_dtype not in ("<u1", "<u2", "<u4"):
            raise self.error(f"{what} has a malformed sparse section")
        where = f"{what} sparse"
        indices = self._elements(idx.get("bufferView"), idx.get("byteOffset", 0),
                                 np.dtype(index_dtype), 1, n, f"{where} indices", False)[:, 0]
        replacement = self._elements(val.get("bufferView"), val.get("byteOffset", 0), dtype,
                                     ncomp, n, f"{where} values", False)
        if len(indices) and int(indices.max()) >= len(values):
            raise self.error(f"{where} indices exceed the accessor's count {len(values)}")
        values[indices.astype(np.int64)] = replacement

    # --- images and materials

    def image(self, index, what: str) -> np.ndarray:
        if index in self._images:
            return self._images[index]
        img = self.item("images", index, what)
        where = self._where(f"images[{index}]")
        if "bufferView" in img:
            data, _ = self.buffer_view(img["bufferView"], f"images[{index}]")
            data = bytes(data)
        elif isinstance(img.get("uri"), str):
            uri = img["uri"]
            data = (decode_data_uri(uri, where) if uri.startswith("data:")
                    else read_file(resolve_inside(self.folder, uri, where), where))
        else:
            raise self.error(f"images[{index}] has neither a uri nor a bufferView")
        self._images[index] = pixels = decode_image(data, where)
        return pixels

    def _texture_image(self, tex_index, what: str) -> np.ndarray | None:
        tex = self.item("textures", tex_index, what)
        if tex.get("sampler") is not None:
            sampler = self.item("samplers", tex["sampler"], what)
            self.not_drawn.sampler(tex["sampler"], sampler)
        source = tex.get("source")
        if source is None:  # e.g. EXT_texture_webp keeps its source in the extension
            source = next((e.get("source") for e in tex.get("extensions", {}).values()
                           if isinstance(e, dict) and "source" in e), None)
        if source is None:
            warn(f"{self.path.name}: textures[{tex_index}] has no image source; ignored")
            return None
        return self.image(source, f"textures[{tex_index}]")

    def material(self, index: int) -> Material:
        mat = self.item("materials", index, "a primitive")
        pbr = mat.get("pbrMetallicRoughness", {})
        # Read straight from the JSON: the factor is a float, never quantized.
        factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])
        if (not isinstance(factor, list) or len(factor) != 4
                or not all(isinstance(c, (int, float)) for c in factor)):
            raise self.error(f"materials[{index}].baseColorFactor must be 4 numbers")
        self.not_drawn.material(index, mat, pbr, factor)
        mode = mat.get("alphaMode", "OPAQUE")
        if mode != "OPAQUE":  # one glTF does not define ("WEIRD", []) was drawn opaque unsaid
            known = mode if mode in ("MASK", "BLEND") else f"{json.dumps(mode)[:40]}, not a glTF alphaMode"
            self.not_drawn.note(ALPHA, f"{mat.get('name') or f'materials[{index}]'!r} ({known})")
        double_sided = mat.get("doubleSided", False)
        if not isinstance(double_sided, bool):  # bool("false") drew it two-sided
            raise self.error(f"materials[{index}].doubleSided must be true or false, got "
                             f"{json.dumps(double_sided)[:40]}")
        texture = None
        if "baseColorTexture" in pbr:
            texture = self._texture_image(pbr["baseColorTexture"].get("index"),
                                          f"materials[{index}].baseColorTexture")
        emissive = mat.get("emissiveFactor", [0.0, 0.0, 0.0])
        if (not isinstance(emissive, list) or len(emissive) != 3
                or not all(isinstance(c, (int, float)) for c in emissive)):
            raise self.error(f"materials[{index}].emissiveFactor must be 3 numbers")
        emissive_texture = None
        if isinstance(mat.get("emissiveTexture"), dict):
            emissive_texture = self._texture_image(mat["emissiveTexture"].get("index"),
                                                   f"materials[{index}].emissiveTexture")
        strength = mat.get("extensions", {}).get(extensions.EMISSIVE_STRENGTH, {})
        strength = strength.get("emissiveStrength", 1.0) if isinstance(strength, dict) else None
        if not isinstance(strength, (int, float)) or isinstance(strength, bool):
            raise self.error(f"materials[{index}].extensions.{extensions.EMISSIVE_STRENGTH}"
                             ".emissiveStrength must be a number")
        try:
            return Material(name=mat.get("name") or f"material{index}",  # as drawn (warned); inf: refused
                            base_color=factor if max(factor) > np.finfo(np.float32).max else np.minimum(factor, 1),
                            texture=texture, double_sided=double_sided,
                            emissive=emissive, emissive_texture=emissive_texture,
                            emissive_strength=strength)
        except SceneError as e:
            raise self.error(str(e)) from e

    def _uv_set(self, material_index) -> tuple[int, np.ndarray | None]:
        """Which TEXCOORD_n the material's textures read and the 3×3 UV matrix of
        KHR_texture_transform (None without). A mesh keeps one UV set: the base colour
        texture's, else the emissive texture's; an emissive texture that reads other UVs than
        the base colour texture is sampled with the base colour's, with a warning."""
        if material_index is None:
            return 0, None
        mat = self.item("materials", material_index, "a primitive")
        base = mat.get("pbrMetallicRoughness", {}).get("baseColorTexture")
        emissive = mat.get("emissiveTexture")
        base = base if isinstance(base, dict) else None
        emissive = emissive if isinstance(emissive, dict) else None
        if base is not None and emissive is not None:
            chosen = self._texture_uv_set(base, f"materials[{material_index}].baseColorTexture")
            other = self._texture_uv_set(emissive, f"materials[{material_index}].emissiveTexture")
            if chosen[0] != other[0] or not _same_matrix(chosen[1], other[1]):
                warn(f"{self.path.name}: materials[{material_index}].emissiveTexture reads "
                     "other UVs (texCoord or KHR_texture_transform) than its "
                     "baseColorTexture; it is sampled with the base colour's UVs")
            return chosen
        if base is None and emissive is not None:
            return self._texture_uv_set(emissive, f"materials[{material_index}].emissiveTexture")
        return self._texture_uv_set(base or {}, f"materials[{material_index}].baseColorTexture")

    def _has_texture(self, material_index) -> bool:
        """The material reads a base colour or emissive texture (so its mesh needs UVs)."""
        if material_index is None:
            return False
        mat = self.item("materials", material_index, "a primitive")
        base = mat.get("pbrMetallicRoughness", {}).get("baseColorTexture")
        emits = any(c != 0 for c in mat.get("emissiveFactor", []) if isinstance(c, (int, float)))
        return isinstance(base, dict) or (emits and isinstance(mat.get("emissiveTexture"), dict))

    def _texture_uv_set(self, info: dict, where: str) -> tuple[int, np.ndarray | None]:
        """(TEXCOORD_n, KHR_texture_transform matrix or None) of one glTF textureInfo."""
        uv_set = int(info.get("texCoord", 0))
        transform = info.get("extensions", {}).get(extensions.TEXTURE_TRANSFORM)
        if transform is None:
            return uv_set, None
        if not isinstance(transform, dict):
            raise self.error(f"{where}.{extensions.TEXTURE_TRANSFORM} must be an object")
        try:
            matrix = extensions.texture_transform_matrix(transform, where)
        except ValueError as e:
            raise self.error(str(e)) from None
        return int(transform.get("texCoord", uv_set)), matrix

    # --- nodes

    def local_matrix(self, node: dict, index: int) -> np.ndarray:
        return gltf_nodes.local_matrix(self, node, index)

    def walk(self) -> list[tuple[int, dict, np.ndarray]]:
        """(node index, node, world matrix) depth-first, in document order (gltf_nodes.py)."""
        return gltf_nodes.walk(self)

    # --- meshes

    def primitive_mesh(self, mesh_index, prim_index, prim, world, name, default_mat, weights=(),
                       skin=None):
        """One Mesh for a triangle primitive, or None (with a warning) for anything else;
        `weights`: its morph targets' (the node's, else the mesh's); `skin`: its node's joint
        matrices (gltf_deform), which replace the node's transform."""
        # A primitive drawn again (its mesh on another node, at the same morph weights,
        # unskinned) reads as it did the first time (the same notes, checks and arrays): it
        # is that Mesh with its own name and transform (instance), its read-only arrays the
        # same objects (20,000 nodes of 100 meshes: 100 sets, which check_scene checks once)
        key = (mesh_index, prim_index, tuple(weights)) if skin is None else None
        first = self._drawn.get(key)
        if first is not None:
            try:
                return instance(first, name, world)
            except SceneError as e:
                raise self.error(str(e)) from e
        what = f"meshes[{mesh_index}].primitives[{prim_index}]"
        mode = prim.get("mode", 4)
        if mode not in TRIANGLE_MODES:
            self.not_drawn.note(NOT_TRIANGLES, f"{what} (mode {mode}, "
                                               f"{MODE_NAMES.get(mode, 'unknown')})")
            return None
        attributes = prim.get("attributes", {})
        colours = [k for k in attributes if isinstance(k, str) and k.startswith("COLOR_")]
        if colours:  # named as the file has them: COLOR_1 alone was warned as COLOR_0
            self.not_drawn.note(VERTEX_COLOURS, f"{what} ({', '.join(colours)})")
        if "POSITION" not in attributes:
            self.not_drawn.note(NO_POSITIONS, what)
            return None
        material = prim.get("material")
        texture_material = material
        if material is None:
            material = default_mat()
        elif not isinstance(material, int) or not 0 <= material < len(self.entries("materials")):
            raise self.error(f"{what} refers to material {material!r}, but the file has "
                             f"{len(self.entries('materials'))}")
        uv_set, uv_matrix = self._uv_set(texture_material)
        uv_key = f"TEXCOORD_{uv_set}"
        draco = prim.get("extensions", {}).get(extensions.DRACO)
        if draco is not None:  # the accessors only describe the decoded data
            positions, indices, decoded = self._draco_primitive(draco, attributes, what)
            n = len(positions)
            # KHR_draco_mesh_compression: attributes of the primitive that the Draco data does
            # not hold "must" be read "as usual", and so are morph targets (ordinary accessors
            # in the decoded vertex order); both were dropped without a word
            normals = decoded["NORMAL"] if "NORMAL" in decoded else \
                self.vertex_attribute(attributes, "NORMAL", 3, what, n)
            uvs = decoded[uv_key] if uv_key in decoded else \
                self.vertex_attribute(attributes, uv_key, 2, what, n)
        else:
            decoded = {}
            positions = self.vertex_attribute(attributes, "POSITION", 3, what)
            n = len(positions)
            normals = self.vertex_attribute(attributes, "NORMAL", 3, what, n)
            uvs = self.vertex_attribute(attributes, uv_key, 2, what, n)
            indices = triangle_indices(self, prim, mode, n, what)
        positions, normals = deform.morphed(self, prim, weights, positions, normals, what)
        if skin is not None:  # a Draco primitive's JOINTS_n/WEIGHTS_n are in `decoded`
            positions, normals, mirrored = deform.skin_vertices(self, attributes, skin, positions,
                                                               normals, what, decoded)
            world = np.eye(4)  # glTF 3.7.3: the skinned mesh node's transform is ignored
            indices = deform.unmirrored(indices, mirrored)
        if uvs is not None and uv_matrix is not None:
            uvs = extensions.apply_texture_transform(uvs, uv_matrix)
        if uvs is None and self._has_texture(texture_material):
            self.not_drawn.note(NO_UVS, f"{what} (no {uv_key})")
        if len(indices) % 3:
            raise self.error(f"{what} has {len(indices)} indices, not a multiple of 3")
        if len(indices) and int(indices.max()) >= n:
            raise self.error(f"{what}: an index refers past its {n} vertices")
        if normals is None:
            # glTF 3.7.2.1: without NORMAL, clients MUST use flat normals. Mesh would average
            # the faces at shared vertices (a cube's corner shaded as a curved surface), so
            # every triangle gets its own three vertices, whose normals are its face's
            # (~100 B an index with the normals' float64 work: checked before allocating).
            check_allocation(len(indices) * 100, f"{self.path.name}: {what} unshared for its "
                             "flat normals", "add NORMAL to the file")
            positions = positions[indices]
            uvs = uvs[indices] if uvs is not None else None
            indices = np.arange(len(indices), dtype=np.uint32)
        # read-only first: Mesh takes them as they are (as own_array would have frozen them,
        # and copied them): nothing writes what the reader read
        freeze(positions, normals, uvs)
        try:
            mesh = Mesh(name=name, positions=positions, indices=indices, material=material,
                        normals=normals, uvs=uvs, transform=world)
        except SceneError as e:
            raise self.error(str(e)) from e
        if key is not None:
            self._drawn[key] = mesh
        return mesh

    def _draco_primitive(self, draco, attributes, what):
        """(positions, indices, {attribute: values}) of a KHR_draco_mesh_compression primitive;
        the accessors of such a primitive only describe the decoded data: float32 (normalized
        where the accessor says so, extensions.draco_accessor_values), JOINTS_n the decoded
        integers (skin_vertices checks that they are unsigned)."""
        where = f"{what}.extensions.{extensions.DRACO}"
        ids = draco.get("attributes") if isinstance(draco, dict) else None
        if not isinstance(ids, dict) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                for v in ids.values()):
            raise self.error(f"{where} needs a bufferView and an attributes map of integer ids")
        data, _ = self.buffer_view(draco.get("bufferView"), where)
        try:
            positions, indices, found = extensions.decode_draco(bytes(data), ids, where)
        except (ImportError, ValueError) as e:
            raise self.error(str(e)) from None
        decoded = {}
        for key, (values, data_type) in found.items():
            if len(values) != len(positions):
                raise self.error(f"{where} {key} has {len(values)} entries for {len(positions)} vertices")
            if key.startswith("JOINTS_"):
                decoded[key] = values
                continue
            acc = self.item("accessors", attributes[key], f"{what} {key}") if key in attributes else {}
            self._normalized(acc, f"accessors[{attributes.get(key)}] ({what} {key})")
            try:
                decoded[key], warning = extensions.draco_accessor_values(values, data_type, acc,
                                                                         f"{what} {key}")
            except ValueError as e:
                raise self.error(str(e)) from None
            # a normal's length does not matter (Mesh normalises it): both readings agree
            if warning and key != "NORMAL":
                warn(f"{self.path.name}: {warning}")
        if "POSITION" in decoded:  # by its id: the stored integers, read as the accessor says
            positions = decoded.pop("POSITION")
            if positions.shape[1:] != (3,):
                raise self.error(f"{where} POSITION must have 3 components, has {positions.shape[1]}")
        return positions, indices, decoded  # the caller checks the indices as for any primitive

    def vertex_attribute(self, attributes, key, ncomp, what, count=None):
        if key not in attributes:
            return None
        values = self.accessor(attributes[key], f"{what} {key}")
        if values.shape[1] != ncomp:
            raise self.error(f"{what} {key} must have {ncomp} components, has {values.shape[1]}")
        if count is not None and len(values) != count:
            raise self.error(f"{what} {key} has {len(values)} entries for {count} vertices")
        return values

    # --- cameras and lights

    def camera(self, node_index, cam_index, world, named: list) -> Camera | None:
        cam = self.item("cameras", cam_index, f"nodes[{node_index}]")
        if cam.get("type") != "perspective":
            warn(f"{self.path.name}: cameras[{cam_index}] is {cam.get('type')!r}; only "
                 "perspective cameras are supported: skipped")
            return None
        p = cam.get("perspective", {})
        try:
            pose = posed(world, lambda: node_rotation(self, node_index))
            # the node's name, as Blender and three.js name a camera object (the camera's own is
            # its shared lens data's); named once all are known (load: named_cameras)
            named.append((str(self.entries("nodes")[node_index].get("name") or cam.get("name") or ""), cam_index))
            return Camera(world_from_camera=pose, yfov=float(p["yfov"]),
                          aspect=p.get("aspectRatio"), znear=float(p["znear"]), zfar=p.get("zfar"))
        except KeyError as e:
            raise self.error(f"cameras[{cam_index}].perspective has no {e.args[0]}") from e
        except (SceneError, TypeError, ValueError) as e:
            raise self.error(f"cameras[{cam_index}]: {e}") from e

    # --- assembly

    def load(self, light_given: bool) -> Scene:
        materials = []
        for i in range(len(self.entries("materials"))):
            self.context = f"materials[{i}]"
            materials.append(self.material(i))
        default_index = []

        def default_material() -> int:  # appended once, only if some primitive needs it
            if not default_index:
                materials.append(Material(name="default"))  # white, single-sided (glTF default)
                default_index.append(len(materials) - 1)
            return default_index[0]

        lights_of_file = GltfLights(self)
        scene_nodes = set()
        meshes, cameras, lights, used, camera_names = [], [], [], NameSet(), []
        skipped = 0
        attached = {}  # node index → (meshes, cameras, lights) made for it (animation.py)
        walked = self.walk()  # once: the skins' joints may be anywhere in it
        worlds = {index: world for index, _, world in walked}
        for index, node, world in walked:
            self.context = f"nodes[{index}]"
            skin = (deform.joint_matrices(self, node["skin"], worlds, index)
                    if node.get("skin") is not None and "mesh" in node else None)
            counts = len(meshes), len(cameras), len(lights)
            if "mesh" in node:
                mesh = self.item("meshes", node["mesh"], f"nodes[{index}]")
                prims = mesh.get("primitives", [])
                base = node.get("name") or mesh.get("name") or f"mesh{node['mesh']}"
                weights = deform.node_weights(self, node, mesh, index)
                for k, prim in enumerate(prims):
                    name = unique_name(base if len(prims) == 1 else f"{base}.{k}", used)
                    m = self.primitive_mesh(node["mesh"], k, prim, world, name, default_material,
                                            weights, skin)
                    if m is None:
                        skipped += 1
                    else:
                        meshes.append(m)
            if "camera" in node:
                cam = self.camera(index, node["camera"], world, camera_names)
                if cam is not None:
                    cameras.append(cam)
            scene_nodes.add(index)
            light = lights_of_file.node_light(index, node, world)
            if light is not None:
                lights.append(light)
            # a skinned mesh is placed by its joints, not its node: animating the node must
            # not move it (it stays at the file's pose)
            own = [] if skin is not None else meshes[counts[0]:]
            if skin is not None and self.entries("animations"):
                self.not_drawn.note(SKIN_ANIMATION, f"nodes[{index}]")
            attached[index] = (own, cameras[counts[1]:], lights[counts[2]:])
        lights_of_file.warn_unrendered(scene_nodes, self.entries("nodes"))
        self.not_drawn.warn()
        if not meshes:
            detail = f" ({skipped} non-triangle primitives skipped)" if skipped else ""
            raise self.error(f"contains no triangle meshes{detail}")
        scene = Scene(meshes=meshes, materials=materials, lights=lights, name=self.path.name,
                      cameras=named_cameras(cameras, camera_names))  # (scenes/cameras.py)
        from .animation import read_gltf  # the node hierarchy and animations, for evaluate(t)

        scene.nodes, scene.animations = read_gltf(self, attached)
        return scene


def load_gltf(path: Path, light_given: bool) -> Scene:
    """The scene in the glTF file `path` (SceneError naming the file for anything malformed).
    `light_given`: the caller brings its own light, so a file without one is fine."""
    reader = None
    try:
        with collector_paused():  # (files.py says why)
            reader = GltfReader(path)
            return reader.load(light_given)
    except (TypeError, AttributeError, KeyError, IndexError, ValueError, OverflowError) as e:
        # Valid JSON of the wrong shape (a string where an object belongs, ...): the
        # checks above cover the likely mistakes, this keeps the rest a SceneError too.
        raise SceneError(f"{path.name}: malformed glTF while reading "
                         f"{reader.context if reader else 'the file'}: "
                         f"{type(e).__name__}: {e} (in {path})") from e
