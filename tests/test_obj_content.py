"""OBJ/MTL content that trimesh reads silently or wrongly (audit 10, issues 8 and 9): MTL `Ke`
emission, `l` / `p` elements, face index 0, out-of-range `vt` / `vn` indices and undefined
`usemtl` names. No GPU."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from wgpu_il.errors import SceneError
from wgpu_il.scenes.load import load_scene, require_camera_and_light

QUAD = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n"


def _write(folder, name, text):
    path = folder / name
    path.write_text(text)
    return path


def _load(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    return scene, [str(w.message) for w in caught]


def test_mtl_ke_is_the_materials_emission(tmp_path):
    """`Ke` was read for nothing: the lamp of an emissive-only OBJ did not emit, and the file was
    refused for having no light, with advice to add a glTF extension."""
    _write(tmp_path, "e.mtl", "newmtl lamp\nKd 0.8 0.8 0.8\nKe 50 40 30\nnewmtl white\nKd 0.8 0.8 0.8\n")
    path = _write(tmp_path, "e.obj", "mtllib e.mtl\n" + QUAD + "usemtl white\nf 1 3 2\n"
                  "usemtl lamp\nf 1 4 3\n")
    scene, caught = _load(path)
    assert caught == []
    by_name = {m.name: m for m in scene.materials}
    # the same radiance as glTF's emissiveFactor × emissiveStrength: W/(sr·m²) per unit of RGB
    np.testing.assert_array_equal(by_name["lamp"].emissive_radiance, np.float32([50, 40, 30]))
    assert by_name["lamp"].emits and not by_name["white"].emits
    camera = load_scene("cornell").camera
    scene.cameras.append(camera)
    assert require_camera_and_light(scene) == (camera, None)  # its lamp lights it


def test_an_obj_without_light_is_told_of_mtl_ke_not_a_gltf_extension(tmp_path):
    scene, _ = _load(_write(tmp_path, "plain.obj", QUAD + "f 1 3 2\n"))
    scene.cameras.append(load_scene("cornell").camera)
    with pytest.raises(SceneError, match=r"'plain\.obj' has no light: add an emissive material "
                                         r"\(MTL Ke\) to the file, or pass light=") as error:
        require_camera_and_light(scene)
    assert "KHR_lights_punctual" not in str(error.value)


def test_lines_and_points_are_warned_as_skipped(tmp_path):
    scene, caught = _load(_write(tmp_path, "lines.obj", QUAD + "l 1 2\nl 2 3 4\np 3\nf 1 3 2\n"))
    assert scene.triangle_count == 1
    assert caught == ["lines.obj: only faces are drawn; skipped: 2 line elements (l), "
                      "1 point element (p)"]


def test_faces_of_fewer_than_three_corners_are_warned_as_skipped(tmp_path):
    """`f 1 4`, `f 2` and a bare `f`: trimesh dropped them without a word."""
    text = QUAD + "f 1 3 2\nf 1 4\nf 2\nf\nf 1 2 4\n"
    scene, caught = _load(_write(tmp_path, "short.obj", text))
    assert scene.triangle_count == 2
    line = QUAD.count("\n") + 2
    assert caught == [f"short.obj: 3 faces with fewer than 3 corners skipped (the first on line "
                      f"{line}: 'f 1 4')"]


@pytest.mark.parametrize("face, what", [
    ("f 0 1 2", r"line 8 'f 0 1 2': v index 0 is out of range \(4 v elements; OBJ indices "
                r"count from 1"),
    ("f 1/9 3/3 2/2", r"line 8 'f 1/9 3/3 2/2': vt index 9 is out of range \(3 vt elements"),
    ("f 1/1/2 3/3/1 2/2/1", r"line 9 .*: vn index 2 is out of range \(1 vn element;"),
    ("f 1//-2 3//1 2//1", r"line 9 .*: vn index -2 is out of range \(1 vn element;"),
])
def test_bad_face_indices_are_one_line_errors_naming_the_line(tmp_path, face, what):
    """A face index 0 (OBJ counts from 1) was drawn anyway, and a `vt` past the file's was
    accepted; both silently."""
    normal = "vn 0 1 0\n" if "vn" in what else ""
    path = _write(tmp_path, "bad.obj", QUAD + normal + face + "\n")
    with pytest.raises(SceneError, match=r"^bad\.obj: " + what):
        load_scene(path)


@pytest.mark.parametrize("faces", ["f 1//1 3//1 2//1\r\nf 1//1 4//1 3//1\r\n",  # no vt, CRLF
                                   "f 1 3 2\nf 1/1/1 4/2/1 3/3/1\n",  # corners of mixed forms
                                   "f 1/1 3/3 2/2 4/1\n"])  # a quad
def test_faces_in_range_load_without_a_word(tmp_path, faces):
    """The numpy screen (obj._faces_in_range) and the line loop behind it agree on these."""
    scene, caught = _load(_write(tmp_path, "ok.obj", QUAD + "vn 0 1 0\n" + faces))
    assert caught == [] and scene.triangle_count == 2


def test_relative_indices_in_range_still_load(tmp_path):
    scene, caught = _load(_write(tmp_path, "rel.obj", QUAD + "vn 0 1 0\nf -4/-3/-1 -2/-1/-1 -3/-2/-1\n"))
    assert caught == [] and scene.triangle_count == 1


def test_an_undefined_usemtl_is_warned(tmp_path):
    _write(tmp_path, "m.mtl", "newmtl red\nKd 1 0 0\n")
    path = _write(tmp_path, "um.obj", "mtllib m.mtl\n" + QUAD + "usemtl nosuch\nf 1 3 2\n"
                  "usemtl red\nf 1 4 3\n")
    scene, caught = _load(path)
    assert scene.triangle_count == 2
    assert caught == ["um.obj: usemtl 'nosuch' not defined in its .mtl files: drawn with the "
                      "default material"]


def test_mtl_kd_above_one_is_drawn_as_one_and_said(tmp_path):
    """API audit 13: Kd 2 was drawn as 1 without a word (glTF's baseColorFactor above 1 is
    warned); a Material now refuses components above 1, so the loader clamps them and says so."""
    _write(tmp_path, "k.mtl", "newmtl hot\nKd 2 0.5 1.5\nnewmtl fine\nKd 0.5 0.5 0.5\n")
    path = _write(tmp_path, "k.obj", "mtllib k.mtl\n" + QUAD + "usemtl hot\nf 1 3 2\n"
                  "usemtl fine\nf 1 4 3\n")
    scene, caught = _load(path)
    assert caught == ["k.obj: Kd components above 1 (a diffuse albedo) are drawn as 1: "
                      "'hot' (2, 0.5, 1.5)"]
    by_name = {m.name: m for m in scene.materials}
    assert by_name["hot"].base_color[:3].tolist() == [1, 0.5, 1]
    assert by_name["fine"].base_color[:3].tolist() == [0.5, 0.5, 0.5]


@pytest.mark.parametrize("kd", ["inf 0.5 0.5", "1e39 0.5 0.5"])
def test_mtl_kd_past_float32_is_refused_not_drawn_as_one(tmp_path, kd):
    """Review 13: the clamp of Kd above 1 took `Kd inf` and `Kd 1e39` (infinite in float32) for
    albedos above 1 and rendered them white with exit 0, where Material refused them before (and
    glTF's baseColorFactor past float32 still is: tests/hostile, material-colour-huge)."""
    _write(tmp_path, "k.mtl", f"newmtl hot\nKd {kd}\n")
    path = _write(tmp_path, "k.obj", "mtllib k.mtl\n" + QUAD + "usemtl hot\nf 1 3 2\n")
    with pytest.raises(SceneError, match=r"^k\.obj: material 'hot': base colour must be 3 or 4 "
                                         r"non-negative numbers"):
        _load(path)


def test_an_obj_whose_name_and_folder_are_not_utf8_loads_with_its_mtl(tmp_path):
    """A Latin-1 file name (os.fsdecode gives it surrogates) ended in an internal error:
    trimesh names the geometry after the file and hashes its scene graph as UTF-8. The MTL
    beside it, in a folder whose name is not UTF-8 either, is still found."""
    import os

    folder = tmp_path / os.fsdecode(b"d\xe9j\xe0")
    folder.mkdir()
    (folder / "m.mtl").write_text("newmtl a\nKd 0.25 0.5 0.75\n")
    path = folder / os.fsdecode(b"caf\xe9-\xff.obj")
    path.write_text("mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = load_scene(path)
    mesh, = scene.meshes
    assert np.asarray(mesh.indices).size == 3 and "\ufffd" in mesh.name
    np.testing.assert_allclose(scene.materials[mesh.material].base_color[:3], [0.25, 0.5, 0.75])


def _textured_obj(tmp_path, png: bytes):
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 0.5 0.6 0.7\nmap_Kd t.png\n")
    (tmp_path / "t.png").write_bytes(png)
    path = tmp_path / "s.obj"
    path.write_text("mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                    "f 1/1 2/2 3/3\n")
    return path


def _png(width, height) -> bytes:
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (width, height), (200, 120, 40)).save(out, "PNG")
    return out.getvalue()


@pytest.mark.parametrize("damage", ["not an image", "truncated stream"])
def test_an_undecodable_map_kd_is_refused_not_dropped(tmp_path, damage):
    """trimesh drops a map_Kd it cannot open (a log line below the CLI's level): the
    material was drawn untextured without a word. A stream damaged past its header failed
    later, in our conversion, as an internal error (OSError). Both are one SceneError naming
    the MTL's map_Kd, as a glTF image that does not decode is."""
    good = _png(64, 64)
    png = b"garbage\n" if damage == "not an image" else good[:60] + b"\xff" * 40 + good[100:]
    path = _textured_obj(tmp_path, png)
    with pytest.raises(SceneError, match=r"s\.obj: .*m\.mtl map_Kd t\.png is not a decodable PNG "
                                         r"or JPEG image") as info:
        load_scene(path)
    assert "\n" not in str(info.value)


def test_a_map_kd_bomb_is_refused_from_its_header(tmp_path):
    """A PNG declaring 20000×20000 texels (400 M, beyond 16384²) whose data is a few bytes:
    PIL refuses it when opening (DecompressionBombError), and trimesh dropped the texture
    without a word. Refused in one line from the header, before any decoding, as a glTF
    image is (decode_image)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    bomb = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
    with pytest.raises(SceneError, match=r"map_Kd t\.png is not a decodable PNG or JPEG image "
                                         r"\(DecompressionBombError: Image size \(400000000 pixels"):
        load_scene(_textured_obj(tmp_path, bomb))


def test_a_good_map_kd_still_loads(tmp_path):
    scene = load_scene(_textured_obj(tmp_path, _png(3, 2)))
    texture = scene.materials[0].texture
    assert texture.shape == (2, 3, 4) and tuple(texture[0, 0]) == (200, 120, 40, 255)


def test_corners_with_an_empty_last_part_load(tmp_path):
    """`f 1/2/ 3/1/ 4/2/` after `v/vt/vn` faces: the same slashes and a number fewer per
    corner, so the numpy index check's reshape raised ValueError (outside its try), an
    internal error. The line loop reads them; trimesh draws both triangles."""
    import logging

    path = tmp_path / "s.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\n"
                    "f 1/1/1 2/2/1 3/1/1\nf 1/2/ 3/1/ 4/2/\n")
    logging.disable(logging.WARNING)  # trimesh's "unable to use sparse matrix" without scipy
    try:
        mesh, = load_scene(path).meshes
    finally:
        logging.disable(logging.NOTSET)
    assert np.asarray(mesh.indices).shape == (2, 3)


def test_a_vt_of_one_component_reads_v_as_zero(tmp_path):
    """`vt u` alone (OBJ: v and w default to 0) gave trimesh N×1 UVs, and our v flip raised
    IndexError, an internal error."""
    path = tmp_path / "s.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0.25\nvt 0.5\nvt 0.75\nf 1/1 2/2 3/3\n")
    mesh, = load_scene(path).meshes
    np.testing.assert_allclose(mesh.uvs, [[0.25, 1], [0.5, 1], [0.75, 1]])  # glTF's v is 1 - v


def test_an_mtllib_name_with_a_nul_is_warned_as_missing(tmp_path):
    """A NUL in an mtllib (or map_Kd) name: os.path raised ValueError ("embedded null byte"),
    an internal error. No file has such a name: warned and skipped as a missing one is."""
    path = tmp_path / "s.obj"
    path.write_bytes(b"mtllib m.m\0tl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=r"mtllib refers to 'm\.m\\x00tl', a name with a NUL"):
        mesh, = load_scene(path).meshes


@pytest.mark.parametrize("mtllib", ["mtllib a.mtl b.mtl\n", "mtllib a.mtl\nmtllib b.mtl\n"])
def test_every_mtllib_file_gives_its_materials(tmp_path, mtllib):
    """trimesh reads the first `mtllib` line only, and `mtllib a.mtl b.mtl` as one file name:
    the materials of b.mtl (or of both) were lost and their faces drawn white, unsaid."""
    (tmp_path / "a.mtl").write_text("newmtl A\nKd 1 0 0\n")
    (tmp_path / "b.mtl").write_text("newmtl B\nKd 0 1 0\n")
    path = _write(tmp_path, "s.obj", mtllib + QUAD + "usemtl A\nf 1 2 3\nusemtl B\nf 1 3 4\n")
    scene, caught = _load(path)
    colours = sorted(scene.materials[m.material].base_color[:3].tolist() for m in scene.meshes)
    assert colours == [[0, 1, 0], [1, 0, 0]] and caught == []


def test_a_one_value_kd_or_ke_is_grey_and_keeps_the_file_s_materials(tmp_path):
    """MTL: "g and b are optional; if only r is specified, g and b are assumed equal to r".
    `Kd 0.5` was skipped by our reader and made trimesh drop every material of the file: the
    meshes drawn with the default white material, and Ke 0.25 not emitted, unsaid."""
    (tmp_path / "m.mtl").write_text("newmtl grey\nKd 0.5\nKe 0.25\nnewmtl red\nKd 1 0 0\n")
    path = _write(tmp_path, "s.obj", "mtllib m.mtl\n" + QUAD + "usemtl grey\nf 1 2 3\n"
                  "usemtl red\nf 1 3 4\n")
    scene, caught = _load(path)
    by_name = {scene.materials[m.material].name: scene.materials[m.material] for m in scene.meshes}
    np.testing.assert_allclose(by_name["grey"].base_color, [0.5, 0.5, 0.5, 1])
    np.testing.assert_allclose(by_name["grey"].emissive, [0.25, 0.25, 0.25])
    np.testing.assert_allclose(by_name["red"].base_color, [1, 0, 0, 1])
    with pytest.raises(SceneError, match=r"m\.mtl: malformed line 'Kd 0\.5 0\.5': Kd takes r, or r g b"):
        (tmp_path / "m.mtl").write_text("newmtl grey\nKd 0.5 0.5\n")
        load_scene(path)
