"""The procedural atrium (issue 3): triangle count follows the detail parameter, closed parts are
watertight with outward normals, the built-in names work, glTF round trip, it renders."""

import math

import numpy as np
import pytest

from wgpu_il import SceneError, load_scene
from wgpu_il.scenes.atrium import MAX_DETAIL, atrium_for_triangles, atrium_triangle_count, make_atrium

CLOSED = ("columns_0", "columns_1", "arcades_0", "arcades_1", "slabs", "walls", "blocker")


@pytest.fixture(scope="module")
def atrium():
    return make_atrium(1)


def test_triangle_count_follows_the_formula():
    counts = [make_atrium(d).triangle_count for d in (1, 2, 3)]
    assert counts == [atrium_triangle_count(d) for d in (1, 2, 3)]
    assert counts == [3648 * d * d + 5696 * d + 236 for d in (1, 2, 3)]  # the documented formula
    assert all(a < b for a, b in zip(counts, counts[1:]))  # monotone
    assert 9_000 <= counts[0] <= 11_000  # ~10k at detail 1


def test_triangle_targets():
    assert atrium_for_triangles(10_000) == 1
    for target in (1e4, 1e5, 1e6):
        d = atrium_for_triangles(target)
        assert abs(atrium_triangle_count(d) - target) / target < 0.2, (target, d)
    assert atrium_triangle_count(atrium_for_triangles(1e6)) >= 1_000_000
    assert atrium_for_triangles(1) == 1 and atrium_for_triangles(1e12) == MAX_DETAIL
    with pytest.raises(SceneError):
        atrium_for_triangles(-5)


def test_a_million_triangles():
    d = atrium_for_triangles(1e6)
    scene = make_atrium(d)
    assert scene.triangle_count == atrium_triangle_count(d) >= 1_000_000


@pytest.mark.parametrize("name", CLOSED)
def test_closed_parts_are_watertight_and_face_out(atrium, name):
    import trimesh

    mesh = atrium.mesh(name)
    tm = trimesh.Trimesh(mesh.world_positions(), mesh.indices, process=True)  # merges by position
    assert tm.is_watertight, name
    assert tm.is_winding_consistent, name
    assert tm.volume > 0, name  # counter-clockwise seen from outside: outward normals


def test_normals_agree_with_counter_clockwise_winding(atrium):
    for mesh in atrium.meshes:
        p = mesh.world_positions().astype(np.float64)[mesh.indices]
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        shading = mesh.world_normals()[mesh.indices].sum(axis=1)
        assert np.all(np.sum(face * shading, axis=1) > 0), mesh.name


def test_layout(atrium):
    names = [m.name for m in atrium.meshes]
    cloths = [m for m in atrium.meshes if m.name.startswith("cloth_")]
    assert len(cloths) == 6
    colours = {tuple(atrium.materials[m.material].base_color[:3]) for m in cloths}
    assert len(colours) == 3  # red, green, blue
    for c in colours:
        assert max(c) >= 0.7 and sorted(c)[1] <= 0.2  # bright, saturated
    assert all(atrium.materials[m.material].double_sided for m in cloths)
    assert "blocker" in names and "floor" in names
    lo, hi = atrium.bounds()
    assert lo[1] == pytest.approx(0.0) and 9 < hi[1] < 11  # two storeys, in metres
    assert atrium.camera is not None and atrium.light is not None


def test_blocker_offset_moves_only_the_blocker(atrium):
    moved = make_atrium(1, blocker_offset=1.5)
    for a, b in zip(atrium.meshes, moved.meshes):
        if a.name == "blocker":
            np.testing.assert_allclose(b.world_positions() - a.world_positions(),
                                       np.tile([1.5, 0, 0], (len(a.positions), 1)), atol=1e-5)
            np.testing.assert_array_equal(a.positions, b.positions)  # a transform change
        else:
            np.testing.assert_array_equal(a.positions, b.positions)
    with pytest.raises(SceneError):
        make_atrium(1, blocker_offset=math.inf)


def test_builtin_names():
    assert load_scene("atrium").triangle_count == atrium_triangle_count(1)
    assert load_scene("atrium:2").triangle_count == atrium_triangle_count(2)
    for bad in ("atrium:x", "atrium:0", f"atrium:{MAX_DETAIL + 1}"):
        with pytest.raises(SceneError):
            load_scene(bad)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_round_trip(tmp_path, suffix):
    from wgpu_il.scenes.export import export_gltf

    scene = make_atrium(2, blocker_offset=0.5)
    back = load_scene(export_gltf(scene, tmp_path / f"atrium{suffix}"))
    assert back.triangle_count == scene.triangle_count
    assert [m.name for m in back.meshes] == [m.name for m in scene.meshes]
    np.testing.assert_allclose(back.mesh("blocker").world_positions(),
                               scene.mesh("blocker").world_positions(), atol=1e-5)
    assert [m.double_sided for m in back.materials] == [m.double_sided for m in scene.materials]


def test_renders(gpu):
    from wgpu_il import Renderer

    scene = make_atrium(1)
    frame = Renderer(32, 24, rsm_size=32, kernel=3).render(scene, buffers=())
    assert frame.stats["triangles"] == scene.triangle_count
    assert np.all(np.isfinite(frame.color)) and frame.color.max() > 0
