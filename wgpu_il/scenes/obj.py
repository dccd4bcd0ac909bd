"""Wavefront OBJ (+MTL) scenes, through trimesh, with the MTL colours read by us."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from ..core.limits import check_image_size
from ..core.messages import warn
from ..errors import SceneError
from ..scene import Material, Mesh, Scene
from .files import (
    NameSet,
    NoSuchSideFile,
    decode_image,
    read_file,
    resolve_inside,
    rgba8,
    unique_name,
)


def _read_text(path: Path, where: str) -> str:
    """A text file as read_text(errors="replace") reads it (UTF-8, undecodable bytes replaced,
    \r\n and \r as \n), but an OSError is a SceneError naming it (files.read_file)."""
    text = read_file(path, where).decode("utf-8", "replace")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _obj_side_file(obj_path: Path, name: str, what: str, quiet: bool = False) -> Path | None:
    """A file an OBJ/MTL refers to (mtllib, map_Kd), inside the OBJ's folder; None (with a
    warning) when it is missing, since OBJ viewers render such files anyway. `quiet`: None,
    without a word, also for one outside the folder (side_files: the loader says so)."""
    try:
        return resolve_inside(obj_path.parent, name, f"{obj_path.name}: {what}")
    except SceneError as e:
        if quiet:
            return None
        if not isinstance(e, NoSuchSideFile):
            raise  # escaping the folder is refused, not tolerated
        warn(str(e))
        return None


def _mtl_files(obj_path: Path, text: str, quiet: bool = False) -> list[Path]:
    """The .mtl files an OBJ names with `mtllib`, refusing any outside the OBJ's folder."""
    files = []
    for line in text.splitlines():
        words = line.split()
        if not words or words[0] != "mtllib" or len(words) < 2:
            continue
        whole = line.strip()[len("mtllib"):].strip()
        # `mtllib a.mtl b.mtl` lists several files; a single name may also contain spaces.
        names = [whole] if len(words) == 2 or (obj_path.parent / whole).is_file() else words[1:]
        files += [f for f in (_obj_side_file(obj_path, n, "mtllib", quiet) for n in names) if f]
    return files


def _map_file(obj_path: Path, mtl: Path, words: list[str], quiet: bool = False) -> Path | None:
    """The texture a `map_*` line of `mtl` (split into `words`) names: its last word (the
    options such as `-s 1 1 1` come before it), inside the OBJ's folder; None for any other
    line."""
    if not (words[0].startswith("map_") and len(words) > 1):
        return None
    return _obj_side_file(obj_path, words[-1], f"{mtl.name} {words[0]} {words[-1]}", quiet)


def side_files(obj_path: Path) -> list[Path]:
    """Every file the OBJ scene at `obj_path` reads besides itself, as load_obj resolves them:
    its .mtl files (mtllib) and their texture maps (map_*), in the order they are named. Those
    missing, outside the OBJ's folder or unreadable are left out without a word: loading the
    scene says so (the batch's scene digest lists what the scene is made of)."""
    try:
        text = Path(obj_path).read_text(errors="replace")
    except OSError:
        return []
    mtls = _mtl_files(obj_path, text, quiet=True)
    maps = []
    for mtl in mtls:
        try:
            lines = mtl.read_text(errors="replace").splitlines()
        except OSError:
            continue
        maps += [m for m in (_map_file(obj_path, mtl, line.split(), quiet=True)
                             for line in lines if line.split()) if m]
    return list(dict.fromkeys(mtls + maps))


def _parse_mtl_colours(obj_path: Path, files: list[Path]):
    """(name -> [Kd r, g, b, d], name -> Ke r, g, b, name -> (map_Kd file, where)) read as
    floats: trimesh rounds Kd to 8 bits, we want it exact, and it drops Ke. Texture maps are
    checked here (that they stay inside the folder); trimesh loads them, and map_Kd is
    decoded by us where it did not (_texture)."""
    colours: dict[str, list[float]] = {}
    emission: dict[str, list[float]] = {}
    textures: dict[str, tuple[Path, str]] = {}
    for_trimesh: list[str] = []
    current = None
    for f in files:
        for line in _read_text(f, obj_path.name).splitlines():
            words = line.split()
            if not words:
                continue
            if words[0] in ("newmtl", "map_Kd"):
                for_trimesh.append(line.strip())
            try:
                if words[0] == "newmtl" and len(words) > 1:
                    current = " ".join(words[1:])
                    colours[current] = [1.0, 1.0, 1.0, 1.0]
                elif words[0] == "Kd" and current is not None and len(words) >= 2:
                    colours[current][:3] = _mtl_rgb(words)
                elif words[0] == "d" and current is not None and len(words) >= 2:
                    colours[current][3] = float(words[1])
                elif words[0] == "Ke" and current is not None and len(words) >= 2:
                    emission[current] = _mtl_rgb(words)
                elif words[0].startswith("map_") and len(words) > 1:
                    found = _map_file(obj_path, f, words)
                    if words[0] == "map_Kd" and current is not None and found is not None:
                        textures[current] = (found, f"{f.name} {words[0]} {words[-1]}")
            except ValueError as e:
                raise SceneError(f"{f.name}: malformed line {line.strip()!r}: {e}") from e
    return colours, emission, textures, "\n".join(for_trimesh) + "\n"


#: the one mtllib trimesh is given (_for_trimesh)
_TRIMESH_MTL = "wgpu_il materials.mtl"


def _for_trimesh(text: str, files: list[Path]) -> str:
    """The OBJ text trimesh parses: one `mtllib` (_TRIMESH_MTL, first: trimesh takes the first
    "mtllib" in the text) whose file holds the newmtl and map_Kd lines of every .mtl file in
    order (what trimesh needs of them: the faces' materials and the texture it opens; Kd, d
    and Ke are ours, _parse_mtl_colours). trimesh reads the first mtllib line only, takes
    `mtllib a.mtl b.mtl` as one file name, and drops every material of a file when one line
    does not convert (`Kd 0.5`): the meshes were drawn with the default material without a
    word."""
    if not files:
        return text
    lines = ["" if ln.split()[:1] == ["mtllib"] else ln for ln in text.split("\n")]
    return f"mtllib {_TRIMESH_MTL}\n" + "\n".join(lines)


def _texture(tm_material, name, textures) -> np.ndarray | None:
    """The base colour texels of material `name`: trimesh's image, size-checked before it is
    decoded; else the MTL's map_Kd decoded by us. trimesh drops an image it cannot open (a
    corrupt or truncated file, or one PIL refuses as a decompression bomb) with a log line
    below the CLI's level: such a material was drawn untextured without a word."""
    image = getattr(tm_material, "image", None)
    if image is None:
        if name not in textures:
            return None
        path, where = textures[name]
        return decode_image(read_file(path, where), where)  # SceneError saying why it failed
    where = f"material {name!r}: {textures[name][1] if name in textures else 'map_Kd'}"
    check_image_size(image.width, image.height, where)  # from the header, before decoding
    try:
        return rgba8(image)
    except Exception as e:  # PIL decodes lazily: a damaged stream fails only here (OSError)
        raise SceneError(f"{where} is not a decodable PNG or JPEG image "
                         f"({type(e).__name__}: {e})") from e


def _mtl_rgb(words: list[str]) -> list[float]:
    """The colour of an MTL `Kd r g b` / `Ke r g b` line. "g and b are optional: if only r is
    specified, g and b are assumed equal to r" (the MTL format): `Kd 0.5` was skipped, the
    material drawn white. Raises ValueError (a malformed line) for two numbers or text."""
    values = [float(w) for w in words[1:4]]
    if len(values) == 2:
        raise ValueError(f"{words[0]} takes r, or r g b")
    return values * 3 if len(values) == 1 else values


def _obj_material(tm_material, colours, emission, textures, materials, by_name) -> int:
    name = getattr(tm_material, "name", None) if tm_material is not None else None
    key = name or "default"
    if key in by_name:
        return by_name[key]
    if name in colours:
        base = colours[name]
    elif tm_material is not None and getattr(tm_material, "diffuse", None) is not None:
        base = np.asarray(tm_material.diffuse, np.float32) / 255.0  # only the 8-bit copy exists
    else:
        base = [1.0, 1.0, 1.0, 1.0]
    texture = _texture(tm_material, name, textures)
    # OBJ has no face-culling convention, and real-world OBJ files often mix windings:
    # culling back faces would punch holes into them, so OBJ materials are double-sided.
    # MTL's Ke has no unit of its own: it is read as glTF's emissiveFactor × emissiveStrength
    # is (scene.py), emitted radiance in W/(sr·m²) per unit of RGB, so `Ke 50 50 50` is a
    # lamp as bright as a glTF emitter of factor 1 and strength 50
    materials.append(Material(name=key, base_color=base, texture=texture, double_sided=True,
                              emissive=emission.get(name, [0.0, 0.0, 0.0])))
    by_name[key] = len(materials) - 1
    return by_name[key]


def _check_elements(path: Path, text: str, materials: dict) -> None:
    """What trimesh reads silently, or wrongly: `l` / `p` elements and faces of fewer than 3
    corners are dropped (warned, as glTF points and lines are), a `usemtl` the .mtl files do
    not define is drawn with the default material (warned), and face indices trimesh does
    not check are refused in one line naming the line: 0 (OBJ counts from 1; trimesh took it
    as vertex 1, or the last) and `vt` / `vn` indices past the file's (the vertex index
    trimesh refuses itself)."""
    if not _faces_in_range(text):
        _find_bad_index(path, text)
    elements = re.findall(r"^[ \t]*([lp])[ \t]", text, re.M)
    skipped = {k: elements.count(k) for k in ("l", "p")}
    undefined = []
    for name in re.findall(r"^[ \t]*usemtl[ \t]+(.*?)\s*$", text, re.M):
        name = " ".join(name.split())
        if name and name not in materials and name not in undefined:
            undefined.append(name)
    short = list(re.finditer(r"^[ \t]*f(?:[ \t]+\S+){0,2}[ \t]*$", text, re.M))
    if short:  # trimesh drops them without a word
        line = text.count("\n", 0, short[0].start()) + 1
        warn(f"{path.name}: {len(short)} face{'' if len(short) == 1 else 's'} with fewer than 3 "
             f"corners skipped (the first on line {line}: {short[0].group().strip()[:40]!r})")
    if skipped["l"] or skipped["p"]:
        what = ", ".join(f"{n} {'line' if k == 'l' else 'point'} element{'' if n == 1 else 's'} "
                         f"({k})" for k, n in skipped.items() if n)
        warn(f"{path.name}: only faces are drawn; skipped: {what}")
    if undefined:
        names = ", ".join(repr(n) for n in undefined[:6]) + (
            f" and {len(undefined) - 6} more" if len(undefined) > 6 else "")
        warn(f"{path.name}: usemtl {names} not defined in its .mtl files: drawn with "
             "the default material")


def _clamp_bright(path: Path, colours: dict) -> None:
    """`Kd` components above 1 drawn as 1 (Material takes at most 1, the shaders draw no more),
    said in one line naming the materials, as the glTF loader says it of baseColorFactor.
    Not one past float32 (inf, 1e39): that is refused by Material, as before and as glTF's
    baseColorFactor is (clamped, `Kd inf 1 1` rendered white with exit 0)."""
    top = float(np.finfo(np.float32).max)
    bright = [name for name, colour in colours.items() if 1 < max(colour[:3]) <= top]
    if bright:
        names = ", ".join(f"{n!r} ({', '.join(f'{c:g}' for c in colours[n][:3])})"
                          for n in bright[:6]) + (f" and {len(bright) - 6} more" if len(bright) > 6 else "")
        warn(f"{path.name}: Kd components above 1 (a diffuse albedo) are drawn as 1: {names}")
        for name in bright:
            colours[name][:3] = [min(c, 1.0) for c in colours[name][:3]]


def _faces_in_range(text: str) -> bool:
    """True when every face index is certainly in range, read with numpy (a line loop in
    Python took as long as trimesh's parse of a 180k-face file; this takes a tenth of it);
    False sends the file to `_find_bad_index`'s line loop: a bad index, or what this does not
    read (relative indices, whose range depends on the elements before each face; corners
    of mixed forms; anything not a number)."""
    faces = " ".join(re.findall(r"^[ \t]*f[ \t]+(.*)", text, re.M))
    corners = faces.split()
    forms = {c.count("/") for c in corners}
    if not corners or "-" in faces or len(forms) != 1 or max(forms) > 2:
        return not corners
    try:  # `a//c` has no vt: -1 stands for it
        values = np.loadtxt([faces.replace("//", "/-1/").replace("/", " ")], np.int64, ndmin=1)
        # a corner with an empty part (`1/2/`) has the slashes of `1/2/3` but a number fewer:
        # the reshape failed, an internal error; the line loop reads such corners
        values = values.reshape(len(corners), -1)
    except ValueError:
        return False
    totals = [text.count(f"\n{key} ") + text.count(f"\n{key}\t") + text.startswith(f"{key} ")
              for key in ("v", "vt", "vn")]
    for column, total in zip(values.T, totals):
        used = column[column != -1]
        if len(used) and not (used.min() >= 1 and used.max() <= total):
            return False
    return True


def _find_bad_index(path: Path, text: str) -> None:
    """The face line with an index of 0 or out of range, as a SceneError naming it (none: what
    `_faces_in_range` could not read is in range)."""
    counts = {"v": 0, "vt": 0, "vn": 0}
    totals = dict(counts)
    for line in text.splitlines():
        words = line.split(None, 1)
        if words and words[0] in totals:
            totals[words[0]] += 1
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split()
        if not words:
            continue
        if words[0] in counts:
            counts[words[0]] += 1
        if words[0] != "f":
            continue
        for corner in words[1:]:
            for value, kind in zip(corner.split("/"), ("v", "vt", "vn")):
                try:
                    index = int(value)
                except ValueError:
                    continue  # empty (`1//3`), or trimesh's own parse error says what it is
                # negative: relative to the elements so far; positive: any of the file's
                if index == 0 or (index < 0 and -index > counts[kind]) or index > totals[kind]:
                    have = counts[kind] if index < 0 else totals[kind]
                    raise SceneError(
                        f"{path.name}: line {number} {line.strip()[:80]!r}: {kind} index "
                        f"{index} is out of range ({have} {kind} element"
                        f"{'' if have == 1 else 's'}; OBJ indices count from 1, or back "
                        f"from -1) (in {path})")


def load_obj(path: Path) -> Scene:
    import trimesh  # imported here: it is slow to import and only OBJ files need it

    text = _read_text(path, path.name)
    files = _mtl_files(path, text)
    colours, emission, textures, mtl = _parse_mtl_colours(path, files)
    _clamp_bright(path, colours)
    _check_elements(path, text, colours)
    # trimesh computes normals when a file has none; keep ours (area-weighted) in that case,
    # and the file's own when it has `vn` lines.
    has_normals = any(line.startswith("vn ") for line in text.splitlines())
    try:
        # Decoded here (UTF-8, undecodable bytes replaced) and handed over as UTF-8: trimesh's
        # own fallback decoding needs charset_normalizer, and one Latin-1 byte in a comment
        # would end in "No module named 'charset_normalizer'".
        # The resolver finds the mtllib and map_Kd files in the OBJ's folder, and trimesh
        # names the geometry after its file name: a name that is not UTF-8 (surrogates, from a
        # Latin-1 file system) ended in trimesh hashing its scene graph as UTF-8, an internal
        # error. The folder is kept as it is (only opened), the name made UTF-8.
        name = path.name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")

        class Resolver(trimesh.resolvers.FilePathResolver):
            def get(self, key):  # the merged .mtl (_for_trimesh), else the OBJ's folder
                return mtl.encode("utf-8") if key.strip() == _TRIMESH_MTL else super().get(key)

        tm = trimesh.load(io.BytesIO(_for_trimesh(text, files).encode("utf-8")),
                          file_type="obj", force="scene", process=False,
                          resolver=Resolver(path.parent / name))
    except Exception as e:  # trimesh raises assorted errors for broken files
        raise SceneError(f"{path.name}: could not be parsed as OBJ: {e} (in {path})") from e

    materials, by_name, meshes, used = [], {}, [], NameSet()
    for node in tm.graph.nodes_geometry:
        transform, geom_name = tm.graph[node]
        geom = tm.geometry[geom_name]
        if len(getattr(geom, "faces", ())) == 0:  # points / lines (trimesh Path) draw nothing
            continue
        visual = geom.visual
        uv = getattr(visual, "uv", None)
        if uv is not None and len(uv) == len(geom.vertices):
            uv = np.asarray(uv, np.float64).reshape(len(uv), -1)
            # `vt u` alone: OBJ's v defaults to 0 (an IndexError here, an internal error)
            v = uv[:, 1] if uv.shape[1] > 1 else np.zeros(len(uv))
            uv = np.column_stack([uv[:, 0], 1.0 - v])  # OBJ v goes up, glTF's goes down
        else:
            uv = None
        try:
            meshes.append(Mesh(
                name=unique_name(str(geom_name), used), positions=geom.vertices,
                indices=geom.faces, normals=geom.vertex_normals if has_normals else None, uvs=uv,
                material=_obj_material(getattr(visual, "material", None), colours, emission,
                                       textures, materials, by_name),
                transform=transform))
        except SceneError as e:
            raise SceneError(f"{path.name}: {e} (in {path})") from e
        except (ValueError, TypeError, IndexError) as e:  # trimesh made odd arrays of it
            raise SceneError(f"{path.name}: malformed OBJ geometry in {geom_name!r}: {e} "
                             f"(in {path})") from e
    if not meshes:
        raise SceneError(f"{path.name}: contains no faces (in {path})")
    return Scene(meshes=meshes, materials=materials, name=path.name)
