"""Path-traced references (issue 13, part 4): Mitsuba follows our conventions (analytic spot
over a plane, directional light, one-bounce integral, textures, double-sided surfaces, camera
rays), and the renderer's fidelity against the committed references of the built-in scenes does
not slip back (that part needs only the committed files, not Mitsuba)."""

import json
import math

import numpy as np
import pytest

from wgpu_il.fidelity import compare as fc
from wgpu_il.fidelity.reference import NO_MESH, Reference, check_reference_matches, edge_free, load_reference

from conftest import plane_mesh, spot_radiance


def _mitsuba():
    from wgpu_il.fidelity.mitsuba_scene import ReferenceUnavailable, import_mitsuba

    try:
        return import_mitsuba()
    except ReferenceUnavailable as e:
        pytest.skip(f"Mitsuba reference renderer unavailable ({e})")


def _render(scene, width, height, spp=2):
    _mitsuba()
    from wgpu_il.fidelity.reference import render_reference

    return render_reference(scene, width, height, spp)


def mitsuba_spot_radiance(light, albedo, x, n):
    """The same with Mitsuba's built-in `spot` falloff (linear in the angle between the cones):
    what a reference made with it would show instead."""
    v = light.position - x
    r2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(r2)[..., None]
    angle = np.arccos(np.clip(np.sum(-to_light * light.direction, -1), -1, 1))
    ramp = (light.outer_cone_angle - angle) / (light.outer_cone_angle - light.inner_cone_angle)
    f = np.where(angle <= light.inner_cone_angle, 1.0, np.clip(ramp, 0, 1))
    return np.asarray(albedo) / math.pi * light.radiant_color * (
        f * np.maximum(np.sum(n * to_light, -1), 0) / r2)[..., None]


# ----------------------------------------------------------------------------- Mitsuba conventions


@pytest.mark.parametrize("double_sided", [False, True], ids=["single-sided", "double-sided-from-behind"])
def test_reference_spot_over_plane_is_analytic(spot_over_plane, double_sided):
    """L = ρ/π·I·f(α)·cosθ/r² at every pixel centre, f the glTF falloff, not Mitsuba's own;
    a double-sided plane lit and seen from behind its normal shades the same."""
    scene = spot_over_plane
    if double_sided:
        flipped = plane_mesh()
        flipped.indices = flipped.indices[:, ::-1].copy()
        flipped.normals = -flipped.normals
        scene.meshes = [flipped]
        scene.materials[0].double_sided = True
    ref = _render(scene, 48, 40)
    # the plane fills the view; Embree may let a ray through the diagonal edge now and then
    hit = ref.mesh != NO_MESH
    assert hit.mean() > 0.99
    x = ref.position.astype(np.float64)[hit]
    expected = spot_radiance(scene.light, 0.5, x, np.array([0.0, 1.0, 0.0]))
    peak = expected.max()
    assert peak > 0.1 and (expected[..., 0] == 0).any()  # the view spans the cone's edge
    np.testing.assert_allclose(ref.direct[hit], expected, rtol=2e-4, atol=2e-5 * peak)
    mitsuba_own = mitsuba_spot_radiance(scene.light, 0.5, x, np.array([0.0, 1.0, 0.0]))
    assert np.abs(mitsuba_own - expected).max() > 0.05 * peak  # the test tells them apart
    assert np.abs(ref.indirect).max() < 1e-6  # a plane cannot light itself


def test_reference_directional_light_is_analytic(spot_over_plane):
    """Lux read as W/m²: L = ρ/π·c·E·cosθ."""
    from wgpu_il import DirectionalLight

    scene = spot_over_plane
    sun = DirectionalLight(direction=[0.3, -1.0, 0.2], color=[1.0, 0.9, 0.7], intensity=3.0)
    scene.lights = [sun]
    ref = _render(scene, 24, 24)
    expected = 0.5 / math.pi * sun.radiant_color * float(-sun.direction[1])
    np.testing.assert_allclose(ref.direct, np.broadcast_to(expected, ref.direct.shape), rtol=1e-5)


def _quad(name, corners, normal, material):
    from wgpu_il import Mesh

    return Mesh(name, positions=corners, indices=[[0, 1, 2], [0, 2, 3]], material=material,
                normals=np.tile(normal, (4, 1)))


def test_reference_one_bounce_matches_numeric_integral():
    """Indirect = exactly one diffuse bounce: a wall lit only by a spot-lit floor receives
    L = ρ_w/π ∫ L_floor cosθ_floor cosθ_wall / r² dA (integrated here on a 250² grid), and
    the floor, which sees only the unlit wall, receives none."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    floor = _quad("floor", [[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]], [0, 1, 0], 0)
    wall = _quad("wall", [[1, 0, -1], [1, 0, 1], [1, 1, 1], [1, 1, -1]], [-1, 0, 0], 1)
    # a 40° cone from 1 m up lights a disk of radius 0.84 on the floor and none of the wall
    light = SpotLight([0, 1, 0], [0, -1, 0], intensity=10.0, inner_cone_angle=math.radians(30),
                      outer_cone_angle=math.radians(40))
    camera = Camera.look_at((-0.6, 0.5, 0.0), (1.0, 0.5, 0.0), yfov_degrees=40)
    rho_floor, rho_wall = 0.6, 0.5
    scene = Scene([floor, wall], [Material("floor", [rho_floor] * 3),
                                  Material("wall", [rho_wall] * 3)], [camera], [light])
    ref = _render(scene, 32, 32, spp=512)
    on_wall = ref.valid & (ref.mesh == 1)
    on_floor = ref.valid & (ref.mesh == 0)
    assert on_wall.sum() > 300 and on_floor.sum() > 20
    assert np.abs(ref.direct[on_wall]).max() == 0  # the wall is outside the cone

    n = 250
    u = (np.arange(n) + 0.5) / n * 2 - 1
    fx, fz = np.meshgrid(u, u)
    y = np.stack([fx, np.zeros_like(fx), fz], -1).reshape(-1, 3)
    floor_radiance = spot_radiance(light, rho_floor, y, np.array([0.0, 1.0, 0.0]))[:, 0]
    keep = floor_radiance > 0
    y, floor_radiance, area = y[keep], floor_radiance[keep], (2 / n) ** 2
    p = ref.position[on_wall].astype(np.float64)
    # 64 wall pixels × the floor grid at a time, by component: the same operations in the same
    # order as one (pixels, grid, 3) array (bit-identical, checked), without its ~0.5 GB of
    # temporaries, which took 16 of this test's 24 s
    irradiance = []
    for rows in range(0, len(p), 64):
        vx, vy, vz = (p[rows:rows + 64, None, k] - y[None, :, k] for k in range(3))  # floor → wall
        r2 = vx * vx + vy * vy + vz * vz
        cos_floor = vy / np.sqrt(r2)
        cos_wall = vx / np.sqrt(r2)  # wall normal −X: cos = −n·(−v̂) = v̂_x
        irradiance.append(np.sum(floor_radiance * cos_floor * cos_wall / r2, -1) * area)
    irradiance = np.concatenate(irradiance)
    expected = rho_wall / math.pi * irradiance
    got = ref.indirect[on_wall][:, 0].astype(np.float64)
    noise = ref.info["indirect_noise_rel_rmse"]
    assert noise < 0.03
    error = np.sqrt(np.mean((got - expected) ** 2) / np.mean(expected ** 2))
    assert error < 3 * noise + 0.004, (error, noise)
    assert abs(got.sum() / expected.sum() - 1) < 0.005
    assert np.abs(ref.indirect[on_floor]).max() < 1e-6


def test_reference_texture_and_camera_match_renderer(spot_over_plane):
    """Base-colour texture (sRGB decode × factor, bilinear, repeat, glTF uv origin top-left)
    and camera (pixel centres, yfov, aspect, orientation) exactly as our renderer: the
    reference's direct light and hit positions equal the G-buffer's on a non-square image."""
    from wgpu_il import Renderer

    scene = spot_over_plane
    mesh = scene.meshes[0]
    mesh.uvs = np.array([[0, 0], [3, 0], [3, 3], [0, 3]], np.float32)  # repeats 3×
    texture = np.array([[[255, 40, 40, 255], [40, 255, 40, 255], [40, 40, 255, 255]],
                        [[250, 250, 20, 255], [20, 20, 20, 255], [200, 120, 250, 255]]], np.uint8)
    scene.materials[0].texture = texture
    scene.materials[0].base_color = np.array([0.9, 0.8, 1.0, 1.0], np.float32)
    scene.light.outer_cone_angle = math.radians(80)  # light the whole view
    w, h = 56, 40
    ref = _render(scene, w, h)
    frame = Renderer(w, h, il="off").render(scene, buffers=["direct", "gbuffer.position"])
    ours = frame.buffers["direct"][..., :3]
    position = frame.buffers["gbuffer.position"][..., :3]
    valid = ref.valid
    np.testing.assert_allclose(position[valid], ref.position[valid], atol=4e-3)  # float16 file
    # The GPU's bilinear weights have 8 bits of sub-texel precision (lavapipe, as Vulkan's
    # minimum-plus): up to 1/512 of the contrast between neighbouring texels, 6e-4 of the peak
    # measured here; a flipped uv axis, a missing sRGB decode or factor, or nearest filtering
    # would be off by tens of percent
    np.testing.assert_allclose(ours[valid], ref.direct[valid], rtol=0, atol=1.5e-3 * ours.max())
    assert ours[valid].std() > 0.2 * ours[valid].mean()  # the texture shows


# ----------------------------------------------------------------------------- measures


def _toy_reference(h=9, w=12):
    mesh = np.zeros((h, w), np.uint8)
    mesh[:, w // 2:] = 1
    normal = np.tile([0.0, 0.0, 1.0], (h, w, 1))
    position = np.zeros((h, w, 3))
    position[..., 0], position[..., 1] = np.meshgrid(np.arange(w), np.arange(h))
    position[..., 2] = -5.0
    valid = edge_free(mesh, normal, position, np.zeros(3))
    rng = np.random.default_rng(3)
    return Reference(direct=rng.random((h, w, 3), np.float32), indirect=rng.random((h, w, 3), np.float32),
                     mesh=mesh, position=position.astype(np.float32), valid=valid,
                     info={"scene": "toy", "indirect_noise_rel_rmse": 0.0})


def test_edge_mask_drops_pixels_next_to_another_mesh_or_plane():
    ref = _toy_reference()
    w = ref.valid.shape[1]
    assert not ref.valid[:, w // 2 - 1: w // 2 + 1].any()  # both sides of the mesh boundary
    assert ref.valid[:, : w // 2 - 1].all() and ref.valid[:, w // 2 + 1:].all()
    mesh = np.zeros((5, 5), np.uint8)
    mesh[0, 0] = NO_MESH  # background: an edge for its neighbours
    position = np.zeros((5, 5, 3))
    position[..., 2] = -1.0
    position[4, 4, 2] = -1.5  # a step off the plane
    valid = edge_free(mesh, np.tile([0.0, 0.0, 1.0], (5, 5, 1)), position, np.zeros(3))
    assert not valid[:2, :2].any() and not valid[3:, 3:].any() and valid[2, 2]


def test_measures_of_exact_and_scaled_images():
    ref = _toy_reference()
    exact = fc.measure(ref.direct, ref.indirect, ref)
    assert exact["direct_rel_rmse"] == 0 and exact["indirect_rel_rmse"] == 0
    assert all(abs(v - 1) < 1e-6 for v in exact["indirect_share"].values())
    half = fc.measure(ref.direct * 1.25, ref.indirect * 0.5, ref)
    assert abs(half["direct_rel_rmse"] - 0.25) < 1e-6 and abs(half["indirect_rel_rmse"] - 0.5) < 1e-6
    assert set(half["indirect_share"]) == {"whole", "top", "middle", "bottom"}
    assert all(abs(v - 0.5) < 1e-6 for v in half["indirect_share"].values())
    # thirds partition the rows; shares weigh by energy
    top = ref.indirect.copy()
    top[3:] = 0
    shares = fc.measure(ref.direct, top, ref)["indirect_share"]
    assert abs(shares["top"] - 1) < 1e-6 and shares["middle"] == 0 and shares["bottom"] == 0


# ----------------------------------------------------------------------------- committed references

def test_committed_references_match_the_builtin_scenes():
    from wgpu_il.scenes.builtins import builtin_scene

    for name in ("cornell", "occluder"):
        ref = load_reference(name)
        check_reference_matches(ref, builtin_scene(name))
        assert ref.size == (256, 256) and ref.info["spp"] >= 1024
        assert ref.info["indirect_noise_rel_rmse"] < 0.05
        assert 0.5 < ref.valid.mean() < 1
        assert ref.info["single_sided_back_faces_seen"] == 0
        assert np.isfinite(ref.direct).all() and np.isfinite(ref.indirect).all()
        assert ref.indirect[ref.valid].sum() > 0.05 * ref.direct[ref.valid].sum()
    moved = builtin_scene("cornell")
    moved.lights[0].intensity *= 1.01
    with pytest.raises(Exception, match="another version"):
        check_reference_matches(load_reference("cornell"), moved)


def _cli(capsys, *argv):
    from wgpu_il.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_reference_pair_is_written_whole_or_not_at_all(tmp_path):
    """A NAME.json that cannot be written (here a folder of its name) leaves the existing
    NAME.npz as it was: the .npz was renamed into place first, beside the old .json."""
    from wgpu_il.fidelity.bounce2 import save_two_bounce
    from wgpu_il.fidelity.reference import save_reference
    from wgpu_il.output import files as wio

    h, w = 4, 5
    ref = Reference(direct=np.ones((h, w, 3), np.float32), indirect=np.zeros((h, w, 3), np.float32),
                    mesh=np.zeros((h, w), np.uint8), position=np.zeros((h, w, 3), np.float32),
                    valid=np.ones((h, w), bool), info={"scene": "cornell"})
    two = {"indirect2": np.zeros((h, w, 3), np.float32),
           "indirect1": np.zeros((h, w, 3), np.float32), "info": {"scene": "cornell"}}
    for save, npz, meta in ((lambda: save_reference(ref, tmp_path), "cornell.npz", "cornell.json"),
                            (lambda: save_two_bounce(two, tmp_path, "cornell"),
                             "cornell_bounce2.npz", "cornell_bounce2.json")):
        (tmp_path / npz).write_bytes(b"the old reference")
        (tmp_path / meta).mkdir()
        with pytest.raises(wio.OutputError, match=f"cannot write {tmp_path / meta}"):
            save()
        assert (tmp_path / npz).read_bytes() == b"the old reference"
        (tmp_path / meta).rmdir()
        save()
        assert (tmp_path / npz).read_bytes() != b"the old reference"
        assert json.loads((tmp_path / meta).read_text()) == {"scene": "cornell"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "cornell.json", "cornell.npz", "cornell_bounce2.json", "cornell_bounce2.npz"]
    assert wio.live_temporaries() == []


def test_cli_reference_round_trip(tmp_path, capsys):
    """`wgpu-il reference` writes NAME.npz + NAME.json that `compare-reference --reference`
    reads; with the IL off our indirect share is 0 and the direct light matches."""
    _mitsuba()
    code, out, err = _cli(capsys, "reference", "cornell", "-o", str(tmp_path), "--spp", "2",
                          "--size", "24x20", "-q")
    assert code == 0, err
    assert (tmp_path / "cornell.npz").is_file() and (tmp_path / "cornell.json").is_file()
    info = json.loads((tmp_path / "cornell.json").read_text())
    assert info["width"] == 24 and info["height"] == 20 and info["spp"] >= 2
    code, out, err = _cli(capsys, "compare-reference", "cornell", "--reference",
                          str(tmp_path / "cornell.npz"), "--il", "off", "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["indirect_share"]["whole"] == 0 and result["indirect_rel_rmse"] == 1
    assert result["direct_rel_rmse"] < 0.5


def test_cli_compare_reference_with_the_committed_one(capsys):
    code, out, err = _cli(capsys, "compare-reference", "cornell", "--il", "off")
    assert code == 0, err
    assert "direct   rel. RMSE" in out and "ceiling 0.0 %" in out


@pytest.mark.parametrize("argv, message", [
    (["compare-reference", "cornell", "--width", "100"], "the reference is 256×256"),
    (["compare-reference", "occluder", "--light", "spot:0,1,0:0,0,0:10"], "another version"),
    (["compare-reference", "cornell", "--reference", "/nonexistent/x.npz"], "no reference"),
    (["compare-reference", "cornell", "--bounces", "2"], "drop --bounces 2"),
    (["reference", "cornell", "--spp", "1"], "--spp must be at least 2"),
    (["reference", "cornell", "--size", "2x2"], "--size"),
    (["reference", "cornell", "-o", "/nonexistent/folder"], "no such folder"),
])
def test_cli_reference_errors_are_one_line(capsys, argv, message):
    code, out, err = _cli(capsys, *argv)
    assert code == 1 and message in err and err.count("\n") == 1 and "Traceback" not in err, err



def test_a_reference_too_small_to_have_a_pixel_off_an_edge_is_refused_before_mitsuba(
        capsys, monkeypatch, tmp_path):
    """`reference --size 3x3` wrote a reference with no edge-free pixel (the Cornell box has
    none below 8 rows), which only compare-reference refused: refused up front now, naming the
    least size, before Mitsuba is imported (here it cannot be)."""
    import sys

    monkeypatch.setitem(sys.modules, "mitsuba", None)  # `import mitsuba` raises ImportError
    monkeypatch.setitem(sys.modules, "drjit", None)
    for size in ("3x3", "7x64", "64x7"):
        code, out, err = _cli(capsys, "reference", "cornell", "--size", size, "--spp", "2",
                              "-o", str(tmp_path), "-q")
        assert (code, out, err.count("\n")) == (1, "", 1), err
        assert f"--size '{size}': width and height must be in 8..8192" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_scene_with_no_pixel_off_an_edge_is_refused_before_the_tracing(monkeypatch):
    """At 8×8 and up a scene small in the picture may still have no edge-free pixel: refused
    after the camera rays' hits, before a single light path is traced or a file written."""
    _mitsuba()
    from wgpu_il.errors import WgpuIlError
    from wgpu_il.fidelity import reference
    from wgpu_il.scenes.builtins import builtin_scene

    monkeypatch.setattr(reference, "edge_free", lambda mesh, *a: np.zeros(mesh.shape, bool))
    monkeypatch.setattr(reference, "_trace", lambda *a, **k: pytest.fail("traced"))
    for name in ("cornell", "cornell_lamp"):  # a punctual light; emitters alone
        with pytest.raises(WgpuIlError, match=r"at 8×8 has no pixel to compare: each lies"):
            reference.render_reference(builtin_scene(name), 8, 8, 2)

#: The renderer's fidelity against the committed references (docs/FIDELITY.md's table),
#: measured on lavapipe at 256². A figure that slips back by more than MARGIN fails: rel. RMSEs
#: may not grow, energy shares may not move further from 100 %. After an improvement, tighten
#: the figures here (and rerun examples/fidelity_table.py).
RECORDED = {
    # the default: the kernel as near field (VPL level 1) + the coarse VPLs as far field (two
    # orientation groups per cluster), indirect shadows "auto" (the grid here), one in four weak
    # far VPLs traced: issue 13's targets are ≥ 90 % in every third and indirect rel. RMSE ≤ 0.25
    ("cornell", "default"): {"direct_rel_rmse": 0.0290, "indirect_rel_rmse": 0.078, "whole": 0.9992,
                             "top": 1.0337, "middle": 0.981, "bottom": 0.9315, "ceiling": 1.0397},
    # the same without indirect shadows: it has the light the boxes would block (114 %)
    ("cornell", "hybrid"): {"direct_rel_rmse": 0.0290, "indirect_rel_rmse": 0.1473, "whole": 1.1399,
                            "top": 1.1228, "middle": 1.1815, "bottom": 1.1304, "ceiling": 1.1078},
    ("cornell", "kernel"): {"direct_rel_rmse": 0.0290, "indirect_rel_rmse": 0.9055, "whole": 0.1887,
                            "top": 0.0, "middle": 0.1933, "bottom": 0.6847, "ceiling": 0.0},
    ("cornell", "full-grid"): {"direct_rel_rmse": 0.0290, "indirect_rel_rmse": 0.0661,
                               "whole": 0.9766, "top": 0.9952, "middle": 0.9781, "bottom": 0.9251,
                               "ceiling": 0.995},
    # "shadow": the floor behind the blocker keeps 6.6× the reference's (tiny) indirect light
    # (the blocked IL is traced at ¼ resolution and blurred, smearing the shadow's edge into it)
    ("occluder", "default"): {"direct_rel_rmse": 0.0004, "indirect_rel_rmse": 0.083, "whole": 0.9872,
                              "top": 0.9918, "middle": 0.9675, "bottom": 1.0038, "shadow": 6.64,
                              "clear": 1.0018},
    # "shadow" left out: without indirect shadows the floor behind the blocker keeps ~400× the
    # reference's (tiny) indirect light there
    ("occluder", "hybrid"): {"direct_rel_rmse": 0.0004, "indirect_rel_rmse": 0.5227,
                             "whole": 1.3807, "top": 0.9918, "middle": 0.988, "bottom": 1.7215,
                             "clear": 1.0018},
    ("occluder", "kernel"): {"direct_rel_rmse": 0.0004, "indirect_rel_rmse": 0.9047,
                             "whole": 0.0828, "top": 0.0, "middle": 0.182, "bottom": 0.0,
                             "shadow": 0.0, "clear": 0.0},
    # "shadow": the floor behind the blocker keeps 6× the reference's (tiny) indirect light
    ("occluder", "full-grid"): {"direct_rel_rmse": 0.0004, "indirect_rel_rmse": 0.055,
                                "whole": 0.9954, "top": 1.0008, "middle": 0.9887, "bottom": 1.001,
                                "shadow": 6.0203, "clear": 0.9978},
}
MARGIN = 0.01
#: "default" is every default setting; the others pin their shadows so that a change of the
#: default indirect shadows does not move them
SETTINGS = {"default": {}, "hybrid": {"il": "hybrid", "shadows": "off"},
            "kernel": {"il": "kernel", "shadows": "off"},
            "full-grid": {"il": "full", "rsm_size": 128, "shadows": "grid"}}


def test_default_meets_issue_13_targets():
    """The recorded default figures meet the issue's targets on both scenes (the regression
    test below keeps the renderer at them): ≥ 90 % of the reference's one-bounce energy in every
    third, indirect rel. RMSE ≤ 0.25, direct rel. RMSE ≤ 0.03."""
    for scene_name in ("cornell", "occluder"):
        r = RECORDED[(scene_name, "default")]
        assert r["indirect_rel_rmse"] <= 0.25 - MARGIN and r["direct_rel_rmse"] <= 0.03
        assert min(r[t] for t in ("top", "middle", "bottom")) >= 0.9 + MARGIN, scene_name


@pytest.fixture(scope="module")
def fidelity_renderer():
    from wgpu_il import Renderer

    return Renderer(256, 256)


@pytest.mark.parametrize("scene_name, mode", sorted(RECORDED), ids=lambda v: str(v))
def test_fidelity_does_not_slip_back(fidelity_renderer, scene_name, mode):
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.settings import RenderSettings

    scene = builtin_scene(scene_name)
    ref = load_reference(scene_name)
    defaults = RenderSettings()
    settings = {"il": defaults.il, "rsm_size": defaults.rsm_size, "shadows": defaults.shadows,
                **SETTINGS[mode]}
    result = fc.compare(scene, ref, fidelity_renderer, **settings)
    recorded = RECORDED[(scene_name, mode)]
    worse = []
    for key, value in recorded.items():
        if key.endswith("rel_rmse"):
            if result[key] > value + MARGIN:
                worse.append(f"{key} {result[key]:.4f} > recorded {value:.4f}")
        else:
            got = result["indirect_share"][key]
            if abs(1 - got) > abs(1 - value) + MARGIN:
                worse.append(f"indirect share ({key}) {got:.4f}, recorded {value:.4f}")
    assert not worse, f"{scene_name} {mode}: " + "; ".join(worse)
