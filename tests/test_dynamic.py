"""Dynamic scenes (issue 8): moving meshes between frames with per-mesh re-upload, glTF node
animations, `wgpu-il animate` sequences and videos (and Ctrl-C), and no resource growth over
1,000 frames."""

from __future__ import annotations

import base64
import gc
import json
import math
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.cli import animate as animate_cli
from wgpu_il.errors import SceneError, SettingsError
from wgpu_il.output import animate
from wgpu_il.scene import Camera, SpotLight
from wgpu_il.scenes.builtins import OCCLUDER_CLEAR_REGION, OCCLUDER_SHADOW_REGION
from wgpu_il.scenes.load import load_scene

TINY = ["--width", "32", "--height", "24", "--rsm-size", "32", "--kernel", "3"]


@pytest.fixture(scope="module")
def renderer():
    from wgpu_il.renderer import Renderer

    return Renderer(96, 72, rsm_size=128, kernel=5)


# ----------------------------------------------------------------------------- moving meshes


def _blocker_at(x: float) -> np.ndarray:
    """The occluder's blocker shrunk to a quarter (0.15 × 0.2 × 0.0125 m) and hung in the
    spot's cone between the light and the wall, at x."""
    m = np.diag([0.25, 0.25, 0.25, 1.0])
    m[:3, 3] = (x, 0.85, -0.7)
    return m


def _ray_hits_box(points, target, matrix, half, k):
    """For each point: does the segment point→target cross the box `half`·k (object space of
    `matrix`)?"""
    inv = np.linalg.inv(matrix)
    o = points @ inv[:3, :3].T + inv[:3, 3]
    d = (target - points) @ inv[:3, :3].T
    h = np.asarray(half) * k
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - o) / d, (h - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    return (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 1.0)


def test_moving_blocker_moves_its_direct_shadow(renderer):
    """Three frames with the blocker at x = −0.2, 0, 0.2: on the wall, the pixels whose ray to
    the light crosses the (shrunk) blocker are unlit, those clear of the (grown) blocker and
    inside the inner cone are lit, and the shadow's centre follows the blocker."""
    scene = load_scene("occluder")
    light = scene.light
    half = (0.3, 0.4, 0.025)  # the blocker box's object-space half extents
    centres = []
    for x in (-0.2, 0.0, 0.2):
        scene.set_transform("blocker", _blocker_at(x))
        gs = renderer.upload(scene)  # what render() does first: sync the changed meshes
        if centres:  # only the blocker was written, into its range of the same buffers
            assert not gs.last_upload.full and gs.last_upload.meshes == 1
        frame = renderer.render(scene, buffers=["gbuffer.position", "direct"])
        p = frame.buffers["gbuffer.position"][..., :3].reshape(-1, 3).astype(np.float64)
        direct = frame.buffers["direct"][..., 0].reshape(-1)
        wall = ((np.abs(p[:, 2] + 1.0) < 0.01) & (np.abs(p[:, 0]) < 0.9)
                & (p[:, 1] > 0.1) & (p[:, 1] < 1.4))
        to_p = (p - light.position) / np.linalg.norm(p - light.position, axis=1)[:, None]
        inner = to_p @ light.direction > math.cos(light.inner_cone_angle)
        shadow = wall & _ray_hits_box(p, light.position, _blocker_at(x), half, 0.6)
        lit = wall & inner & ~_ray_hits_box(p, light.position, _blocker_at(x), half, 1.5)
        assert shadow.sum() >= 6 and lit.sum() >= 50, (x, shadow.sum(), lit.sum())
        assert direct[shadow].max() < 0.02 * np.median(direct[lit]), x
        assert direct[lit].min() > 0.1 * np.median(direct[lit]), x
        centres.append(p[shadow, 0].mean())
    assert centres[0] < centres[1] - 0.2 and centres[1] < centres[2] - 0.2, centres


@pytest.mark.skipif(
    len(__import__("wgpu_il.settings", fromlist=["SHADOW_MODES"]).SHADOW_MODES) < 2,
    reason="no indirect-shadow mode in settings.SHADOW_MODES yet")
def test_moving_blocker_moves_its_indirect_shadow():
    """With indirect shadows on, the floor behind the blocker (OCCLUDER_SHADOW_REGION) is dark
    while the blocker stands there and recovers when it moves aside; moved between the wall's
    end and the clear region, it darkens that one instead. The grid is rebuilt each time."""
    from wgpu_il.renderer import Renderer
    from wgpu_il.settings import SHADOW_MODES

    scene = load_scene("occluder")
    home = scene.mesh("blocker").transform.copy()
    aside, by_clear = home.copy(), home.copy()
    aside[0, 3] = -1.6  # beyond the wall's end, out of everyone's way
    by_clear[0, 3] = 1.2  # between the wall's end and the clear region

    def region_mean(frame, region):
        p = frame.buffers["gbuffer.position"]
        x0, x1, z0, z1 = region
        mask = ((p[..., 3] > 0) & (np.abs(p[..., 1]) < 0.01) & (p[..., 0] > x0)
                & (p[..., 0] < x1) & (p[..., 2] > z0) & (p[..., 2] < z1))
        assert mask.sum() >= 4
        return float(frame.color[mask][:, 0].mean())

    # "occupancy" is approximate and over-blocks most floor segments here (its bias, documented in
    # docs/SHADOW_STRUCTURES.md); test_lightmap.py checks that it is rebuilt every frame
    for mode in [m for m in SHADOW_MODES if m not in ("off", "occupancy")]:
        # il="full": the floor regions lie outside the spot's view, beyond any kernel's reach
        r = Renderer(64, 64, il="full", rsm_size=32, shadows=mode)
        values, grids = [], []
        for m in (home, aside, by_clear):
            scene.set_transform("blocker", m)
            f = r.render(scene, buffers=["gbuffer.position"])
            values.append((region_mean(f, OCCLUDER_SHADOW_REGION),
                           region_mean(f, OCCLUDER_CLEAR_REGION)))
            if mode == "grid" and hasattr(r, "grid_pass"):
                grids.append(r.grid_pass.occupancy())
        (sh_home, cl_home), (sh_aside, cl_aside), (sh_by, cl_by) = values
        assert sh_home < 0.5 * sh_aside and sh_by > 2 * sh_home, (mode, values)
        assert cl_by < 0.75 * cl_home and cl_aside > 0.9 * cl_home, (mode, values)
        if grids:  # the blocker's triangles moved to other cells
            assert not np.array_equal(grids[0], grids[1])
            assert not np.array_equal(grids[1], grids[2])


def test_nothing_leaks_between_frames(renderer):
    """Render A, B (blocker, light and camera moved), A again: every buffer of the third frame
    equals the first's bit for bit."""
    scene = load_scene("occluder")
    home = scene.mesh("blocker").transform.copy()
    camera_b = Camera.look_at((-1.5, 1.2, 2.0), (0.0, 0.5, -0.5), yfov_degrees=55)
    light_b = SpotLight.look_at((0.3, 1.2, -0.3), (0.3, 0.2, -1.0), intensity=3.0,
                                outer_cone_angle=math.radians(50))
    a = renderer.render(scene)
    scene.set_transform("blocker", _blocker_at(0.1))
    b = renderer.render(scene, camera=camera_b, light=light_b)
    assert not np.array_equal(a.color, b.color)
    scene.set_transform("blocker", home)
    again = renderer.render(scene)
    assert a.buffers.keys() == again.buffers.keys()
    for name in a.buffers:
        assert a.buffers[name].tobytes() == again.buffers[name].tobytes(), name
    assert a.image.tobytes() == again.image.tobytes()


def test_sync_writes_only_the_changed_ranges(gpu):
    """GpuScene.sync: nothing to do → nothing written; one mesh moved → only its range, and the
    GPU buffers equal a fresh full upload; a mirroring transform rewrites that mesh's indices;
    a new mesh list re-uploads everything."""
    import wgpu

    from wgpu_il.gpu.scene import GpuScene, material_layout, world_geometry

    scene = load_scene("cornell")
    gs = GpuScene(gpu, scene, material_layout(gpu.device))
    buffers = (gs.positions, gs.normals, gs.indices)
    version = gs.version
    assert gs.sync(scene) == [] and gs.version == version
    moved = scene.mesh("short_box").transform.copy()
    moved[:3, 3] += (0.02, 0.05, -0.03)
    scene.set_transform("short_box", moved)
    assert gs.sync(scene) == [6] and gs.version > version
    assert gs.last_upload.meshes == 1 and not gs.last_upload.full
    mirror = scene.mesh("tall_box").transform @ np.diag([-1.0, 1, 1, 1])
    scene.set_transform("tall_box", mirror)
    assert gs.sync(scene) == [5]
    assert (gs.positions, gs.normals, gs.indices) == buffers  # same buffers, written in place

    positions, normals, _, triangles, _ = world_geometry(scene)
    read = lambda b, dt: np.frombuffer(gpu.device.queue.read_buffer(b), dt)  # noqa: E731
    np.testing.assert_array_equal(read(gs.positions, np.float32), positions.reshape(-1))
    np.testing.assert_array_equal(read(gs.normals, np.float32), normals.reshape(-1))
    np.testing.assert_array_equal(read(gs.indices, np.uint32), triangles.reshape(-1))
    np.testing.assert_array_equal(gs.world_positions, positions)
    np.testing.assert_allclose(gs.bounds[0], positions.min(0))
    np.testing.assert_allclose(gs.bounds[1], positions.max(0))

    scene.meshes.pop()  # a different mesh list: full re-upload into new (smaller) buffers
    assert gs.sync(scene) == list(range(6)) and gs.last_upload.full
    assert gs.positions is not buffers[0] and gs.positions.usage & wgpu.BufferUsage.COPY_DST
    with pytest.raises(SceneError, match="4×4"):
        scene.set_transform("floor", np.eye(3))


# ----------------------------------------------------------------------------- glTF animations

S45 = math.sin(math.radians(45))


def _write_animated_gltf(path: Path) -> Path:
    """One triangle on three nodes, a camera and a spot light, and two animations:
    'move' — mover: translation LINEAR; spinner (child of mover): rotation LINEAR from identity
    to 90° about +Y, the second key stored as −q (slerp must take the short way); stepper:
    translation STEP — and 'grow' — stepper: scale CUBICSPLINE."""
    blob, views, accessors = bytearray(), [], []

    def acc(values, kind):
        a = np.asarray(values, np.float32)
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": a.nbytes})
        blob.extend(a.tobytes())
        item = {"bufferView": len(views) - 1, "componentType": 5126, "count": len(a),
                "type": kind}
        if kind == "SCALAR":
            item["min"], item["max"] = [float(a.min())], [float(a.max())]
        accessors.append(item)
        return len(accessors) - 1

    pos = acc([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "VEC3")
    t3, t2 = acc([0, 1, 2], "SCALAR"), acc([0, 2], "SCALAR")
    move = acc([[0, 0, 0], [2, 0, 0], [2, 4, 0]], "VEC3")
    spin = acc([[0, 0, 0, 1], [0, -S45, 0, -S45]], "VEC4")
    step = acc([[0, 0, 0], [0, 0, 3], [0, 0, 6]], "VEC3")
    t01 = acc([0, 1], "SCALAR")
    grow = acc([[0, 0, 0], [1, 1, 1], [3, 0, 0], [0, 0, 3], [2, 2, 2], [0, 0, 0]], "VEC3")
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "mover", "mesh": 0, "children": [1, 3]},
            {"name": "spinner", "mesh": 0, "translation": [1, 0, 0], "children": [4]},
            {"name": "stepper", "mesh": 0},
            {"name": "eye", "camera": 0, "translation": [0, 1, 5]},
            {"name": "lamp", "extensions": {"KHR_lights_punctual": {"light": 0}}},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "spot", "intensity": 5.0, "spot": {"outerConeAngle": 0.6}}]}},
        "animations": [
            {"name": "move",
             "samplers": [{"input": t3, "output": move, "interpolation": "LINEAR"},
                          {"input": t2, "output": spin},  # LINEAR is the default
                          {"input": t3, "output": step, "interpolation": "STEP"}],
             "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}},
                          {"sampler": 1, "target": {"node": 1, "path": "rotation"}},
                          {"sampler": 2, "target": {"node": 2, "path": "translation"}}]},
            {"name": "grow",
             "samplers": [{"input": t01, "output": grow, "interpolation": "CUBICSPLINE"}],
             "channels": [{"sampler": 0, "target": {"node": 2, "path": "scale"}}]},
        ],
        "bufferViews": views, "accessors": accessors,
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(bytes(blob)).decode()}],
    }
    path.write_text(json.dumps(doc))
    return path


def _translation(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _rot_y(degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    m = np.eye(4)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return m


def test_gltf_animation_moves_nodes_to_interpolated_poses(tmp_path):
    scene = load_scene(_write_animated_gltf(tmp_path / "anim.gltf"))
    assert [a.name for a in scene.animations] == ["move", "grow"]
    assert scene.animation("move").duration == 2.0 and scene.animation("grow").end == 1.0
    mover, spinner, stepper = (scene.mesh(n) for n in ("mover", "spinner", "stepper"))
    camera, light = scene.camera, scene.light
    np.testing.assert_allclose(spinner.transform, _translation(1, 0, 0))  # the rest pose

    # (t, mover translation, spinner angle about +Y: 90° · t/2 by slerp, stepper z)
    for t, move, angle, step_z in [(-1.0, (0, 0, 0), 0.0, 0), (0.5, (1, 0, 0), 22.5, 0),
                                   (0.999, (1.998, 0, 0), 44.955, 0), (1.0, (2, 0, 0), 45.0, 3),
                                   (1.5, (2, 2, 0), 67.5, 3), (2.5, (2, 4, 0), 90.0, 6)]:
        scene.evaluate(t, "move")
        np.testing.assert_allclose(mover.transform, _translation(*move), atol=1e-6, err_msg=f"{t}")
        np.testing.assert_allclose(spinner.transform,
                                   _translation(*move) @ _translation(1, 0, 0) @ _rot_y(angle),
                                   atol=1e-6, err_msg=f"t={t}")
        np.testing.assert_allclose(stepper.transform, _translation(0, 0, step_z), atol=1e-12)
        # the camera hangs under mover, the spot light under spinner (shining down its −Z)
        np.testing.assert_allclose(camera.position, np.add(move, (0, 1, 5)), atol=1e-6)
        np.testing.assert_allclose(light.position, np.add(move, (1, 0, 0)), atol=1e-6)
        a = math.radians(angle)
        np.testing.assert_allclose(light.direction, (-math.sin(a), 0, -math.cos(a)), atol=1e-6)

    # nlerp would give 21.6° at t = 0.5: slerp's 22.5° is checked above to 1e-6.
    # CUBICSPLINE at u = ½ (key interval 1): ½v0 + ⅛b0 + ½v1 − ⅛a1 with v0 = 1, v1 = 2,
    # b0 = (3, 0, 0) (out-tangent of key 0), a1 = (0, 0, 3) (in-tangent of key 1).
    scene.evaluate(0.5, "grow")  # only 'grow': stepper is back at its rest translation
    np.testing.assert_allclose(stepper.transform, np.diag([1.875, 1.5, 1.125, 1.0]), atol=1e-6)
    scene.evaluate(1.5)  # both animations: translation from 'move', scale from 'grow'
    np.testing.assert_allclose(stepper.transform,
                               _translation(0, 0, 3) @ np.diag([2.0, 2, 2, 1]), atol=1e-6)
    scene.evaluate(2.5, "move", loop=True)  # wraps to 0.5
    np.testing.assert_allclose(mover.transform, _translation(1, 0, 0), atol=1e-6)
    with pytest.raises(SceneError, match="no animation named 'dance'.*move"):
        scene.evaluate(0.0, "dance")


def test_node_api_and_independent_copies(tmp_path):
    scene = load_scene(_write_animated_gltf(tmp_path / "anim.gltf"))
    copy = scene.copy()
    scene.set_node_transform("mover", translation=(0, 0, -2))
    np.testing.assert_allclose(scene.mesh("spinner").transform, _translation(1, 0, -2))
    np.testing.assert_allclose(scene.camera.position, (0, 1, 3))
    copy.evaluate(1.0, "move")  # the copy moves on its own
    np.testing.assert_allclose(copy.mesh("mover").transform, _translation(2, 0, 0), atol=1e-6)
    np.testing.assert_allclose(scene.mesh("mover").transform, _translation(0, 0, -2))
    np.testing.assert_allclose(scene.camera.position, (0, 1, 3))
    scene.set_node_transform("mover", _rot_y(90))
    np.testing.assert_allclose(scene.mesh("spinner").transform, _rot_y(90) @ _translation(1, 0, 0),
                               atol=1e-12)


def test_animation_file_errors(tmp_path):
    path = _write_animated_gltf(tmp_path / "bad.gltf")
    doc = json.loads(path.read_text())
    doc["animations"][0]["samplers"][0]["interpolation"] = "BOUNCY"
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=r"bad\.gltf.*samplers\[0\].*BOUNCY"):
        load_scene(path)
    doc["animations"][0]["samplers"][0]["interpolation"] = "LINEAR"
    doc["animations"][0]["channels"][0]["target"]["node"] = 9
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=r"targets nodes\[9\]"):
        load_scene(path)
    doc["animations"][0]["channels"][0]["target"] = {"node": 0, "path": "weights"}
    path.write_text(json.dumps(doc))
    with pytest.warns(UserWarning, match="morph-target weights"):
        assert len(load_scene(path).animations[0].channels) == 2


def test_animated_gltf_exports_and_reloads(tmp_path):
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene(_write_animated_gltf(tmp_path / "anim.gltf"))
    back = load_scene(export_gltf(scene, tmp_path / "again.glb"))
    assert [a.name for a in back.animations] == ["move", "grow"]
    for t in (0.25, 1.0, 1.75):
        scene.evaluate(t)
        back.evaluate(t)
        for name in ("mover", "spinner", "stepper"):
            np.testing.assert_allclose(back.mesh(name).transform, scene.mesh(name).transform,
                                       atol=1e-6, err_msg=f"{name} at {t}")
        np.testing.assert_allclose(back.camera.world_from_camera,
                                   scene.camera.world_from_camera, atol=1e-6)
        np.testing.assert_allclose(back.light.direction, scene.light.direction, atol=1e-6)


# ----------------------------------------------------------------------------- animate


def run_animate(capsys, *argv):
    code = animate_cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_animate_writes_a_png_sequence(tmp_path, capsys):
    pattern = tmp_path / "frames" / "%04d.png"  # the folder is created
    code, out, err = run_animate(capsys, "occluder", "-o", str(pattern), "--frames", "5",
                                 "--orbit", "--light-sweep", *TINY)
    assert code == 0, err
    files = sorted((tmp_path / "frames").iterdir())
    assert [f.name for f in files] == [f"{i:04d}.png" for i in range(5)]
    import imageio.v3 as iio

    images = [iio.imread(f) for f in files]
    assert all(im.shape == (24, 32, 3) for im in images)
    assert not np.array_equal(images[0], images[4])  # the camera orbited
    assert "5 frames" in out


def test_animate_plays_the_gltf_animation(tmp_path, capsys):
    path = _write_animated_gltf(tmp_path / "anim.gltf")
    code, _, err = run_animate(capsys, str(path), "-o", str(tmp_path / "f%02d.exr"),
                               "--fps", "2", "--animation", "move", "--linear", *TINY)
    assert code == 0, err
    assert len(list(tmp_path.glob("f*.exr"))) == 5  # t = 0, 0.5, …, 2 s: the clip's length
    code, _, err = run_animate(capsys, str(path), "-o", str(tmp_path / "x%d.png"),
                               "--animation", "dance", *TINY)
    assert code == 1 and "no animation named 'dance'" in err
    code, _, err = run_animate(capsys, "cornell", "-o", str(tmp_path / "x%d.png"), "--linear", *TINY)
    assert code == 1 and ".exr" in err


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_animate_writes_a_readable_video(tmp_path, capsys, suffix):
    out = tmp_path / f"clip{suffix}"
    code, _, err = run_animate(capsys, "cornell", "-o", str(out), "--frames", "6", "--orbit",
                               "--fps", "12", *TINY)
    assert code == 0, err
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary file left
    assert _video_frames(out) == 6


def test_a_gif_says_the_rate_it_plays_at_and_its_merged_frames(tmp_path, capsys):
    """GIF delays are 10 ms steps: --fps 24 is stored as 40 ms a frame, which plays at 25 fps,
    but animate said "at 24 fps"; and pillow keeps a run of identical frames as one (a static
    sequence of 4 read back as 1 frame of 160 ms, whatever its disposal/optimize options),
    without a word."""
    from PIL import Image

    out = tmp_path / "still.gif"
    code, stdout, err = run_animate(capsys, "cornell", "-o", str(out), "--frames", "4", *TINY)
    assert code == 0, err
    with Image.open(out) as im:
        assert im.n_frames == 1 and im.info["duration"] == 160  # 4 × 40 ms, played as 1 frame
    assert "40 ms a frame: a GIF's delays are 10 ms steps, so it plays at 25 fps, not 24" in stdout
    assert "stored as 1: a GIF keeps a run of identical frames as one" in stdout
    assert "at 25 fps" in stdout and "at 24 fps" not in stdout
    code, stdout, err = run_animate(capsys, "cornell", "-o", str(out), "--frames", "3", "--orbit",
                                    "--fps", "25", *TINY)
    assert code == 0 and f"wrote {out} (3 frames), " in stdout and "at 25 fps" in stdout, stdout


def _video_frames(path: Path) -> int:
    if path.suffix == ".gif":
        import imageio.v3 as iio

        return len(iio.imread(path, index=None))
    import imageio.v2 as iio2

    with iio2.get_reader(path, format="FFMPEG") as reader:
        return sum(1 for _ in reader)


def _interrupt_after(monkeypatch, k: int):
    """Make the (k+1)-th frame raise KeyboardInterrupt, as Ctrl-C while waiting for it would
    (animate renders through the pipelined loop: a frame is done when it is collected)."""
    from wgpu_il.frame.loop import FrameLoop

    real, calls = FrameLoop.collect, []

    def collect(self, *a, **kw):
        calls.append(1)
        if len(calls) > k:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(FrameLoop, "collect", collect)


@pytest.mark.parametrize("output", ["frames/%03d.png", "clip.mp4", "clip.gif"])
def test_interrupted_animate_keeps_complete_frames_only(tmp_path, capsys, monkeypatch, output):
    _interrupt_after(monkeypatch, 3)
    code, _, err = run_animate(capsys, "cornell", "-o", str(tmp_path / output), "--frames", "10",
                               "--orbit", *TINY)
    assert code == 130 and "interrupted after 3 of 10 frames" in err
    leftovers = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    # Kept under a distinct name (never replacing an existing output, issue 18); no temporary.
    if "%" in output:
        assert leftovers == [f"frames/{i:03d}.partial.png" for i in range(3)]
        assert "kept as" in err and "frames/%03d.partial.png" in err
        import imageio.v3 as iio

        assert all(iio.imread(tmp_path / f).shape == (24, 32, 3) for f in leftovers)
    else:  # finalised with the frames so far as clip.partial.*
        partial = output.replace(".", ".partial.")
        assert leftovers == [partial] and "holds the 3 frames" in err
        assert _video_frames(tmp_path / partial) == 3


def _interrupt_in_the_encode(monkeypatch, suffix: str, signal_it: bool = False) -> list:
    """Make the final encode of a `suffix` video meet Ctrl-C once: raised inside it (imageio's
    GIF write; the wait for ffmpeg to finish the MP4), or with `signal_it` sent as a real SIGINT
    from inside it (noted by output.files.deferred_interrupts, as a first Ctrl-C is). Returns the list of
    the encodes run (one entry per GIF write or ffmpeg wait)."""
    import os
    import signal
    import subprocess

    from wgpu_il.output import writers

    calls = []

    def interrupt():
        if signal_it:
            os.kill(os.getpid(), signal.SIGINT)
        else:
            raise KeyboardInterrupt

    if suffix == ".gif":
        import imageio.v3 as iio

        real = iio.imwrite

        def imwrite(*a, **kw):
            calls.append(1)
            if len(calls) == 1:
                interrupt()
            return real(*a, **kw)

        monkeypatch.setattr(iio, "imwrite", imwrite)
    else:
        real = subprocess.Popen.wait

        def wait(self, timeout=None):
            if timeout == writers.FFMPEG_FINISH_SECONDS:  # ours, for ffmpeg to finish the file
                calls.append(1)
                if len(calls) == 1:
                    interrupt()
            return real(self, timeout)

        monkeypatch.setattr(subprocess.Popen, "wait", wait)
    return calls


@pytest.mark.parametrize("signal_it", [False, True], ids=["raised-inside", "sigint"])
@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_an_interrupt_during_the_final_encode_keeps_every_rendered_frame(
        tmp_path, capsys, monkeypatch, suffix, signal_it):
    """Ctrl-C during a GIF's encode (or while ffmpeg finished the MP4) threw the rendered
    frames away with the temporary file (writer.abort()): they are kept as clip.partial.*,
    whole, the existing clip.* untouched, and the line says so. A first Ctrl-C (deferred) lets
    the encode finish once; one raised inside it is encoded again under the partial name."""
    out = tmp_path / f"clip{suffix}"
    out.write_bytes(b"the user's earlier clip")
    calls = _interrupt_in_the_encode(monkeypatch, suffix, signal_it)
    code, _, err = run_animate(capsys, "cornell", "-o", str(out), "--frames", "4", "--orbit",
                               *TINY)
    partial = tmp_path / f"clip.partial{suffix}"
    assert code == 130, err
    assert "interrupted while encoding" in err and "after all 4 frames were rendered" in err, err
    assert f"{partial} holds the 4 frames" in err and err.count("\n") == 1, err
    assert out.read_bytes() == b"the user's earlier clip"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, partial.name])
    assert _video_frames(partial) == 4
    assert len(calls) == (1 if signal_it else 2)  # a deferred Ctrl-C: encoded once


def test_an_interrupt_as_the_frames_are_renamed_into_place_lets_them_all_land(tmp_path, capsys,
                                                                            monkeypatch):
    """The final renames of a frame sequence run with signals deferred (a Ctrl-C among them
    left some frames published and dropped the rest): they all land, and the line says so."""
    import os
    import signal

    from wgpu_il.output.writers import FrameSequence

    real = FrameSequence.close

    def close(self):
        os.kill(os.getpid(), signal.SIGINT)  # noted: the renames go on
        return real(self)

    monkeypatch.setattr(FrameSequence, "close", close)
    code, _, err = run_animate(capsys, "cornell", "-o", str(tmp_path / "%02d.png"), "--frames",
                               "3", *TINY)
    assert code == 130 and "interrupted once every frame was written: 3 frames" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["00.png", "01.png", "02.png"]


def test_interrupt_before_any_frame_writes_no_video(tmp_path, capsys, monkeypatch):
    _interrupt_after(monkeypatch, 0)
    code, _, err = run_animate(capsys, "cornell", "-o", str(tmp_path / "c.mp4"), *TINY)
    assert code == 130 and not list(tmp_path.iterdir()) and "was not written" in err


def test_animate_parser_hooks_into_a_cli(capsys):
    import argparse

    parser = argparse.ArgumentParser(prog="wgpu-il")
    animate_cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["animate", "occluder", "-o", "x.mp4", "--frames", "3", "--orbit",
                              "--light-sweep", "--animation", "a", "--width", "8", "--il", "off"])
    assert args.frames == 3 and args.orbit and args.light_sweep and args.il == "off"
    with pytest.raises(SettingsError, match="%04d"):
        animate.open_output("frames/%s%s.png", 24)


# ----------------------------------------------------------------------------- resources


def _rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _live_counts() -> dict[str, int]:
    import wgpu

    counts = wgpu.diagnostics.wgpu_native_counts.get_dict()
    return {k: v["count"] for k, v in counts.items() if k != "total"}


def test_thousand_changing_frames_do_not_grow_resources():
    """1,000 renders at 16×12 (RSM 16, K 3), blocker, light and camera moving every frame: the
    live wgpu-native object counts (buffers, textures, views, bind groups, ...) stay put and
    host memory grows by less than 16 MiB."""
    from wgpu_il.renderer import Renderer

    r = Renderer(16, 12, rsm_size=16, kernel=3)
    scene = load_scene("occluder")
    base_light, base_camera = scene.light, scene.camera
    home = scene.mesh("blocker").transform

    def frame(i):
        m = home.copy()
        m[0, 3] = 0.3 * math.sin(i * 0.05)
        scene.set_transform("blocker", m)
        light = animate.swept_light(base_light, 0.2 * math.sin(i * 0.03), (0.0, 1.0, 0.0))
        camera = animate.orbit_camera(base_camera, np.zeros(3), i * 0.01)
        r.render(scene, camera=camera, light=light, buffers=("direct",) if i % 100 == 0 else ())

    for i in range(30):  # warm-up: pipelines, textures, allocator pools
        frame(i)
    gc.collect()
    counts0, rss0 = _live_counts(), _rss_kib()
    for i in range(30, 1000):
        frame(i)
    gc.collect()
    counts1, rss1 = _live_counts(), _rss_kib()
    grown = {k: (counts0.get(k, 0), n) for k, n in counts1.items() if n > counts0.get(k, 0) + 2}
    assert not grown, f"live wgpu objects grew over 970 frames: {grown}"
    assert rss1 - rss0 < 16 * 1024, f"host RSS grew by {(rss1 - rss0) / 1024:.1f} MiB"


def test_mp4_without_imageio_ffmpeg_says_what_to_install(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import now raises ImportError
    code, _, err = run_animate(capsys, "cornell", "-o", str(tmp_path / "c.mp4"), *TINY)
    assert code == 1 and "imageio-ffmpeg" in err and "wgpu_il[anim]" in err
    assert not list(tmp_path.iterdir())


def test_node_edits_and_times_of_the_wrong_type_are_one_line_and_change_nothing(tmp_path):
    """set_node_transform(name, translation=..., scale="x") set the translation before numpy's
    "could not convert string to float" (the node left half moved), and evaluate("x") ended in
    math.isfinite's TypeError (audit 11)."""
    scene = load_scene(_write_animated_gltf(tmp_path / "anim.gltf"))
    mover = scene.node("mover")
    before = (mover.translation.copy(), mover.scale.copy())
    with pytest.raises(SceneError, match=r"^node 'mover': scale must be 3 finite numbers, got 'x'$"):
        scene.set_node_transform("mover", translation=(1, 2, 3), scale="x")
    np.testing.assert_array_equal(mover.translation, before[0])
    np.testing.assert_array_equal(mover.scale, before[1])
    with pytest.raises(SceneError, match=r"^node 'mover': translation must be 3 finite numbers$"):
        scene.set_node_transform("mover", scale=(2, 2, 2), translation=(1, 2))
    np.testing.assert_array_equal(mover.scale, before[1])
    with pytest.raises(SceneError, match=r"^animation time must be a number of seconds, got 'x'$"):
        scene.evaluate("x")
    # API audit 13: a projective matrix was taken, and its row dropped from the mesh placed
    projective = np.eye(4)
    projective[3, 1] = 0.5
    with pytest.raises(SceneError, match=r"^transform of node 'mover' must be affine, its last "
                                         r"row 0, 0, 0, 1, got 0, 0\.5, 0, 1$"):
        scene.set_node_transform("mover", projective)
    assert mover.matrix is None and np.array_equal(mover.translation, before[0])


def test_render_sequence_checks_its_python_arguments_at_the_call(tmp_path, gpu):
    """API audit 13: render_sequence("cornell", ...) ended in "'str' object has no attribute
    'animations'", a renderer given as a string in "... no attribute 'settings'", fps="24" in a
    raw '>' TypeError, and frames=np.int64(2) (a count from an array) was refused with the
    command line's "--frames must be a positive integer, got np.int64(2)"."""
    from wgpu_il import Renderer

    scene = load_scene("cornell")
    r = Renderer(16, 12, rsm_size=16, kernel=3, shadows="off")
    out = str(tmp_path / "f%04d.png")
    for call, error, match in [
        (lambda: animate.render_sequence("cornell", out, r, frames=1), SceneError,
         r"^render_sequence\(\) takes a wgpu_il\.Scene, got str: load it first"),
        (lambda: animate.render_sequence(scene, out, "r", frames=1), SettingsError,
         r"^render_sequence\(\) takes a wgpu_il\.Renderer, got str$"),
        (lambda: animate.render_sequence(scene, out, r, frames=1, fps="24"), SettingsError,
         r"^fps must be a positive number, got '24'$"),
        (lambda: animate.render_sequence(scene, out, r, frames=1.5), SettingsError,
         r"^frames must be a positive integer \(None: the animations' length\), got 1\.5$"),
        # a str names one of the scene's cameras (scenes/cameras.py): cornell's has no name
        (lambda: animate.render_sequence(scene, out, r, frames=1, camera="front", orbit=True),
         SettingsError, r"^camera='front': scene 'cornell' has 1 camera and none is named "
                        r"'front': 0 \(no name\); or pass a Camera"),
        (lambda: animate.render_sequence(scene, out, r, frames=1, camera=1.5),  # as render()
         SceneError, r"^camera= must be a wgpu_il\.Camera \(Camera\.look_at\(eye, target\)\) "
                     r"or a scene camera's name or index, got float$"),
    ]:
        with pytest.raises(error, match=match):
            call()
    assert not list(tmp_path.iterdir())
    assert animate.render_sequence(scene, out, r, frames=np.int64(2)).frames == 2


def test_animate_from_past_the_animations_end_is_refused_unless_something_moves(tmp_path, capsys):
    """`--start 5` on a 2 s animation, without --frames: 48 frames of its last pose were written
    without a word (the GIF kept one, 48 × 40 ms long). Refused, naming the fixes; with --frames,
    --loop or --orbit something is asked for, and written."""
    path = _write_animated_gltf(tmp_path / "anim.gltf")
    out = tmp_path / "still.gif"
    for start in ("5", "2"):
        code, _, err = run_animate(capsys, str(path), "-o", str(out), "--start", start, *TINY)
        assert code == 1, err
        assert err.strip() == (f"wgpu-il: error: --start {start} s is at or past the end of the "
                               "animation (2 s): every frame would be its last pose; start before "
                               "2 s, add --loop, or give --frames N for that still"), err
    assert not out.exists()
    for extra in (["--frames", "2"], ["--loop", "--frames", "2"], ["--orbit", "--frames", "2"]):
        code, _, err = run_animate(capsys, str(path), "-o", str(out), "--start", "5", *extra, *TINY)
        assert code == 0, (extra, err)
    code, out_text, err = run_animate(capsys, str(path), "-o", str(tmp_path / "f%02d.png"),
                                      "--start", "1.5", "--fps", "2", *TINY)
    assert code == 0 and len(list(tmp_path.glob("f*.png"))) == 2, err  # 1.5 and 2.0 s


def test_an_animation_of_one_key_time_is_a_still_not_refused(tmp_path, capsys):
    """A glTF animation of one key at t = 0 (a pose; exporters write them) has no length: from
    the default --start 0 the scene is as still as one without animations, and `animate` wrote
    DEFAULT_FRAMES of it. The refusal of a --start past an animation's end took it for one
    started at its end ("start before 0 s"). Written again, as a scene without animations is."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from test_loader import GltfBuilder

    b = GltfBuilder()
    node = b.add("nodes", {"name": "tri", "mesh": b.mesh()})
    b.add("animations", {"samplers": [{"input": b.accessor(np.float32([0.0])),
                                       "output": b.accessor(np.float32([[0, 0.5, 0]])),
                                       "interpolation": "LINEAR"}],
                         "channels": [{"sampler": 0, "target": {"node": node,
                                                                "path": "translation"}}]})
    b.add("scenes", {"nodes": [node]})
    b.doc["scene"] = 0
    path = b.write(tmp_path, "pose")
    pattern = str(tmp_path / "f" / "%02d.npy")
    code, _, err = run_animate(capsys, str(path), "-o", pattern, "--fps", "2", "--camera",
                               "0,0.3,2:0,0.3,0", "--light", "point:0,1,1:5", *TINY)
    assert code == 0, err
    assert len(list((tmp_path / "f").glob("*.npy"))) == animate.DEFAULT_FRAMES


def test_a_shorter_sequence_over_a_longer_one_names_the_older_frames(tmp_path, capsys):
    """Frames 0002-0003 of an earlier 4-frame run stayed after a 2-frame run into the same
    pattern without a word: a player (or ffmpeg -i %04d.png) took them as its ending. Named in
    one warning line, and kept (they are the user's files)."""
    pattern = str(tmp_path / "f" / "%04d.png")
    assert run_animate(capsys, "cornell", "-o", pattern, "--frames", "4", *TINY)[0] == 0
    code, _, err = run_animate(capsys, "cornell", "-o", pattern, "--frames", "2", *TINY)
    assert code == 0, err
    assert err.strip() == (f"wgpu-il: warning: {tmp_path / 'f' / '0002.png'} to 0003.png: frames "
                           "of an earlier, longer sequence follow this one's 2; remove them "
                           f"before playing {pattern}"), err
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == [f"{i:04d}.png" for i in range(4)]
    code, _, err = run_animate(capsys, "cornell", "-o", pattern, "--frames", "4", *TINY)
    assert code == 0 and "warning" not in err, err


# ----------------------------------------------------------------------------- frame times


def _mover_at(scene, t, loop):
    scene.evaluate(t, "move", loop)
    return tuple(np.round(scene.mesh("mover").transform[:3, 3], 9))


def test_a_loop_is_seamless_and_a_sequence_ends_on_the_end_pose(tmp_path):
    """`animate --loop` over 'move' (2 s, mover 0 → (2, 0, 0) → (2, 4, 0)) at 2 fps wrote
    t = 0, 0.5, ..., 2.0: the last frame, at the end, is the first pose again under the loop's
    wrap, so a looping GIF showed frame 0 twice at its seam. One loop is t = i·T/N now, N =
    round(T·fps); without --loop the last frame is the end pose, also where the span is no
    whole number of frames (from 0.25 s: 0.25 ... 1.75 s stopped short of it)."""
    from wgpu_il.output.timeline import plan_timeline
    from wgpu_il.scenes.animation import Animation, Channel, Node, Sampler

    scene = load_scene(_write_animated_gltf(tmp_path / "anim.gltf"))
    move = scene.animation("move")

    def plan(fps, start=0.0, loop=False, frames=None, animation=move, on=scene):
        return plan_timeline(on, frames, fps, start, animation, loop, False)

    loop = plan(2.0, loop=True)
    assert loop.times() == [0.0, 0.5, 1.0, 1.5]
    poses = [_mover_at(scene, t, True) for t in loop.times()]
    assert poses == [(0, 0, 0), (1, 0, 0), (2, 0, 0), (2, 2, 0)]  # four poses, none twice
    assert _mover_at(scene, loop.time(loop.frames), True) == poses[0]  # the seam: frame 0 next
    assert plan(2.2, loop=True).times() == [0.0, 0.5, 1.0, 1.5]  # 4.4 frames: 4 of T/4
    assert plan(2.0, start=0.75, loop=True).times() == [0.75, 1.25, 1.75, 2.25]  # wraps to 0.25
    assert plan(2.0, loop=True, frames=6).times() == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]  # --frames

    still = plan(2.0)
    assert still.times() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert _mover_at(scene, still.times()[-1], False) == (2, 4, 0)  # the end pose, last
    late = plan(2.0, start=0.25)
    assert late.times() == [0.25, 0.75, 1.25, 1.75, 2.25]
    assert _mover_at(scene, late.times()[-2], False) == (2, 3, 0)
    assert _mover_at(scene, late.times()[-1], False) == (2, 4, 0)

    # a float32 key "0.1" (0.100000001 s) at 10 fps: t = 0.1 is at it (the sampler reads times
    # at the keys' precision), so 2 frames, not a third of the same end pose; a loop keyed from
    # 1/24 s starts there, not at the default 0 (which wraps to a frame before the end)
    tiny = load_scene(_write_animated_gltf(tmp_path / "tiny.gltf"))
    tiny.nodes = [Node("n", meshes=[tiny.meshes[0]])]
    tiny.animations = [Animation("a", [Channel(0, "translation", Sampler(
        [0.0, float(np.float32(0.1))], [[0, 0, 0], [1, 0, 0]]))]),
        Animation("b", [Channel(0, "scale", Sampler([1 / 24, 2.0], [[1, 1, 1], [2, 2, 2]]))])]
    assert plan(10.0, animation=tiny.animations[0], on=tiny).times() == [0.0, 0.1]
    keyed = plan(24.0, loop=True, animation=tiny.animations[1], on=tiny)
    assert keyed.frames == 47 and keyed.start == 1 / 24
    assert keyed.time(46) == pytest.approx(2.0 - 1 / 24)


def test_animate_loop_renders_one_loop_without_the_first_pose_again(tmp_path, capsys,
                                                                   monkeypatch):
    """The command line's frame times and poses: --loop writes t = 0, 0.5, 1, 1.5 (not the
    wrapped 2.0, the first pose), and without it the last of 5 frames is the end pose."""
    from wgpu_il.scenes import animation as anim

    path = _write_animated_gltf(tmp_path / "anim.gltf")
    posed = []
    evaluate = anim.evaluate

    def recorded(scene, t, animation=None, loop=False):
        evaluate(scene, t, animation, loop)
        posed.append((t, tuple(np.round(scene.mesh("mover").transform[:3, 3], 9))))

    monkeypatch.setattr(anim, "evaluate", recorded)
    for extra, files, last in ((["--loop"], 4, (1.5, (2, 2, 0))), ([], 5, (2.0, (2, 4, 0)))):
        posed.clear()
        out = tmp_path / ("loop" if extra else "once")
        code, _, err = run_animate(capsys, str(path), "-o", str(out / "%02d.npy"), "--fps", "2",
                                   "--animation", "move", *extra, *TINY)
        assert code == 0, err
        assert len(list(out.glob("*.npy"))) == files, extra
        times = sorted({t for t, _ in posed})
        assert times == [0.5 * i for i in range(files)], (extra, posed)
        assert max(posed) == last, extra
