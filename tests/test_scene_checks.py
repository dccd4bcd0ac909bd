"""The scene checked where it is rendered, not only where it is loaded (audit 10, issues 10
and 17): a scene whose triangles all have zero area is refused like one with no triangles, and
the Python API's edits after load_scene (a NaN light intensity, an index past a mesh's
vertices, a NaN position) are refused in one line by the next render, at near-zero cost for a
still scene."""

from __future__ import annotations

import numpy as np
import pytest
from test_loader import GltfBuilder

from wgpu_il.errors import SceneError
from wgpu_il.scene import DirectionalLight, Mesh, PointLight, SpotLight
from wgpu_il.scenes.builtins import builtin_scene
from wgpu_il.scenes.load import load_scene

LIGHT = SpotLight.look_at((0, 3, 0), (0, 0, 0))
QUAD = [[0, 0, 0], [1, 0, 0], [0, 0, -1], [1, 0, -1]]


@pytest.mark.parametrize("case", ["zero scale", "degenerate"])
def test_a_scene_of_zero_area_is_refused_as_one_without_triangles(tmp_path, case):
    """All black with exit 0, before: a mesh node of scale 0 or only degenerate triangles."""
    b = GltfBuilder()
    if case == "zero scale":
        b.add("nodes", {"mesh": b.mesh(b.primitive(QUAD, (0, 1, 2, 1, 3, 2))), "scale": [0, 0, 0]})
    else:
        b.add("nodes", {"mesh": b.mesh(b.primitive([[0, 0, 0], [1, 1, 1], [2, 2, 2]]))})
    with pytest.raises(SceneError, match=r"^scene 'z\.gltf' has no triangles to render: all "
                                         rf"{2 if case == 'zero scale' else 1} have zero area "
                                         r"where they are placed \(a zero scale on their nodes, "
                                         r"or degenerate triangles\)$"):
        load_scene(b.write(tmp_path, "z"), light=LIGHT)


def test_one_mesh_of_area_is_enough(tmp_path):
    """A zero-scale node hiding some meshes is legal glTF (test_hardening renders one)."""
    b = GltfBuilder()
    mesh = b.mesh(b.primitive(QUAD, (0, 1, 2, 1, 3, 2)))
    b.add("nodes", {"mesh": mesh, "scale": [0, 0, 0]})
    b.add("nodes", {"mesh": mesh, "translation": [0, 1, 0]})
    assert load_scene(b.write(tmp_path, "h"), light=LIGHT).triangle_count == 4


@pytest.fixture(scope="module")
def renderer(gpu):
    from wgpu_il import Renderer

    return Renderer(32, 24, il="kernel", shadows="off")


def test_a_light_edited_to_nan_is_refused_by_the_next_render(renderer):
    scene = builtin_scene("cornell")
    light = PointLight((0, 0.3, 0), intensity=1.0)
    assert np.isfinite(renderer.render(scene, light=light, buffers=()).color).all()
    light.intensity = float("nan")
    with pytest.raises(SceneError, match=r"^light 'point': colour × intensity is not finite"):
        renderer.render(scene, light=light, buffers=())
    light.intensity, light.position = 1.0, np.array([0.0, np.inf, 0.0])
    with pytest.raises(SceneError, match=r"^light 'point' position is not finite"):
        renderer.render(scene, light=light, buffers=())


def test_an_index_edited_past_the_vertices_is_refused_and_then_renders_again(renderer):
    """The same Renderer had uploaded the scene: the new indices reach it by GpuScene.sync."""
    scene = builtin_scene("cornell")
    good = renderer.render(scene, buffers=()).color
    mesh = scene.meshes[0]
    indices = mesh.indices
    bad = indices.copy()
    bad[0, 0] = 999
    mesh.indices = bad
    with pytest.raises(SceneError, match=rf"^mesh {mesh.name!r}: an index refers past its 4 vertices"):
        renderer.render(scene, buffers=())
    with pytest.raises(SceneError, match="an index refers past"):  # checked again, not cached
        renderer.render(scene, buffers=())
    mesh.indices = indices
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, good)


def test_a_nan_position_is_the_loaders_one_line_not_the_grids_valueerror(gpu):
    from wgpu_il import Renderer

    scene = builtin_scene("cornell")
    positions = scene.meshes[0].positions.copy()
    positions[0, 0] = np.nan
    scene.meshes[0].positions = positions
    with pytest.raises(SceneError, match=r"^mesh 'floor': positions contain NaN or infinity$"):
        Renderer(32, 24, shadows="grid").render(scene, buffers=())


def test_a_moved_mesh_is_checked_where_it_is_placed(renderer):
    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    scene.meshes[1].transform = np.diag([1e12, 1, 1, 1]).astype(float)
    with pytest.raises(SceneError, match=r"node transform reaches 1e\+12, beyond ±1e\+09"):
        renderer.render(scene, buffers=())


def test_a_still_scene_is_not_checked_again(renderer, monkeypatch):
    """The whole check (core.numeric.check_scene) runs when the renderer uploads a scene afresh, not
    every frame: a still scene's frames pay ~0.4 µs for it (and still lights nothing)."""
    import wgpu_il.core.numeric as numeric
    import wgpu_il.renderer as module

    calls = []
    checked = numeric.check_scene
    monkeypatch.setattr(module, "check_scene", lambda s: calls.append(s) or checked(s))
    monkeypatch.setattr(numeric, "check_scene", lambda s: calls.append(s) or checked(s))
    scene = builtin_scene("cornell")
    for _ in range(3):
        renderer.render(scene, buffers=())
    assert calls == [scene]



@pytest.mark.parametrize("attr, value, match", [
    ("intensity", float("nan"), "is not finite"), ("intensity", -1.0, "non-negative"),
    ("intensity", 1e30, "exceeds 1e"), ("color", np.array([1, np.nan, 1.0]), "is not finite"),
    ("color", np.array([1, -1, 1.0]), "non-negative"),
    ("position", np.array([0, 1e10, 0.0]), "position reaches 1e"),
    ("position", np.array([np.nan, 0, 0.0]), "position is not finite"),
    ("direction", np.array([np.inf, 0, 0.0]), "direction is not finite"),
    ("range", -1.0, "range must be a positive"), ("range", float("nan"), "range must be a positive"),
])
def test_a_light_edited_after_a_frame_is_checked_by_the_next(attr, value, match):
    """view_uniforms packs a light anew when its values change: there check_light runs."""
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.lights.kinds import light_kind

    light = SpotLight.look_at((0, 1, 0), (0, 0, 0))
    views, bounds = ViewUniforms(), (np.full(3, -1.0), np.full(3, 1.0))
    views.light_views([light], [light_kind(light)], bounds, 64, 64)
    if attr == "position":
        getattr(light, attr)[:] = value  # in place, as the README's edits between frames may
    else:
        setattr(light, attr, value)
    with pytest.raises(SceneError, match=match):
        views.light_views([light], [light_kind(light)], bounds, 64, 64)


@pytest.mark.parametrize("edit, match", [
    (lambda c: c.world_from_camera.__setitem__((0, 3), np.nan), "is not finite"),
    (lambda c: c.world_from_camera.__setitem__((1, 3), 1e10), "reaches 1e"),
    (lambda c: c.world_from_camera[:3, :3].__imul__(2.0), "must be a rotation"),
    (lambda c: c.world_from_camera[:3, 2].__imul__(-1.0), "must be a rotation"),  # a mirror
    (lambda c: c.world_from_camera[:3, 2].__imul__(0.0), "must be a rotation"),
    (lambda c: c.world_from_camera.__setitem__((3, 0), 0.5), "must be a rotation"),
    (lambda c: setattr(c, "yfov", 1e-9), "below the smallest"),
    (lambda c: setattr(c, "yfov", 4.0), "must be below 180°"),
    (lambda c: setattr(c, "yfov", float("nan")),
     r"^camera field of view must be a finite angle in radians, got nan$"),
    (lambda c: setattr(c, "znear", -1.0), "znear"),
    (lambda c: setattr(c, "zfar", 1e-3), r"zfar \(0.001\) must exceed znear"),
    (lambda c: setattr(c, "aspect", float("inf")), "aspect ratio"),
])
def test_a_camera_edited_after_a_frame_is_checked_by_the_next(edit, match):
    """view_uniforms packs the camera anew when its values change: there check_camera runs (a
    scaled matrix had drawn rays and raster of two different cameras; a singular one raised
    numpy's LinAlgError from the inverse)."""
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.scene import Camera

    camera, views = Camera.look_at((0, 1, 3), (0, 1, 0)), ViewUniforms()
    views.camera(camera, 64, 48)
    edit(camera)
    with pytest.raises(SceneError, match=match):
        views.camera(camera, 64, 48)


def test_a_camera_passed_to_render_is_checked_and_a_good_one_renders_after(renderer):
    from wgpu_il.scene import Camera

    scene = builtin_scene("cornell")
    camera = Camera(np.diag([1.0, 1.0, 0.0, 1.0]))  # a zero Z axis
    camera.world_from_camera[:3, 3] = (0, 0.5, 2.5)
    with pytest.raises(SceneError, match=r"^camera: world_from_camera must be a rotation"):
        renderer.render(scene, camera=camera, buffers=())
    camera.world_from_camera[2, 2] = 1.0
    assert np.isfinite(renderer.render(scene, camera=camera, buffers=()).color).all()


# -- audit 11, A: what the constructors check holds for edited objects too -------------------

@pytest.mark.parametrize("attr, value, match", [
    ("outer_cone_angle", 1.55, r"^light 'spot' outer cone angle 88\.81° is above 85°"),
    ("outer_cone_angle", 3.0, r"^light 'spot' cone angles must satisfy 0 ≤ inner ≤ outer ≤ π/2"),
    ("inner_cone_angle", 1.0, r"^light 'spot' cone angles must satisfy 0 ≤ inner ≤ outer"),
    ("outer_cone_angle", "0.5", r"^light 'spot' outer cone angle must be a number, got '0\.5'$"),
    ("position", (0, 0.5), r"^light 'spot': position must be 3 numbers, got \(0, 0\.5\)$"),
    ("direction", np.zeros(2), r"^light 'spot': direction must be 3 numbers"),
    ("color", 2.0, r"^light 'spot': color must be 3 numbers, got 2\.0$"),
    ("intensity", "2", r"^light 'spot': intensity must be a number, got '2'$"),
])
def test_a_spot_edited_past_its_classs_rules_is_refused_by_the_next_frame(attr, value, match):
    """A 172° cone and an inner angle past the outer one rendered without a word (SpotLight
    refuses both); a 2-vector position ended in numpy's broadcast error in core/projection.py."""
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.lights.kinds import light_kind

    light = SpotLight.look_at((0, 1, 0), (0, 0, 0))
    views, bounds = ViewUniforms(), (np.full(3, -1.0), np.full(3, 1.0))
    views.light_views([light], [light_kind(light)], bounds, 64, 64)
    setattr(light, attr, value)
    with pytest.raises(SceneError, match=match):
        views.light_views([light], [light_kind(light)], bounds, 64, 64)


@pytest.mark.parametrize("edit, match", [
    (lambda m: setattr(m, "base_color", np.array([np.nan, 1, 1, 1])), "base colour must be 3 or 4"),
    (lambda m: setattr(m, "base_color", np.array([-1, 1, 1, 1.0])), "base colour must be 3 or 4"),
    (lambda m: (setattr(m, "emissive", np.ones(3)), setattr(m, "emissive_strength", -3.0)),
     "emissive strength must be a non-negative finite number, got -3"),
    (lambda m: setattr(m, "texture", np.full((4, 4, 4), 0.5, np.float32)),
     r"texture must be an H×W×3/4 uint8 image"),
    (lambda m: setattr(m, "base_color", "red"), "base colour must be 3 or 4 non-negative numbers, got 'red'"),
    # API audit 13: drawn as 1 without a word (5, 1, 1: white), an empty image a wgpu error,
    # double_sided="no" truthy (drawn two-sided)
    (lambda m: setattr(m, "base_color", np.array([5, 1, 1.0])),
     r"base colour components must be at most 1 \(an albedo; they are drawn as 1\), got 5, 1, 1: "
     r"brighten the light instead$"),
    (lambda m: setattr(m, "texture", np.zeros((0, 4, 4), np.uint8)),
     r"texture has no pixels \(shape \(0, 4, 4\)\): give at least 1×1, or None$"),
    (lambda m: setattr(m, "double_sided", "no"), r"double_sided must be True or False, got 'no'$"),
])
def test_a_material_edited_past_its_classs_rules_is_refused_by_the_next_frame(renderer, edit, match):
    """A NaN or negative base colour, a negative emissive strength and a float texture
    rendered without a word (the last as garbage texels)."""
    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    edit(scene.materials[0])
    with pytest.raises(SceneError, match=rf"^material 'white': {match}"):
        renderer.render(scene, buffers=())


@pytest.mark.parametrize("attr, value", [
    ("base_color", np.array([0.2, 0.5, 0.9])),         # RGB: numpy's broadcast error in gpu/layouts.py
    ("texture", np.full((4, 4, 3), 90, np.uint8)),      # RGB: wgpu's "overrunning the bounds"
    ("emissive", (0.5, 0.25, 0.0)),                     # a tuple: "can't multiply sequence"
])
def test_a_material_edited_as_its_constructor_accepts_renders_as_one_made_so(renderer, attr, value):
    import dataclasses

    from wgpu_il import Material

    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    setattr(scene.materials[0], attr, value)
    edited = renderer.render(scene, buffers=()).color
    made = dataclasses.replace(scene, materials=[
        Material(**{**vars(m), attr: value}) if i == 0 else m for i, m in enumerate(scene.materials)])
    np.testing.assert_array_equal(edited, renderer.render(made, buffers=()).color)


@pytest.mark.parametrize("edit, match", [
    (lambda m: setattr(m, "transform", np.eye(3)),
     r"^mesh 'floor': transform must be a 4×4 matrix, got an array of shape \(3, 3\)$"),
    (lambda m: setattr(m, "transform", np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                                                  [0.2, 0, 0, 1.0]])),
     r"^mesh 'floor': transform must be affine, its last row 0, 0, 0, 1, got 0\.2, 0, 0, 1$"),
    (lambda m: setattr(m, "positions", m.positions.tolist()),
     r"^mesh 'floor': positions must be a numpy array \(assign np\.asarray\(\.\.\.\)\), got list$"),
])
def test_a_mesh_edited_to_a_wrong_shape_or_type_is_one_line(renderer, edit, match):
    """An IndexError from gpu.scene.world_attributes, an AttributeError from core/numeric.py."""
    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    edit(scene.meshes[0])
    with pytest.raises(SceneError, match=match):
        renderer.render(scene, buffers=())
    assert np.isfinite(renderer.render(builtin_scene("cornell"), buffers=()).color).all()


def test_a_camera_edited_to_a_string_is_one_line(renderer):
    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    scene.cameras[0].yfov = "0.5"
    with pytest.raises(SceneError, match=r"^camera yfov must be a number, got '0\.5'$"):
        renderer.render(scene, buffers=())


# -- audit 11, B and F: the constructors refuse wrong shapes and types in one line ------------

def _mesh(positions=((0, 0, 0), (1, 0, 0), (0, 1, 0)), indices=(0, 1, 2), **kw):
    from wgpu_il import Mesh

    return Mesh("m", np.asarray(positions, dtype=float) if not isinstance(positions, str)
                else positions, indices, **kw)


@pytest.mark.parametrize("make, match", [
    # reshape(-1, 3) read 3 homogeneous points as 4 points of garbage, silently
    (lambda: _mesh(np.zeros((3, 4))), r"^mesh 'm': positions must be an N×3 array \(or N·3 flat "
                                      r"values\), got shape \(3, 4\)$"),
    (lambda: _mesh(np.zeros((6, 2))), r"got shape \(6, 2\)$"),
    (lambda: _mesh(indices=[0.5, 1, 2]), r"^mesh 'm': indices must be whole numbers ≥ 0$"),  # was 0
    (lambda: _mesh(indices=[-1, 1, 2]), r"^mesh 'm': indices must be whole numbers ≥ 0, got -1$"),
    (lambda: _mesh(indices=[0, 1]), r"^mesh 'm': indices must be an M×3 array"),
    (lambda: _mesh(transform=np.eye(3)), r"^mesh 'm': transform must be a 4×4 matrix"),
    (lambda: _mesh(material="x"), r"^mesh 'm': material must be an index into Scene\.materials"),
    (lambda: _mesh(normals=np.zeros((3, 4))), r"^mesh 'm': normals must be an N×3 array"),
    # API audit 13: uint32 wrapped 2^40 to 0 and 2^32 + 1 to 1, a triangle of other vertices
    (lambda: _mesh(indices=np.array([0, 1, 2 ** 40])),
     r"^mesh 'm': an index \(1099511627776\) is beyond 2\^32 − 1, the largest a uint32 index "
     r"buffer holds$"),
    (lambda: _mesh(indices=np.array([0, 1, 2 ** 32 + 1], np.uint64)), r"is beyond 2\^32 − 1"),
    (lambda: _mesh(indices=np.array([0, 1, 2 ** 33], np.float32)), r"is beyond 2\^32 − 1"),
    # the upper 3×4 alone places the vertices: a projective last row was dropped unseen
    (lambda: _mesh(transform=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0.5, 1]]),
     r"^mesh 'm': transform must be affine, its last row 0, 0, 0, 1, got 0, 0, 0\.5, 1$"),
    # numpy's raw ComplexWarning, the imaginary parts dropped; a float64 1e39 called NaN
    (lambda: Mesh("m", np.zeros((3, 3), complex), [0, 1, 2]),
     r"^mesh 'm': positions must be an N×3 array of numbers, got complex numbers \(take \.real, "
     r"or abs\(\)\)$"),
    (lambda: _mesh(np.array([[0, 0, 0], [1e39, 0, 0], [0, 1, 0]])),
     r"^mesh 'm': positions contain NaN or infinity \(in float32: beyond ±3\.4e38\)$"),
    (lambda: _mesh(transform=np.full((4, 4), np.nan)),
     r"^mesh 'm': transform must be finite numbers, got \[\[nan"),
])
def test_a_mesh_of_wrong_shapes_is_refused_not_reinterpreted(make, match):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # one line, no raw numpy warning before it
        with pytest.raises(SceneError, match=match):
            make()


def test_flat_and_whole_float_arrays_are_still_meshes():
    m = _mesh(np.zeros(9), indices=[0.0, 1.0, 2.0], material=np.int64(0))
    assert m.positions.shape == (3, 3) and m.indices.tolist() == [[0, 1, 2]]
    assert type(m.material) is int


@pytest.mark.parametrize("make, match", [
    ("Camera(yfov='1')", r"^camera yfov must be a number, got '1'$"),
    ("Camera(world_from_camera=np.eye(3))", r"^camera world_from_camera must be a 4×4 matrix"),
    ("Camera(world_from_camera='x')", r"^camera world_from_camera must be a 4×4 matrix, got 'x'$"),
    ("SpotLight((0, 1, 0), (0, -1, 0), outer_cone_angle='0.5')",
     r"^spot outer cone angle must be a number"),
    ("SpotLight((0, 1, 0), (0, -1, 0), intensity=None)", r"^light intensity must be a number"),
    ("PointLight('abc')", r"^point light position must be 3 finite numbers, got 'abc'$"),
    ("DirectionalLight('down')", r"^directional light direction must be 3 finite numbers"),
    ("Material(base_color='red')", r"^material 'default': base colour must be 3 or 4"),
    ("Material(emissive_strength=None)", r"^material 'default': emissive strength must be a number"),
    ("Scene(meshes='abc')", r"^Scene meshes must be a list of Mesh objects, got 'abc'$"),
    # API audit 13: "'SpotLight' object is not iterable", "'Camera' object is not
    # subscriptable" at the first frame
    ("Scene(lights=SpotLight((0, 1, 0), (0, -1, 0)))",
     r"^Scene lights must be a list of lights, got one SpotLight: Scene\(lights=\[\.\.\.\]\)$"),
    ("Scene(cameras=Camera())",
     r"^Scene cameras must be a list of Camera objects, got one Camera: Scene\(cameras=\[\.\.\.\]\)$"),
    ("Scene(lights=5)", r"^Scene lights must be a list of lights, got 5$"),
    # numpy's "operands could not be broadcast" / "could not convert string to float"
    ("Camera.look_at((0, 0, 1), (0, 0))", r"^target must be 3 finite numbers, got \(0, 0\)$"),
    ("SpotLight.look_at((0, 1, 0), 'x')", r"^spot light target must be 3 finite numbers, got 'x'$"),
])
def test_scene_classes_refuse_wrong_types_in_one_line(make, match):
    """Python's "'<' not supported between instances of 'float' and 'str'" and numpy's "could
    not convert string to float" / "cannot reshape array of size 9" before."""
    import wgpu_il

    with pytest.raises(SceneError, match=match):
        eval(make, {"np": np, **{n: getattr(wgpu_il, n) for n in (
            "Camera", "SpotLight", "PointLight", "DirectionalLight", "Material", "Scene")}})


def test_an_uploaded_array_edited_in_place_fails_at_the_edit_and_a_new_one_renders(renderer):
    """The upload compares a mesh's arrays and a material's textures by identity: an edit in
    place rendered the old geometry without a word (audit 11). Uploaded, they are read-only."""
    scene = builtin_scene("cornell")
    before = renderer.render(scene, buffers=()).color
    mesh = scene.meshes[-1]
    for array in (mesh.positions, mesh.normals, mesh.indices):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = array[1]
    with pytest.raises(ValueError, match="read-only"):
        mesh.positions += 0.05  # in place, as `+=` on an array is
    mesh.positions = mesh.positions + np.float32(0.05)  # a new array: uploaded again
    after = renderer.render(scene, buffers=()).color
    assert not np.array_equal(before, after)
    assert not mesh.positions.flags.writeable  # the new one is frozen in its turn


def test_an_uploaded_texture_is_read_only(renderer):
    from wgpu_il.scene import Material

    scene = builtin_scene("cornell")
    texture = np.full((4, 4, 4), 200, np.uint8)
    scene.materials[0] = Material(texture=texture)
    renderer.render(scene, buffers=())
    with pytest.raises(ValueError, match="read-only"):
        scene.materials[0].texture[0, 0] = 0


def test_a_scene_takes_any_iterable_of_meshes_and_keeps_a_list_given():
    """Scene(meshes=(m for m in ...)): the type check consumed the generator, and the scene
    rendered as one without triangles (API audit 13)."""
    from wgpu_il import Scene

    cornell = builtin_scene("cornell")
    meshes, materials = cornell.meshes, cornell.materials
    scene = Scene((m for m in meshes), iter(materials))
    assert scene.meshes == meshes and scene.materials == materials and scene.triangle_count > 0
    lights = [LIGHT]
    assert Scene(meshes, materials, lights=lights).lights is lights  # the caller's list stays
    assert Scene(tuple(meshes), tuple(materials), lights=(LIGHT,)).lights == [LIGHT]


def test_a_gltf_node_matrix_with_a_projective_row_is_refused(tmp_path):
    """Dropped without a word before: the mesh rendered untransformed (API audit 13)."""
    b = GltfBuilder()
    b.add("nodes", {"mesh": b.mesh(b.primitive(QUAD, (0, 1, 2, 1, 3, 2))),
                    "matrix": [1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]})
    with pytest.raises(SceneError, match=r"nodes\[0\] has a malformed transform: matrix must "
                                         r"have 16 finite numbers, its last row 0, 0, 0, 1"):
        load_scene(b.write(tmp_path, "p"), light=LIGHT)


@pytest.mark.parametrize("make, match", [
    (lambda M: M(base_color=(1.2, 0.5, 0.5)), r"base colour components must be at most 1"),
    (lambda M: M(emissive_texture=np.zeros((4, 0, 3), np.uint8)), r"emissive texture has no pixels"),
    (lambda M: M(double_sided=None), r"double_sided must be True or False, got None$"),
])
def test_a_material_refuses_what_it_would_not_draw_as_given(make, match):
    from wgpu_il import Material

    with pytest.raises(SceneError, match=rf"^material 'default': {match}"):
        make(Material)
    assert Material(double_sided=np.bool_(True)).double_sided is True


def test_a_gltf_base_colour_above_one_is_held_as_drawn(tmp_path):
    """The loader warns that it is drawn as 1 (test_gltf_materials), and holds it so: the
    material is valid as the renderer checks it, and an export writes what was drawn."""
    b = GltfBuilder()
    b.add("materials", {"pbrMetallicRoughness": {"baseColorFactor": [5, 0.5, 1, 1]}})
    b.add("nodes", {"mesh": b.mesh(b.primitive(QUAD, (0, 1, 2, 1, 3, 2), material=0))})
    with pytest.warns(UserWarning, match="drawn as 1"):
        scene = load_scene(b.write(tmp_path, "b"), light=LIGHT)
    assert scene.materials[0].base_color.tolist() == [1, 0.5, 1, 1]


def test_a_trimesh_mesh_given_for_a_mesh_is_told_how_to_wrap_it(renderer):
    """API audit 13: "must be a list of Mesh objects" named neither the stranger nor the fix."""
    import trimesh

    from wgpu_il import Scene

    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    with pytest.raises(SceneError, match=r"; wrap a trimesh mesh as Mesh\(name, mesh\.vertices, "
                                         r"mesh\.faces\)$"):
        Scene([box])
    scene = builtin_scene("cornell")
    scene.meshes.append(box)
    with pytest.raises(SceneError, match=r"^scene 'cornell': meshes\[7\] must be a wgpu_il\.Mesh, "
                                         r"got Trimesh; wrap a trimesh mesh as Mesh\(name, "
                                         r"mesh\.vertices, mesh\.faces\)$"):
        renderer.render(scene, buffers=())
    scene.meshes[7] = Mesh("box", box.vertices, box.faces)  # as it says: rendered
    assert renderer.render(scene, buffers=()).stats["triangles"] == 34 + 12


def test_set_transform_takes_a_tiny_scale_and_a_zero_one(renderer):
    """set_transform refused |det| < 1e-12 as "singular (zero scale)" (API audit 13): a model in
    micrometres scaled by 1e-6 to metres (det 1e-18) with it, and a zero scale, which glTF and
    `mesh.transform = ...` take (it hides the mesh)."""
    from wgpu_il import Renderer

    flat = Renderer(32, 24, il="off", shadows="off")
    cornell = builtin_scene("cornell")
    box = cornell.meshes[5]
    micro = builtin_scene("cornell")
    micro.meshes[5] = Mesh("box_um", box.positions * np.float32(1e6), box.indices, box.material)
    micro.set_transform("box_um", box.transform @ np.diag([1e-6, 1e-6, 1e-6, 1.0]))
    np.testing.assert_array_equal(flat.render(micro, buffers=()).color,
                                  flat.render(cornell, buffers=()).color)
    hidden, without = builtin_scene("cornell"), builtin_scene("cornell")
    hidden.set_transform(box.name, np.diag([0.0, 0.0, 0.0, 1.0]))
    del without.meshes[5]
    np.testing.assert_array_equal(flat.render(hidden, buffers=()).color,
                                  flat.render(without, buffers=()).color)


def test_a_mesh_name_two_meshes_share_is_refused_where_one_is_asked_for():
    """set_transform("m", ...) moved the first of two meshes named "m" without a word (API
    audit 13): names need not be unique in a scene built in code, one asked for must be."""
    from wgpu_il import Scene

    first, second = (Mesh("m", QUAD, [0, 1, 2]) for _ in range(2))
    scene = Scene([first, second])
    with pytest.raises(SceneError, match=r"^scene 'scene' has 2 meshes named 'm': give them "
                                         r"distinct names, or set mesh\.transform on the one meant$"):
        scene.set_transform("m", np.eye(4))
    second.name = "n"
    assert scene.set_transform("n", np.eye(4)) is second and scene.mesh("m") is first


def test_the_array_given_to_a_mesh_is_read_only_once_uploaded_as_the_mesh_is(renderer):
    """Mesh keeps a float32 (N, 3) array as a view of it (and uint32 indices so): the upload
    froze the view, not the caller's array, so `verts += d` after a frame went through and the
    next frame drew the old geometry without a word, while a new renderer drew the new (API
    audit 13; closing note 11 had called it rare: it is every float32 array given)."""
    from wgpu_il import Scene

    cornell = builtin_scene("cornell")
    verts = np.array(QUAD, np.float32) * np.float32(0.2)
    faces = np.array([[0, 2, 1], [1, 2, 3]], np.uint32)
    scene = Scene([Mesh("quad", verts, faces)] + cornell.meshes, cornell.materials,
                  cornell.cameras, cornell.lights)
    # the mesh's own copy (core.arrays.own_array, API audit 14: other views of the caller's memory
    # cannot be frozen), and the array given read-only all the same
    assert not np.shares_memory(verts, scene.meshes[0].positions)
    renderer.render(scene, buffers=())
    with pytest.raises(ValueError, match="read-only"):
        verts += np.float32([0, 0.1, 0])  # refused at the caller's line, not ignored
    with pytest.raises(ValueError, match="read-only"):
        faces[0, 0] = 1


@pytest.mark.parametrize("make, edit", [
    (lambda: SpotLight.look_at((0, 0.5, 0), (0, 0, 0)),
     {"color": [1.0, 0.5, 0.25], "position": (0.05, 0.5, 0.0), "intensity": np.float32(2)}),
    (lambda: PointLight((0, 0.4, 0), intensity=0.2), {"color": (1, 0.5, 0.25), "position": [0, 0.3, 0]}),
    (lambda: __import__("wgpu_il").DirectionalLight((0.2, -1, 0.1)), {"color": [0.5, 1, 1]}),
])
def test_a_light_edited_to_lists_renders_as_one_made_with_them(renderer, make, edit):
    """check_light takes 3 numbers of any sequence, but a colour assigned as a list or tuple
    then ended in "can't multiply sequence by non-int of type 'float'" (radiant_color; API
    audit 13). The edited light renders as one constructed with the same values."""
    import dataclasses

    scene = builtin_scene("cornell")
    light = make()
    renderer.render(scene, light=light, buffers=())
    for name, value in edit.items():
        setattr(light, name, value)
    edited = renderer.render(scene, light=light, buffers=()).color
    made = dataclasses.replace(make(), **edit)
    np.testing.assert_array_equal(edited, renderer.render(scene, light=made, buffers=()).color)


def test_a_camera_matrix_edited_to_a_list_renders_as_the_array_does(renderer):
    """cam.world_from_camera = matrix.tolist() passed the camera checks and ended in "list
    indices must be integers or slices, not tuple" (Camera.position; API audit 13). It is
    taken as Camera takes it."""
    scene = builtin_scene("cornell")
    before = renderer.render(scene, buffers=()).color
    scene.cameras[0].world_from_camera = scene.cameras[0].world_from_camera.tolist()
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, before)
    assert isinstance(scene.camera.world_from_camera, np.ndarray)


def _base_edits():
    """(what the caller gives a Mesh as positions, an edit of the memory behind it through an
    object the mesh cannot freeze) pairs: another view of the same base, a view of the array
    given, a bytearray behind np.frombuffer."""
    big = np.zeros((8, 3), np.float32)
    big[:4] = np.array(QUAD, np.float32) * np.float32(0.2)
    sibling = big[:4]  # the caller's second view of big, made before the Mesh

    def edit_sibling():
        sibling[:, 1] += np.float32(0.3)

    owned = np.array(QUAD, np.float32) * np.float32(0.2)
    flat = owned.reshape(-1)  # a view of the array given, made before the Mesh

    def edit_flat():
        flat[1::3] += np.float32(0.3)

    raw = bytearray((np.array(QUAD, np.float32) * np.float32(0.2)).tobytes())

    def edit_raw():
        moved = np.frombuffer(raw, np.float32).copy()
        moved[1::3] += np.float32(0.3)
        raw[:] = moved.tobytes()

    return {"another view of the base": (big[:4], edit_sibling),
            "a view of the array given": (owned, edit_flat),
            "a bytearray under np.frombuffer": (np.frombuffer(raw, np.float32), edit_raw)}


@pytest.mark.parametrize("assigned", [False, True], ids=["given", "assigned"])
@pytest.mark.parametrize("case", list(_base_edits()))
def test_editing_the_memory_behind_a_meshs_array_cannot_make_a_stale_image(renderer, case,
                                                                          assigned):
    """Mesh froze the arrays it viewed and their base, but the caller's other views of that
    memory (and a bytearray behind np.frombuffer) stayed writable: an edit through them after a
    frame changed the mesh unseen, and the next frame drew the stale upload while a new
    renderer drew the edited mesh (API audit 14). The mesh now holds its own copy: every
    renderer draws what the mesh holds, before and after the edit; an array assigned to a made
    mesh (`mesh.positions = v`) as one given to the constructor."""
    from wgpu_il import Renderer, Scene

    given, edit = _base_edits()[case]
    cornell = builtin_scene("cornell")
    faces = np.array([[0, 2, 1], [1, 2, 3]], np.uint32)
    if assigned:
        quad = Mesh("quad", np.array(QUAD, np.float32), faces)
        quad.positions = given.reshape(-1, 3)  # assigned arrays are N×3 (core.numeric.check_mesh)
    else:
        quad = Mesh("quad", given, faces)
    scene = Scene([quad] + cornell.meshes, cornell.materials, cornell.cameras, cornell.lights)
    held = quad.positions.copy()
    before = renderer.render(scene, buffers=()).color
    edit()
    np.testing.assert_array_equal(quad.positions, held)  # the edit did not reach the mesh
    again = renderer.render(scene, buffers=()).color
    fresh = Renderer(**vars(renderer.settings)).render(scene, buffers=()).color
    np.testing.assert_array_equal(again, fresh)  # no stale upload: what the mesh holds
    np.testing.assert_array_equal(again, before)


@pytest.mark.parametrize("assigned", [False, True], ids=["given", "assigned"])
def test_editing_the_image_behind_a_texture_cannot_make_a_stale_image(renderer, assigned):
    """A texture given as a view (one image of an atlas) was frozen with its base at the upload,
    but another view of that image the caller held stayed writable: an edit through it after a
    frame changed the texture unseen (the next frame drew the stale upload, a new renderer the
    edit; API audit 14). The material holds its own copy, also of an image assigned later."""
    from wgpu_il import Renderer
    from wgpu_il.scene import Material

    atlas = np.full((2, 4, 4, 4), 200, np.uint8)
    sibling = atlas[0]  # the caller's second view of the atlas's first image
    scene = builtin_scene("cornell")
    if assigned:
        scene.materials[0].texture = atlas[0]
    else:
        scene.materials[0] = Material(texture=atlas[0])
    before = renderer.render(scene, buffers=()).color
    sibling[...] = 20
    again = renderer.render(scene, buffers=()).color
    fresh = Renderer(**vars(renderer.settings)).render(scene, buffers=()).color
    np.testing.assert_array_equal(again, fresh)
    np.testing.assert_array_equal(again, before)


@pytest.mark.parametrize("edit, match", [
    (lambda m: setattr(m, "material", 7), r"^mesh 'floor' refers to material 7, but the scene "
                                          r"has 3$"),
    (lambda m: setattr(m, "material", 1.5), r"^mesh 'floor': material must be an index into "
                                            r"Scene\.materials, got 1\.5$"),
    (lambda m: setattr(m, "material", "1"), r"^mesh 'floor': material must be an index"),
    (lambda m: setattr(m, "indices", np.array([[0, 1, 2.5]])),
     r"^mesh 'floor': indices must be an integer array \(assign np\.asarray\(\.\.\., "
     r"np\.uint32\)\), got dtype float64$"),
    (lambda m: setattr(m, "positions", np.zeros((4, 2), np.float32)),
     r"^mesh 'floor': positions must be N×3 and indices M×3 arrays$"),
    # as Mesh() says it; it was "an index refers past its 4 vertices" (review19)
    (lambda m: setattr(m, "indices", np.array([[0, 1, -1]])),
     r"^mesh 'floor': indices must be whole numbers ≥ 0, got -1$"),
    (lambda m: setattr(m, "uvs", [[0, 0]] * 4), r"^mesh 'floor': uvs must be a numpy array"),
])
def test_a_mesh_edited_after_a_frame_is_refused_by_name_before_its_upload(renderer, edit, match):
    """The upload of a scene rendered before wrote what changed, then checked it: a material
    index of 7 ended in "list index out of range", 1.5 or "1" in a TypeError, float indices in
    numpy's IndexError, an N×2 positions array in a matmul ValueError, uvs assigned as a list
    in wgpu's "Invalid data_length" (API audit 14). Checked first now, the scene renders again
    once the edit is undone."""
    scene = builtin_scene("cornell")
    before = renderer.render(scene, buffers=()).color
    floor = scene.meshes[0]
    kept = {name: getattr(floor, name) for name in ("material", "indices", "positions", "uvs")}
    edit(floor)
    with pytest.raises(SceneError, match=match):
        renderer.render(scene, buffers=())
    for name, value in kept.items():
        setattr(floor, name, value)
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, before)


def test_a_transform_assigned_as_a_list_renders_as_the_array(renderer):
    """Its winding test indexed the list ("list indices must be integers or slices, not
    tuple"); check_placement takes it as Mesh does."""
    scene = builtin_scene("cornell")
    renderer.render(scene, buffers=())
    moved = np.eye(4)
    moved[0, 3] = 0.05
    scene.meshes[5].transform = moved.tolist()
    as_list = renderer.render(scene, buffers=()).color
    scene.meshes[5].transform = moved
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, as_list)


def test_scene_objects_compare_by_identity_so_lists_of_them_work():
    """`scene.lights.remove(light)`, `.index(light)` and `light in lights` raised numpy's "truth
    value of an array ... is ambiguous" for any two lights (the dataclass == met their position
    arrays), so did `==` of two cameras and the list methods over two meshes of one name, and
    no light could be a set member or a dict key (API audit 14)."""
    from wgpu_il import Camera, DirectionalLight, Material, PointLight

    spots = [SpotLight.look_at((0, 1, 0), (0, 0, 0)), SpotLight.look_at((1, 1, 0), (0, 0, 0))]
    points = [PointLight((0, 1, 0)), PointLight((0, 2, 0))]
    suns = [DirectionalLight((0, -1, 0)), DirectionalLight((0.1, -1, 0))]
    boxes = [Mesh("box", np.array(QUAD, np.float32), [[0, 2, 1]]),
             Mesh("box", np.array(QUAD, np.float32) + np.float32(1), [[0, 2, 1]])]
    cameras = [Camera.look_at((0, 0, 1), (0, 0, 0)), Camera.look_at((0, 0, 2), (0, 0, 0))]
    materials = [Material("m", texture=np.zeros((2, 2, 4), np.uint8)),
                 Material("m", texture=np.ones((2, 2, 4), np.uint8))]
    for pair in (spots, points, suns, boxes, cameras, materials):
        assert pair.index(pair[1]) == 1 and pair[1] in pair and pair[0] != pair[1]
        assert len({pair[0], pair[1]}) == 2 and pair[0] == pair[0]
        pair.remove(pair[1])
        assert len(pair) == 1
    scene = builtin_scene("cornell4")
    light = scene.lights[2]
    scene.lights.remove(light)
    assert light not in scene.lights and len(scene.lights) == 3


@pytest.mark.parametrize("make, said", [
    (lambda: PointLight((0, 1, 0), intensity=float("nan")), "intensity nan"),
    (lambda: DirectionalLight((0, -1, 0), intensity=float("inf")), "intensity inf"),
    (lambda: SpotLight.look_at((0, 1, 0), (0, 0, 0), intensity=-2.0), "intensity -2.0"),
    (lambda: PointLight((0, 1, 0), color=(1, -1, 1)), "colour [1.0, -1.0, 1.0]"),
])
def test_a_new_light_s_bad_intensity_is_told_as_it_is(make, said):
    """A NaN or infinite intensity was told "must be non-negative", which says the wrong thing:
    the message says finite too, and gives the values."""
    with pytest.raises(SceneError, match="must be finite and non-negative") as raised:
        make()
    assert said in str(raised.value)


def test_a_mistyped_mesh_name_gets_the_nearest():
    scene = builtin_scene("cornell")
    with pytest.raises(SceneError, match=r"no mesh named 'flor' \(did you mean 'floor'\?\)"):
        scene.mesh("flor")
    with pytest.raises(SceneError, match=r"no mesh named 'zzzz'; it has"):
        scene.mesh("zzzz")
