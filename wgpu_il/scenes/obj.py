"""Wavefront OBJ (+MTL) scenes, through trimesh, with the MTL colours read by us."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..messages import warn
from ..scene import Material, Mesh, Scene
from .files import resolve_inside, rgba8, unique_name


def _obj_side_file(obj_path: Path, name: str, what: str, quiet: bool = False) -> Path | None:
    """A file an OBJ/MTL refers to (mtllib, map_Kd), inside the OBJ's folder; None (with a
    warning) when it is missing, since OBJ viewers render such files anyway. `quiet`: None,
    without a word, also for one outside the folder (side_files: the loader says so)."""
    try:
        return resolve_inside(obj_path.parent, name, f"{obj_path.name}: {what}")
    except SceneError as e:
        if quiet:
            return None
        if "does not exist" not in str(e):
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
    return _obj_side_file(obj_path, words[-1], f"{mtl.name} {words[0]}", quiet)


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
    """(name -> [Kd r, g, b, d], name -> Ke r, g, b) read as floats: trimesh rounds Kd to 8
    bits, we want it exact, and it drops Ke. Texture maps are only checked here (that they stay
    inside the folder); trimesh loads them."""
    colours: dict[str, list[float]] = {}
    emission: dict[str, list[float]] = {}
    current = None
    for f in files:
        for line in f.read_text(errors="replace").splitlines():
            words = line.split()
            if not words:
                continue
            try:
                if words[0] == "newmtl" and len(words) > 1:
                    current = " ".join(words[1:])
                    colours[current] = [1.0, 1.0, 1.0, 1.0]
                elif words[0] == "Kd" and current is not None and len(words) >= 4:
                    colours[current][:3] = [float(w) for w in words[1:4]]
                elif words[0] == "d" and current is not None and len(words) >= 2:
                    colours[current][3] = float(words[1])
                elif words[0] == "Ke" and current is not None and len(words) >= 4:
                    emission[current] = [float(w) for w in words[1:4]]
                elif words[0].startswith("map_"):
                    _map_file(obj_path, f, words)
            except ValueError as e:
                raise SceneError(f"{f.name}: malformed line {line.strip()!r}: {e}") from e
    return colours, emission


def _obj_material(tm_material, colours, emission, materials, by_name) -> int:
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
    image = getattr(tm_material, "image", None)
    texture = rgba8(image) if image is not None else None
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
    """What trimesh reads silently, or wrongly: `l` / `p` elements are dropped (warned, as glTF
    points and lines are), a `usemtl` the .mtl files do not define is drawn with the default
    material (warned), and face indices trimesh does not check are refused in one line naming
    the line: 0 (OBJ counts from 1; trimesh took it as vertex 1, or the last) and `vt` / `vn`
    indices past the file's (the vertex index trimesh refuses itself)."""
    if not _faces_in_range(text):
        _find_bad_index(path, text)
    elements = re.findall(r"^[ \t]*([lp])[ \t]", text, re.M)
    skipped = {k: elements.count(k) for k in ("l", "p")}
    undefined = []
    for name in re.findall(r"^[ \t]*usemtl[ \t]+(.*?)\s*$", text, re.M):
        name = " ".join(name.split())
        if name and name not in materials and name not in undefined:
            undefined.append(name)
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
    except ValueError:
        return False
    values = values.reshape(len(corners), -1)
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

    text = path.read_text(errors="replace")
    colours, emission = _parse_mtl_colours(path, _mtl_files(path, text))
    _clamp_bright(path, colours)
    _check_elements(path, text, colours)
    # trimesh computes normals when a file has none; keep ours (area-weighted) in that case,
    # and the file's own when it has `vn` lines.
    has_normals = any(line.startswith("vn ") for line in text.splitlines())
    try:
        # Decoded here (UTF-8, undecodable bytes replaced) and handed over as UTF-8: trimesh's
        # own fallback decoding needs charset_normalizer, and one Latin-1 byte in a comment
        # would end in "No module named 'charset_normalizer'".
        tm = trimesh.load(io.BytesIO(text.encode("utf-8")), file_type="obj", force="scene",
                          process=False, resolver=trimesh.resolvers.FilePathResolver(path))
    except Exception as e:  # trimesh raises assorted errors for broken files
        raise SceneError(f"{path.name}: could not be parsed as OBJ: {e} (in {path})") from e

    materials, by_name, meshes, used = [], {}, [], set()
    for node in tm.graph.nodes_geometry:
        transform, geom_name = tm.graph[node]
        geom = tm.geometry[geom_name]
        if len(getattr(geom, "faces", ())) == 0:  # points / lines (trimesh Path) draw nothing
            continue
        visual = geom.visual
        uv = getattr(visual, "uv", None)
        if uv is not None and len(uv) == len(geom.vertices):
            uv = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])  # OBJ v goes up, glTF's goes down
        else:
            uv = None
        try:
            meshes.append(Mesh(
                name=unique_name(str(geom_name), used), positions=geom.vertices,
                indices=geom.faces, normals=geom.vertex_normals if has_normals else None, uvs=uv,
                material=_obj_material(getattr(visual, "material", None), colours, emission,
                                       materials, by_name),
                transform=transform))
        except SceneError as e:
            raise SceneError(f"{path.name}: {e} (in {path})") from e
        except (ValueError, TypeError, IndexError) as e:  # trimesh made odd arrays of it
            raise SceneError(f"{path.name}: malformed OBJ geometry in {geom_name!r}: {e} "
                             f"(in {path})") from e
    if not meshes:
        raise SceneError(f"{path.name}: contains no faces (in {path})")
    return Scene(meshes=meshes, materials=materials, name=path.name)
