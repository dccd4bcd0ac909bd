"""The command line: outputs by extension, buffers, and clear errors with non-zero exits (issue 2)."""

import json
import os

import numpy as np
import pytest

from wgpu_il.cli import main

SMALL = ["--width", "48", "--height", "40", "--rsm-size", "64", "--kernel", "5"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_render_png_exr_npy(tmp_path, capsys):
    import imageio.v3 as iio
    import OpenEXR

    code, out, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "c.png"), *SMALL)
    assert code == 0, err
    assert "wrote" in out and "c.png" in out and "ms" in out
    png = iio.imread(tmp_path / "c.png")
    assert png.shape == (40, 48, 3) and png.dtype == np.uint8 and png.max() > 100
    assert run(capsys, "render", "cornell", "-o", str(tmp_path / "c.npy"), *SMALL)[0] == 0
    linear = np.load(tmp_path / "c.npy")
    assert linear.shape == (40, 48, 3) and linear.dtype == np.float32 and linear.max() > 0.1
    assert run(capsys, "render", "cornell", "-o", str(tmp_path / "c.exr"), *SMALL)[0] == 0
    with OpenEXR.File(str(tmp_path / "c.exr")) as f:
        rgb = f.channels()["RGB"].pixels
    np.testing.assert_allclose(rgb, linear, rtol=1e-6)


def test_a_file_cameras_other_aspect_ratio_is_said(tmp_path, capsys):
    """A glTF camera with aspectRatio 2 rendered at 48×40: one warning line naming the size that
    frames it as the file does; at 80×40 (its own ratio) nothing is said."""
    from wgpu_il import load_scene
    from wgpu_il.scene import Camera
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene("cornell")
    scene.cameras = [Camera(scene.camera.world_from_camera, scene.camera.yfov, aspect=2.0)]
    path = export_gltf(scene, tmp_path / "wide.gltf")
    light = ["--il", "off", "-o", str(tmp_path / "w.npy")]
    code, _, err = run(capsys, "render", str(path), *SMALL, *light)
    assert code == 0 and err.count("\n") == 1, err
    assert err.startswith("wgpu-il: warning: the camera's aspect ratio 2 (the file's "
                          "aspectRatio) is not the image's 48×40 (1.2): the image keeps the "
                          "camera's vertical field of view and shows less at the sides than the "
                          "file frames; --width 80 --height 40 frames it as the file does"), err
    code, _, err = run(capsys, "render", str(path), "--width", "80", "--height", "40",
                       "--rsm-size", "64", *light)
    assert code == 0 and "aspect" not in err, err


def test_render_buffer(tmp_path, capsys):
    code, out, err = run(capsys, "render", "cornell", "--buffer", "gbuffer.normal",
                         "-o", str(tmp_path / "n.npy"), *SMALL)
    assert code == 0, err
    n = np.load(tmp_path / "n.npy")
    covered = n[..., :3].any(-1)
    np.testing.assert_allclose(np.linalg.norm(n[covered][:, :3], axis=-1), 1, atol=1e-5)
    assert "as a picture" not in out  # .npy: the values themselves
    code, out, err = run(capsys, "render", "cornell", "--buffer", "rsm.flux", "-o", str(tmp_path / "f.png"), *SMALL)
    assert code == 0, err
    assert "4 channels, as a picture (.exr or .npy keep its values)" in out
    code, _, err = run(capsys, "render", "cornell", "--buffer", "nonsense", "-o", str(tmp_path / "x.png"), *SMALL)
    assert code == 1 and "unknown buffer" in err and "gbuffer.normal" in err


@pytest.mark.parametrize("name", ["", " "])
def test_an_empty_buffer_name_is_refused_not_read_as_no_buffer(tmp_path, capsys, name):
    """`--buffer ""` (an unset shell variable) rendered and wrote the final image, exit 0,
    where a buffer was asked for."""
    code, out, err = run(capsys, "render", "cornell", "--buffer", name, "-o",
                         str(tmp_path / "x.npy"), *SMALL)
    assert code == 1 and err.startswith("wgpu-il: error: --buffer needs a buffer's name"), err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "x.npy").exists() and not out


def test_a_buffer_of_one_light_view_says_which_view_it_holds(tmp_path, capsys):
    """With several light views (a point light's six faces, several lights) the per-view
    intermediates (rsm.*, shadow_map.depth, vpl.*, ...) hold only the last view's: --buffer
    il.lowres of a point light wrote the −z face's share of the IL (1.3% of the wall's in the
    floor-and-wall scene), with nothing said. Now one warning line says so and what to do; a
    light-summed buffer (il.lowres is one now: light_sum.py), and any buffer of a one-view
    frame, warn nothing."""
    point = ["--light", "point:0,0.3,0:0.05"]
    for name in ("vpl.flux",):
        code, _, err = run(capsys, "render", "cornell", *point, "--buffer", name,
                           "-o", str(tmp_path / f"{name}.npy"), *SMALL)
        assert code == 0 and (tmp_path / f"{name}.npy").exists(), err
        lines = [line for line in err.splitlines() if "warning" in line]
        assert len(lines) == 1 and f"{name} holds the last of the frame's 6 light views" in lines[0] \
            and "one light" in lines[0], err
    for name in ("il.upsampled", "il.lowres", "shadow.blocked_lowres"):
        code, _, err = run(capsys, "render", "cornell", *point, "--buffer", name,
                           "-o", str(tmp_path / f"{name}.npy"), *SMALL)
        assert code == 0 and "warning" not in err, err
    code, _, err = run(capsys, "render", "cornell", "--buffer", "rsm.flux",  # one view: as it was
                       "-o", str(tmp_path / "one.npy"), *SMALL)
    assert code == 0 and "warning" not in err, err


def test_default_output_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "render", *SMALL)[0] == 0
    assert (tmp_path / "cornell.png").is_file()


def test_help_documents_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["render", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for option in ("--width", "--height", "--buffer", "--exposure", "--il", "--kernel",
                   "--rsm-size", "--il-scale", "--camera", "--light", "-o"):
        assert option in text


@pytest.mark.parametrize("argv, prog", [
    (["render", "cornell", "--no-such-option"], "wgpu-il render"),
    (["bench", "--frames", "2", "--zzz", "1"], "wgpu-il bench"),
    (["render", "--kernel", "abc"], "wgpu-il render"),
    (["--no-such-option"], "wgpu-il"),
])
def test_usage_errors_name_the_subcommand_and_exit_1(capsys, argv, prog):
    """An unknown option of a subcommand was reported by the top-level parser, pointing at
    `wgpu-il --help`, which does not list the subcommand's options."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 1
    assert err.count("\n") == 1 and err.startswith(f"{prog}: error: "), err
    assert err.rstrip().endswith(f"(see {prog} --help)"), err


def test_info(capsys):
    code, out, _ = run(capsys, "info")
    assert code == 0 and "adapter:" in out and "Vulkan" in out and "max-texture-dimension-2d" in out


def _gltf(tmp_path, doc, name="s.gltf"):
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return str(p)


MINIMAL_MESH = {
    "asset": {"version": "2.0"},
    "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,"
                 "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAAAAAAIA/"}],
    "bufferViews": [{"buffer": 0, "byteLength": 36}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                   "min": [0, 0, 0], "max": [1, 0, 1]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
    "nodes": [{"mesh": 0}],
    "scenes": [{"nodes": [0]}],
}


@pytest.mark.parametrize("case, message", [
    ("missing", "not found|no such|does not exist"),
    ("malformed", "JSON|json"),
    ("no_light", "light"),
    ("no_camera", "camera"),
    ("point_light", "no camera"),  # point lights are supported: only the camera is missing
    ("escaping_uri", "outside|escape"),
])
def test_bad_scene_files(tmp_path, capsys, case, message):
    import re

    out = str(tmp_path / "o.png")
    if case == "missing":
        path = str(tmp_path / "nope.gltf")
    elif case == "malformed":
        path = _gltf(tmp_path, '{"asset": {"version": "2.0"}, "nodes": [')
    elif case == "no_light":
        path = _gltf(tmp_path, MINIMAL_MESH)
    elif case == "no_camera":
        path = _gltf(tmp_path, MINIMAL_MESH)
        code, _, err = run(capsys, "render", path, "-o", out, "--light", "spot:0,2,0:0,0,0:5", *SMALL)
        assert code == 1 and re.search(message, err) and "--camera" in err
        assert not os.path.exists(out)
        return
    elif case == "point_light":
        doc = dict(MINIMAL_MESH, extensionsUsed=["KHR_lights_punctual"],
                   extensions={"KHR_lights_punctual": {"lights": [{"type": "point"}]}})
        doc["nodes"] = [{"mesh": 0}, {"extensions": {"KHR_lights_punctual": {"light": 0}}}]
        doc["scenes"] = [{"nodes": [0, 1]}]
        path = _gltf(tmp_path, doc)
    else:
        doc = json.loads(json.dumps(MINIMAL_MESH))
        doc["buffers"][0]["uri"] = "../../etc/passwd"
        path = _gltf(tmp_path, doc)
    code, out_text, err = run(capsys, "render", path, "-o", out, *SMALL)
    assert code == 1, (out_text, err)
    assert re.search(message, err, re.I), err
    assert "Traceback" not in err
    assert not os.path.exists(out)


@pytest.mark.parametrize("argv, message", [
    (["--width", "0"], "at least 1"),
    (["--width", "100000"], "texture limit"),
    (["--kernel", "4"], "odd"),
    (["--rsm-size", "100000"], "texture limit|exceeds"),
    (["--light", "spot:1,2"], "spot:"),
    (["--camera", "garbage"], "EX,EY,EZ"),
])
def test_bad_options(tmp_path, capsys, argv, message):
    import re

    out = tmp_path / "o.png"
    code, _, err = run(capsys, "render", "cornell", "-o", str(out), *SMALL[4:], *argv)
    assert code == 1 and re.search(message, err), err
    assert not out.exists()


def test_unwritable_output(tmp_path, capsys):
    code, _, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "missing_dir" / "x.png"), *SMALL)
    assert code == 1 and "does not exist" in err
    code, _, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "x.jpg"), *SMALL)
    assert code == 1 and ".png" in err
    (tmp_path / "dir.png").mkdir()
    code, _, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "dir.png"), *SMALL)
    assert code == 1 and "directory" in err


def test_output_never_half_written(tmp_path, monkeypatch):
    """A failure while writing leaves neither a partial file nor a temporary one behind."""
    from wgpu_il.output import files as io

    target = tmp_path / "img.npy"
    target.write_bytes(b"previous")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "save", boom)
    with pytest.raises(Exception, match="(?i)no space left"):
        io.save(target, np.zeros((2, 2, 3), np.float32))
    assert target.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["img.npy"]


def test_export_scene_roundtrip(tmp_path, capsys):
    path = tmp_path / "cornell.gltf"
    code, out, err = run(capsys, "export-scene", "cornell", str(path))
    assert code == 0, err
    code, out, err = run(capsys, "render", str(path), "-o", str(tmp_path / "a.npy"), *SMALL)
    assert code == 0, err
    assert run(capsys, "render", "cornell", "-o", str(tmp_path / "b.npy"), *SMALL)[0] == 0
    np.testing.assert_allclose(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"), atol=1e-4)
    assert run(capsys, "export-scene", "nosuch", str(path))[0] == 1


def test_an_output_name_too_long_for_the_file_system_is_one_line(tmp_path, capsys):
    """A 300-byte file name (ext4 and most file systems allow 255): Path.is_dir() raised
    OSError ENAMETOOLONG, an internal error, before anything was rendered."""
    out = tmp_path / ("x" * 300 + ".png")
    code, _, err = run(capsys, "render", "cornell", "-o", str(out), *SMALL)
    assert code == 1 and err.startswith("wgpu-il: error: cannot write ") and "internal" not in err
    assert err.rstrip().endswith("File name too long") and len(err.strip().splitlines()) == 1
