"""The mechanisms behind issue 18, each against a reference: zero-scale nodes and repaired
normals render as their well-formed equivalents, the NaN check, the limits, the verified
writers on failing disks (ENOSPC, EACCES, a truncating encoder), the one-voice messages, and
a property test of the glTF loader on mutated documents (hypothesis)."""

from __future__ import annotations

import copy
import errno
import json
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.errors import SettingsError, WgpuIlError
from wgpu_il.output import files as wio

sys.path.insert(0, str(Path(__file__).parent))
from hostile.cases import SENTINEL  # noqa: E402

SIZE = dict(rsm_size=32, kernel=3)


@pytest.fixture(scope="module")
def renderer():
    from wgpu_il.renderer import Renderer

    return Renderer(64, 64, **SIZE)


def _rel_rmse(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / max(np.sqrt(np.mean(b ** 2)), 1e-12))


# ----------------------------------------------------------------------------- numbers


def test_normal_matrix_is_the_inverse_transpose_and_survives_zero_scale():
    from wgpu_il.core.numeric import normal_matrix

    rng = np.random.default_rng(18)
    for _ in range(20):
        m = rng.normal(size=(3, 3))
        np.testing.assert_array_equal(normal_matrix(m), np.linalg.inv(m).T)  # bit-identical
    flat = np.diag([1.0, 0.0, 1.0])  # a plane squashed onto y = 0: normals along ±y survive
    n = np.array([0.3, 0.8, -0.1]) @ normal_matrix(flat).T
    assert np.all(np.isfinite(n)) and abs(n[0]) < 1e-12 and abs(n[2]) < 1e-12 and n[1] > 0
    assert np.all(normal_matrix(np.zeros((3, 3))) == 0)


def test_normals_lost_to_a_flattening_transform_are_the_flat_geometrys():
    """A scale of 0 along one axis maps the normals lying in the flattened plane to zero (a
    sphere squashed into a disk, at its rim): the shaders would normalize them into NaN. They
    take the flattened mesh's own normals; the others keep the inverse transpose's."""
    from wgpu_il.scene import Mesh, vertex_normals

    ring = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    rim = np.stack([np.cos(ring), np.zeros(8), np.sin(ring)], axis=1)  # normals along the rim
    positions = np.concatenate([[[0.0, 1.0, 0.0]], rim]).astype(np.float32)
    normals = np.concatenate([[[0.0, 1.0, 0.0]], rim]).astype(np.float32)
    indices = np.array([[0, 1 + (k + 1) % 8, 1 + k] for k in range(8)], np.uint32)
    mesh = Mesh(name="disk", positions=positions, normals=normals, indices=indices,
                transform=np.diag([1.0, 0.0, 1.0, 1.0]))
    world = mesh.world_normals()
    assert np.all(np.isfinite(world))
    np.testing.assert_allclose(np.linalg.norm(world, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(world[0], [0.0, 1.0, 0.0], atol=1e-7)  # kept: along the y axis
    flat = vertex_normals(mesh.world_positions(), indices)
    np.testing.assert_allclose(world[1:], flat[1:], atol=1e-7)  # the disk's own: ±y
    assert np.all(np.abs(world[1:, 1]) > 0.999)


def _cornell_without(name):
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    return scene, [m for m in scene.meshes if m.name == name][0]


def test_a_zero_scale_node_renders_as_if_it_were_absent(renderer):
    """glTF hides nodes with scale 0: the mesh must vanish (no LinAlgError, no black image)
    and the rest, light included, render exactly as without it."""
    from wgpu_il.scene import Scene

    scene, box = _cornell_without("tall_box")
    hidden = scene.copy()
    hidden.mesh("tall_box").transform = box.transform @ np.diag([0.0, 0.0, 0.0, 1.0])
    absent = Scene([m for m in scene.meshes if m.name != "tall_box"], scene.materials,
                   scene.cameras, scene.lights, name="absent")
    a = renderer.render(hidden, buffers=()).color
    b = renderer.render(absent, buffers=()).color
    full = renderer.render(scene, buffers=()).color
    err = _rel_rmse(a, b)
    assert np.all(np.isfinite(a)) and err < 1e-3, err
    assert _rel_rmse(full, b) > 20 * max(err, 1e-4)  # the box does matter when visible


def test_a_scene_of_only_mirrored_meshes_renders_mirrored(renderer):
    """Every mesh under a mirroring transform (a root node flipping an axis, as exporters do)
    failed the upload: the triangles' swapped winding came out Fortran-ordered. Mirrored in x
    with its light, the Cornell box renders as the built-in's image flipped left to right (the
    camera sits on the mirror plane): the same light, up to the rasterisation of edge pixels."""
    scene, _ = _cornell_without("tall_box")
    mirrored = scene.copy()
    for mesh in mirrored.meshes:
        mesh.transform = np.diag([-1.0, 1.0, 1.0, 1.0]) @ mesh.transform
    mirrored.light.position = mirrored.light.position * [-1.0, 1.0, 1.0]
    reference = renderer.render(scene, buffers=()).color
    image = renderer.render(mirrored, buffers=()).color[:, ::-1]
    assert np.all(np.isfinite(image))
    assert abs(image.mean() / reference.mean() - 1) < 0.01
    assert _rel_rmse(image, reference) < 0.2


def test_nan_and_zero_normals_are_regenerated_with_a_warning(renderer):
    from wgpu_il.core.numeric import check_scene

    scene, _ = _cornell_without("tall_box")
    reference = renderer.render(scene, buffers=()).color
    broken = scene.copy()
    mesh = broken.mesh("tall_box")
    normals = mesh.normals.copy()
    normals[::2] = np.nan
    normals[1::4] = 0.0
    mesh.normals = normals
    with pytest.warns(UserWarning, match="tall_box.*regenerated from the geometry"):
        check_scene(broken)
    assert np.all(np.isfinite(mesh.normals))
    err = _rel_rmse(renderer.render(broken, buffers=()).color, reference)
    assert err < 0.05, err  # geometric normals of a box vs its flat-shaded ones: corners differ


def test_non_finite_pixels_are_refused():
    from wgpu_il.core.numeric import NonFiniteImageError, check_image

    image = np.ones((4, 5, 3), np.float32)
    check_image(image)
    image[1, 2, 0], image[3, 3] = np.nan, np.inf
    with pytest.raises(NonFiniteImageError, match="2 non-finite"):
        check_image(image)


@pytest.mark.parametrize("make, match", [
    (lambda: __import__("wgpu_il").SpotLight([0, 1, 0], [0, -1, 0], intensity=1e39), "exceeds"),
    (lambda: __import__("wgpu_il").Camera.look_at([0, 0, 1], [0, 0, 0], yfov_degrees=1e-6),
     "field of view"),
    (lambda: __import__("wgpu_il").Camera.look_at([1e12, 0, 1], [0, 0, 0]), "beyond"),
])
def test_scene_numbers_out_of_float32_range_are_refused(make, match):
    from wgpu_il.core.numeric import check_camera, check_light

    obj = make()
    with pytest.raises(WgpuIlError, match=match):
        (check_light if hasattr(obj, "intensity") else check_camera)(obj)


@pytest.mark.parametrize("reach", [np.float32(2.5), np.int64(3), np.float64(2.0), 2])
def test_a_light_range_of_any_real_number_type_is_taken(reach):
    """A numpy scalar range (read from an array) is a range: check_light refused
    np.float32(2.5) and np.int64(3) with "range must be a positive finite number", which
    they are. Refused stay what is not a positive finite real (bool, NaN, 0, a string)."""
    from wgpu_il.core.numeric import check_light
    from wgpu_il.scene import PointLight

    check_light(PointLight([0, 1, 0], range=reach))
    for bad in (True, np.nan, 0.0, -1, "2"):
        light = PointLight([0, 1, 0])
        light.range = bad  # assigned after construction (which refuses it too)
        with pytest.raises(WgpuIlError, match="range must be a positive finite number"):
            check_light(light)


# ----------------------------------------------------------------------------- limits


def test_declared_sizes_are_bounded_by_the_file_and_the_budget(monkeypatch):
    from wgpu_il.core.limits import (
        ResourceLimitError,
        check_allocation,
        check_declared_elements,
        check_frame_plan,
        memory_budget,
    )

    check_declared_elements(1000, 3, 4, 10_000, "acc")  # small: fine
    with pytest.raises(ResourceLimitError, match="declares 1,000,000,000 elements"):
        check_declared_elements(10**9, 3, 4, 10_000, "acc")
    monkeypatch.setenv("WGPU_IL_MEMORY_BUDGET_MB", "10")
    assert memory_budget() == 10 << 20
    with pytest.raises(ResourceLimitError, match="beyond the memory budget of 10.0 MiB"):
        check_allocation(11 << 20, "x")
    with pytest.raises(ResourceLimitError, match="--frames"):
        check_frame_plan(10**9, 24, "seq")


@pytest.mark.parametrize("value", ["abc", "nan", "inf", "0", "-1", "-0.5"])
def test_a_memory_budget_not_above_zero_is_refused(monkeypatch, value):
    """WGPU_IL_MEMORY_BUDGET_MB=0 or -1 was clamped to 1 MiB without a word (every render then
    failed "beyond the memory budget of 1.0 MiB"), where abc was refused; inf was an internal
    error (OverflowError)."""
    from wgpu_il.core.limits import memory_budget
    from wgpu_il.errors import WgpuIlError

    monkeypatch.setenv("WGPU_IL_MEMORY_BUDGET_MB", value)
    with pytest.raises(WgpuIlError, match=f"WGPU_IL_MEMORY_BUDGET_MB='{value}' is not a "
                                          "positive number of MiB"):
        memory_budget()


# ----------------------------------------------------------------------------- writers


def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("suffix, patch", [
    (".png", ("imageio.v3", "imwrite", _enospc)),
    (".exr", ("wgpu_il.output.files", "write_exr", lambda *a: (_ for _ in ()).throw(
        RuntimeError('Failed to write pixel data to image file "x". No space left on device.')))),
    (".npy", ("numpy", "save", lambda *a, **k: (_ for _ in ()).throw(
        OSError("196608 requested and 2016 written")))),
])
def test_disk_full_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, suffix, patch):
    import importlib

    module, attr, fn = patch
    target = tmp_path / f"img{suffix}"
    target.write_bytes(SENTINEL)
    monkeypatch.setattr(importlib.import_module(module), attr, fn)
    data = np.zeros((8, 8, 3), np.uint8 if suffix == ".png" else np.float32)
    with pytest.raises(wio.OutputError, match=f"cannot write {target}: no space left"):
        wio.save(target, data)
    assert target.read_bytes() == SENTINEL and sorted(tmp_path.iterdir()) == [target]


def test_permission_denied_on_rename_is_one_line(tmp_path, monkeypatch):
    import os

    target = tmp_path / "img.npy"

    def deny(*a):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(os, "replace", deny)
    with pytest.raises(wio.OutputError, match="permission denied"):
        wio.save(target, np.zeros(3))
    assert list(tmp_path.iterdir()) == []


def test_a_truncated_file_is_not_published(tmp_path, monkeypatch):
    """The read-back catches what the encoder did not report: a PNG cut short."""
    import imageio.v3 as iio

    real = iio.imwrite

    def truncating(path, *a, **k):
        real(path, *a, **k)
        data = Path(path).read_bytes()
        Path(path).write_bytes(data[: len(data) // 2])

    monkeypatch.setattr(iio, "imwrite", truncating)
    target = tmp_path / "img.png"
    target.write_bytes(SENTINEL)
    with pytest.raises(wio.OutputError, match="img.png"):
        wio.save(target, np.full((32, 32, 3), 128, np.uint8))
    assert target.read_bytes() == SENTINEL and len(list(tmp_path.iterdir())) == 1


def test_exr_refuses_volumes_and_keeps_two_channels(tmp_path):
    import OpenEXR

    with pytest.raises(SettingsError, match="volume"):
        wio.save(tmp_path / "v.exr", np.zeros((16, 16, 16), np.float32))
    assert list(tmp_path.iterdir()) == []
    two = np.random.default_rng(1).random((5, 6, 2)).astype(np.float32)
    wio.save(tmp_path / "two.exr", two)
    with OpenEXR.File(str(tmp_path / "two.exr")) as f:
        ch = f.channels()
        got = np.stack([ch["R"].pixels, ch["G"].pixels], axis=-1)
    np.testing.assert_array_equal(got, two)


def test_an_mp4_missing_frames_is_not_published(tmp_path, monkeypatch):
    """ffmpeg exits 'successfully' with a truncated file on a full disk: the frame count read
    back must match what was sent, or the old file stays."""
    import imageio_ffmpeg

    from wgpu_il.output.writers import Mp4Video

    class Frame:
        image = np.zeros((16, 16, 3), np.uint8)
        color = np.zeros((16, 16, 3), np.float32)

    target = tmp_path / "v.mp4"
    target.write_bytes(SENTINEL)
    monkeypatch.setattr(imageio_ffmpeg, "count_frames_and_secs", lambda p: (2, 0.1))
    video = Mp4Video(target, 24.0)
    video.open((16, 16))
    for _ in range(5):
        video.write(Frame())
    with pytest.raises(wio.OutputError, match="holds 2 of 5 frames"):
        video.close()
    assert target.read_bytes() == SENTINEL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_a_frame_interrupted_mid_save_is_not_kept_as_finished(tmp_path, monkeypatch):
    """Ctrl-C while frame 3 is being written: the message's count and the kept files agree (2),
    and the half-written third leaves no file (it once made 3 files for "the 2 finished")."""
    from wgpu_il.output import writers
    from wgpu_il.output.writers import FrameSequence

    class Frame:
        image = np.zeros((8, 8, 3), np.uint8)
        color = np.zeros((8, 8, 3), np.float32)

    real_save, calls = wio.save, []

    def save(path, data, **kw):
        calls.append(path)
        if len(calls) == 3:
            Path(path).write_bytes(b"half a PNG")
            raise KeyboardInterrupt
        real_save(path, data, **kw)

    monkeypatch.setattr(writers.io, "save", save)
    frames = FrameSequence(str(tmp_path / "%02d.png"), linear=False)
    frames.open((8, 8))
    with pytest.raises(KeyboardInterrupt):
        for _ in range(5):
            frames.write(Frame())
    message = frames.interrupted()
    assert frames.count == 2 and "the 2 finished frames" in message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["00.partial.png", "01.partial.png"]


def test_a_frame_name_taken_by_a_folder_leaves_every_frame_as_it_was(tmp_path):
    """A folder in the way of frame 1 is found before frame 0 replaces the last sequence's."""
    from wgpu_il.output.writers import FrameSequence

    class Frame:
        color = np.zeros((8, 8, 3), np.float32)
        image = np.full((8, 8, 3), 7, np.uint8)

    (tmp_path / "00.png").write_bytes(SENTINEL)
    (tmp_path / "01.png").mkdir()
    frames = FrameSequence(str(tmp_path / "%02d.png"), linear=False)
    frames.open((8, 8))
    for _ in range(2):
        frames.write(Frame())
    with pytest.raises(wio.OutputError) as failed:
        frames.close()
    frames.abort()
    assert (tmp_path / "00.png").read_bytes() == SENTINEL
    assert "01.png: it is a directory; the existing frames" in str(failed.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["00.png", "01.png"]
    assert wio.live_temporaries() == []


def test_partial_names_never_replace_files(tmp_path):
    from wgpu_il.output.writers import partial_path

    target = tmp_path / "v.mp4"
    assert partial_path(target).name == "v.partial.mp4"
    (tmp_path / "v.partial.mp4").write_bytes(b"x")
    assert partial_path(target).name == "v.partial-2.mp4"


@pytest.mark.parametrize("name, data, says", [
    ("x.npy", [1.0, 2.0], "writes a numpy array, got list"),  # an AttributeError
    ("x.exr", np.zeros((4, 4, 3), np.complex64), "complex64; .exr holds real numbers"),
    ("x.png", np.zeros((4, 4, 7), np.uint8), "not shape (4, 4, 7)"),  # "read back as 7×4"
    ("x.npy", np.array([None, 1]), "numbers, not Python objects"),  # pickled
])
def test_data_a_format_cannot_hold_is_one_line_before_writing(tmp_path, name, data, says):
    """save() of data its format cannot hold is refused up front: complex numbers to .exr
    were a raw ComplexWarning, their imaginary parts dropped."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SettingsError, match=re.escape(says)):
            wio.save(tmp_path / name, data)
    assert list(tmp_path.iterdir()) == [] and wio.live_temporaries() == []


def test_a_symlinked_output_is_written_through_the_link(tmp_path):
    """`-o link.png` updates the file the link names (as cp and `>` do): the rename onto the
    link replaced it with a regular file and left its target stale. The temporary goes
    beside the target, whose folder may be another file system's."""
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.scenes.export import export_gltf

    (tmp_path / "real").mkdir()
    for name, write in (("img.png", lambda p: wio.save(p, np.full((4, 4, 3), 9, np.uint8))),
                        ("scene.glb", lambda p: export_gltf(builtin_scene("cornell"), p))):
        target, link = tmp_path / "real" / name, tmp_path / name
        target.write_bytes(SENTINEL)
        link.symlink_to(target)
        write(link)
        assert link.is_symlink() and link.resolve() == target
        assert target.read_bytes() != SENTINEL and target.stat().st_size > 0
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["img.png", "scene.glb"]
    assert wio.live_temporaries() == []
    # a link into a missing folder: the message names that folder, not the link's
    from wgpu_il.errors import SceneError

    (tmp_path / "lost.glb").symlink_to(tmp_path / "gone" / "x.glb")
    with pytest.raises(SceneError, match=f"folder '{tmp_path / 'gone'}'"):
        export_gltf(builtin_scene("cornell"), tmp_path / "lost.glb")
    (tmp_path / "lost.png").symlink_to(tmp_path / "gone" / "x.png")
    with pytest.raises(wio.OutputError, match=f"folder {tmp_path / 'gone'} does not exist"):
        wio.save(tmp_path / "lost.png", np.full((4, 4, 3), 9, np.uint8))


def test_a_long_file_name_is_written(tmp_path):
    """A 250-byte name is a valid file name; its temporary's (".NAME.XXXXXXXX.png") is not, and
    `-o` of it failed with "file name too long" after the render: the temporary's name is
    cut to fit. A batch job's stale temporaries are still found under the cut name."""
    from types import SimpleNamespace

    from wgpu_il.batch.spec import Output
    from wgpu_il.batch.worker import remove_stale_temporaries
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.scenes.export import export_gltf

    stem = "é" * 60 + "x" * (250 - 120 - 4)  # 2-byte characters: the cut is in bytes
    png, glb = tmp_path / f"{stem}.png", tmp_path / f"{stem}.glb"
    assert len(png.name.encode()) == 250
    wio.save(png, np.full((4, 4, 3), 9, np.uint8))
    export_gltf(builtin_scene("cornell"), glb)
    assert sorted(tmp_path.iterdir()) == [glb, png] and wio.live_temporaries() == []
    job = SimpleNamespace(id="job", outputs=[Output(stem, "npy")])
    (tmp_path / "job").mkdir()
    stale = wio.make_temporary(tmp_path / "job" / f"{stem}.npy")
    assert len(stale.name.encode()) <= 255
    assert remove_stale_temporaries(tmp_path, job) == 1 and not stale.exists()
    wio.discard_temporary(stale)


# ----------------------------------------------------------------------------- messages


def test_warnings_speak_with_one_voice(capsys):
    from wgpu_il.core.messages import cli_session

    with cli_session():
        warnings.warn("point light(s) skipped\nsecond line")
    err = capsys.readouterr().err
    assert err == "wgpu-il: warning: point light(s) skipped; second line\n"


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_an_interrupt_that_lands_in_a_finalizer_is_delivered_again(capsys, signame):
    """A signal whose handler runs inside a __del__ (a GPU object freed mid-frame) raises
    there, where Python drops the exception: without re-delivery an interrupted animate ran
    to its end and exited 0 (seen once in the signal test under load)."""
    import signal
    import time

    from wgpu_il.core.messages import cli_session

    signum = getattr(signal, signame)

    class FreedMidFrame:
        def __del__(self):
            raise KeyboardInterrupt() if signum == signal.SIGINT else wio.Terminated(signum)

    previous = wio.install_signal_handlers()
    try:
        with cli_session(), pytest.raises(KeyboardInterrupt) as caught:
            FreedMidFrame()  # dropped at once: __del__ raises into the unraisable hook
            # ordinary code, where the re-delivered signal raises (5 ms later from a helper
            # thread; up to 10 s on a loaded 2-core CI host, where 2 s was once not enough)
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                time.sleep(0.001)
    finally:
        wio.restore_signal_handlers(previous)
    assert getattr(caught.value, "signum", signal.SIGINT) == signum
    assert capsys.readouterr().err == ""  # neither a warning nor "Exception ignored in"


def test_report_survives_a_closed_stdout(monkeypatch):
    from wgpu_il.core import messages

    class Closed:
        def write(self, s):
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def fileno(self):
            raise ValueError

    monkeypatch.setattr(sys, "stdout", Closed())
    messages.report("wrote x")  # no exception


@pytest.mark.parametrize("argv", [["render", "--width", "abc"],
                                  ["render", "--trace-budget", "bogus"], ["render", "--no-such"]])
def test_usage_errors_are_one_line_with_status_1(capsys, argv):
    from wgpu_il.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 1 and err.count("\n") == 1 and "--help" in err, err
    assert argv[1] in err


# ----------------------------------------------------------------------------- loader property


def _base_doc():
    from hostile.cases import base_doc

    return base_doc()


BASE = None


def _paths(doc, prefix=()):
    """Every (container, key) inside `doc`, to mutate one of them."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k != "uri":
                out.append((doc, k))
                out += _paths(v)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((doc, i))
            out += _paths(v)
    return out


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-2**70, max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=17),
    st.lists(st.integers(min_value=-3, max_value=10**12), max_size=4),
    st.dictionaries(st.sampled_from(["count", "bufferView", "type", "x"]), st.integers(-1, 10**12),
                    max_size=2))


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(min_value=0), _VALUES), min_size=1, max_size=3))
def test_the_loader_either_reads_clean_numbers_or_raises_our_error(tmp_path_factory, mutations):
    """Whatever one to three values of the Cornell glTF are replaced by, load_scene returns a
    scene whose every number is finite and float32-safe, or raises a WgpuIlError — never
    another exception, never a huge allocation (the budget is 256 MiB here)."""
    import os

    from wgpu_il.core.numeric import MAX_COORDINATE
    from wgpu_il.scenes.load import load_scene

    global BASE
    if BASE is None:
        BASE = _base_doc()
    doc = copy.deepcopy(BASE)
    for index, value in mutations:
        paths = _paths(doc)
        container, key = paths[index % len(paths)]
        container[key] = value
    path = tmp_path_factory.mktemp("prop") / "s.gltf"
    path.write_text(json.dumps(doc))
    os.environ["WGPU_IL_MEMORY_BUDGET_MB"] = "256"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(str(path))
    except WgpuIlError:
        return
    finally:
        del os.environ["WGPU_IL_MEMORY_BUDGET_MB"]
    for m in scene.meshes:
        w = m.world_positions()
        assert np.all(np.isfinite(w)) and np.all(np.abs(w) <= MAX_COORDINATE * 1.01)
        assert np.all(np.isfinite(m.normals))
    for light in scene.lights:
        assert np.all(np.isfinite(light.radiant_color))


@pytest.mark.parametrize("error, says", [("GPUOutOfMemoryError", "ran out of memory"),
                                         ("GPUValidationError", "refused the work"),
                                         (None, "out of memory")])
def test_gpu_failures_during_a_render_are_one_line(tmp_path, capsys, monkeypatch, error, says):
    import wgpu

    from wgpu_il.cli import main
    from wgpu_il.renderer import Renderer

    def fail(self, *a, **k):
        text = ("Out of memory\nwhile creating buffer 'x'" if error == "GPUOutOfMemoryError"
                else "Dimension X value 20000 exceeds the limit of 16384\nin create_texture")
        raise getattr(wgpu, error)(text) if error else MemoryError()

    monkeypatch.setattr(Renderer, "render", fail)
    out = tmp_path / "o.png"
    out.write_bytes(SENTINEL)
    code = main(["render", "cornell", "-o", str(out), "--width", "32", "--height", "32",
                 "--rsm-size", "32", "--kernel", "3"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and says in err, err
    assert out.read_bytes() == SENTINEL


def test_a_gpu_error_that_wgpu_only_logs_stops_the_write(tmp_path, capsys, monkeypatch):
    """wgpu logs (not raises) errors it cannot attribute to the running call: the frame after
    one is not trusted."""
    import logging

    from wgpu_il.cli import main
    from wgpu_il.renderer import Renderer

    real = Renderer.render

    def render(self, *a, **k):
        frame = real(self, *a, **k)
        logging.getLogger("wgpu").error("Validation Error\nCaused by: buffer too large")
        return frame

    monkeypatch.setattr(Renderer, "render", render)
    out = tmp_path / "o.png"
    code = main(["render", "cornell", "-o", str(out), "--width", "32", "--height", "32",
                 "--rsm-size", "32", "--kernel", "3"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "buffer too large" in err, err
    assert not out.exists()


def test_a_reader_that_goes_away_is_not_an_error():
    """`wgpu-il ... | head -2`: once the reader has gone, writing stdout fails with EPIPE; the
    run ends quietly with status 0 (it was not the command's failure)."""
    import subprocess

    code = ("import sys\nfrom wgpu_il.cli.safety import run_safely\n"
            "def chatty():\n    for i in range(200000): print('line', i)\n"
            "sys.exit(run_safely(chatty))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout.readline() == b"line 0\n"
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err == b"", err


def test_a_second_signal_during_the_cleanup_is_no_traceback():
    """A second Ctrl-C (or a SIGTERM) ~20 ms after the first landed in run_safely's gc.collect()
    and printed a traceback. Once the command is over, signals wait until the cleanup is done;
    the handlers from before the command are back afterwards."""
    import subprocess

    code = ("import gc, os, signal, sys\nfrom wgpu_il.cli.safety import run_safely\n"
            "real = gc.collect\n"
            "def collect(*a):\n"
            "    os.kill(os.getpid(), signal.SIGINT); os.kill(os.getpid(), signal.SIGTERM)\n"
            "    return real(*a)\n"
            "gc.collect = collect\n"
            "def interrupted():\n    raise KeyboardInterrupt\n"
            "status = run_safely(interrupted)\n"
            "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler,\n"
            "      signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)\n"
            "sys.exit(status)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.stderr == b"wgpu-il: interrupted\n", proc.stderr.decode()
    assert proc.returncode == 130 and proc.stdout == b"True True\n", proc.stdout


def test_triangles_too_large_for_lavapipe_are_warned_about(renderer):
    """lavapipe drops parts of triangles over ~4e5 m (a ±1e6 m floor of two triangles rendered
    black, exit 0): on a CPU adapter such a scene is named in a warning; a scene whose
    box is smaller than the limit is not measured at all."""
    from wgpu_il.gpu.scene import CPU_MAX_EDGE_M

    scene, _ = _cornell_without("tall_box")
    if renderer.gpu.info.get("adapter_type") != "CPU":
        pytest.skip("the warning is lavapipe's")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        renderer.render(scene, buffers=())
    huge = scene.copy()
    floor = huge.mesh("floor")
    floor.transform = np.diag([2 * CPU_MAX_EDGE_M / 0.556, 1.0, 1.0, 1.0]) @ floor.transform
    with pytest.warns(UserWarning, match=r"'cornell'.*edges up to 2e\+05 m.*subdivide"):
        renderer.render(huge, buffers=())


def test_a_cli_sessions_gpu_errors_end_with_it():
    """A GPU error wgpu logged during one CLI call (`main([...])` from Python, a test) stayed
    in messages.gpu_errors after it: every frame written from Python later in the process
    (writers' check of each frame) refused with that old error."""
    import logging

    from wgpu_il.core import messages

    with messages.cli_session():
        logging.getLogger("wgpu").error("Validation Error\nCaused by: buffer too large")
        with pytest.raises(WgpuIlError, match="buffer too large"):
            messages.check_gpu_errors()
    messages.check_gpu_errors()  # no error of this code's
