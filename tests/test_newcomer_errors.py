"""The mistakes a newcomer makes first, each a one-line error that names the fix (exit status 1):
a misspelt built-in scene, a scene file of a format we do not read, a file that hides a
built-in, export-scene and reference into a folder that is not there (or reference given a
file name), a misspelt or unavailable WGPU_IL_BACKEND. (A buffer the settings do not make:
tests/test_buffer_names.py; --width 0, a missing -o folder for render, a scene without a
light or camera, view without a display: tests/test_cli.py, test_cli_commands.py,
test_viewer.py.)"""

import re

import pytest

from wgpu_il.cli import main


def run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as e:  # a usage error: argparse exits (status 1: core.messages.OneLineParser)
        code = e.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    return code, out, err.strip()


@pytest.mark.parametrize("given, meant", [
    ("cornel", "cornell"), ("Cornell", "cornell"), ("cornell-lamp", "cornell_lamp"),
    ("atrim:4", "atrium:4"), ("occluders", "occluder")])
def test_a_misspelt_built_in_scene_names_the_one_meant(tmp_path, capsys, monkeypatch, given, meant):
    """`render cornel` said "scene file 'cornel' does not exist (built-in scenes: ...)", and
    `export-scene cornel` "unknown built-in scene 'cornel'; built-ins: [...]": now both say
    "did you mean 'cornell'?"."""
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "render", given, "--width", "8", "--height", "8")
    assert code == 1 and f"did you mean '{meant}'?" in err, err
    code, _, err = run(capsys, "export-scene", given, "s.glb")
    assert code == 1 and err.endswith(f"unknown built-in scene {given!r}: did you mean '{meant}'? "
                                      "(built-in scenes: atrium, cornell, cornell4, cornell_lamp, occluder)"), err
    assert list(tmp_path.iterdir()) == []


def test_a_parameter_for_a_built_in_that_takes_none_names_the_ones_that_do(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "render", "cornell:4", "--width", "8", "--height", "8")
    assert code == 1 and "the built-in scene 'cornell' takes no ':' parameter (only atrium:N do)" in err
    code, _, err = run(capsys, "render", "kitchen", "--width", "8", "--height", "8")
    assert code == 1 and "did you mean" not in err and "built-in scenes: atrium" in err  # no near miss


@pytest.mark.parametrize("suffix", [".fbx", ".blend", ".dae", ".stl"])
def test_a_scene_format_we_do_not_read_names_the_conversion(tmp_path, capsys, suffix):
    """An .fbx was "has an unknown extension '.fbx': expected one of .gltf, .glb, .obj", and
    no word of how to get one of those."""
    path = tmp_path / f"model{suffix}"
    path.write_bytes(b"Kaydara FBX Binary  \x00")
    code, _, err = run(capsys, "render", str(path), "--width", "8", "--height", "8")
    assert code == 1 and f"unknown extension '{suffix}'" in err
    assert "convert it to glTF 2.0 (e.g. in Blender: import it, then File > Export > glTF 2.0 (.glb))" in err


def test_a_file_that_hides_a_built_in_scene_says_so(tmp_path, capsys, monkeypatch):
    """A file named `cornell` in the current folder wins over the built-in (the user may mean
    it), but the message was "unknown extension ''", a riddle."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cornell").write_text("notes\n")
    code, _, err = run(capsys, "render", "cornell", "--width", "8", "--height", "8")
    assert code == 1 and "this file hides the built-in scene 'cornell': run from another folder" in err, err


def test_export_scene_into_a_missing_folder_names_mkdir(tmp_path, capsys):
    """It said "cannot export to 'nodir/s.glb': No such file or directory (folder 'nodir')";
    render's -o says how to fix the same mistake."""
    out = tmp_path / "nodir" / "s.glb"
    code, _, err = run(capsys, "export-scene", "cornell", str(out))
    assert code == 1 and err.endswith(f"cannot export to '{out}': folder '{out.parent}' does not exist; "
                                      f"create it (mkdir -p {out.parent}) or write elsewhere"), err
    assert not out.parent.exists()


@pytest.mark.parametrize("name", ["cornell.npz", "refs/cornell.json"])
def test_reference_given_a_file_name_says_o_takes_a_folder(tmp_path, capsys, name):
    """`reference cornell -o cornell.npz` (as `render -o` takes a file) said "-o cornell.npz:
    no such folder (it must exist)": true, and no help. It fails before Mitsuba is imported."""
    out = tmp_path / name
    code, _, err = run(capsys, "reference", "cornell", "-o", str(out))
    assert code == 1 and "-o takes a folder, not a file (the reference is written there as SCENE.npz " \
                         f"and SCENE.json): give one, e.g. -o {out.parent}" in err, err
    code, _, err = run(capsys, "reference", "cornell", "-o", str(tmp_path / "refs"))
    assert code == 1 and f"no such folder; create it (mkdir -p {tmp_path / 'refs'})" in err, err


def _fake_wgpu(*backends):
    import types

    adapters = [types.SimpleNamespace(info={"device": "llvmpipe", "backend_type": b, "adapter_type": "CPU"})
                for b in backends]
    return types.SimpleNamespace(gpu=types.SimpleNamespace(enumerate_adapters_sync=lambda: adapters))


@pytest.mark.parametrize("env, backends, message", [
    # misspelt: it was "no gl GPU adapter found (available: llvmpipe (OpenGL)). ... install lavapipe"
    ({"WGPU_IL_BACKEND": "gl"}, ("Vulkan", "OpenGL"),
     "WGPU_IL_BACKEND='gl' is not a backend (did you mean 'opengl'?): use vulkan, opengl, opengles, "
     "metal, d3d12, d3d11, any, or unset it for Vulkan"),
    # a backend this machine lacks: lavapipe is no fix for it
    ({"WGPU_IL_BACKEND": "metal"}, ("Vulkan",),
     "no metal GPU adapter found (available: llvmpipe (Vulkan)). Unset WGPU_IL_BACKEND (Vulkan) or "
     "set WGPU_IL_BACKEND=any"),
    # no Vulkan driver (VK_ICD_FILENAMES=/none.json does it for real), an OpenGL one: name both fixes
    ({}, ("OpenGL",), "no vulkan GPU adapter found (available: llvmpipe (OpenGL)). On Debian/Ubuntu "
     "without a GPU install lavapipe: apt-get install mesa-vulkan-drivers; or try the OpenGL "
     "adapter: WGPU_IL_BACKEND=opengl"),
    ({}, (), "no vulkan GPU adapter found (available: none). On Debian/Ubuntu without a GPU install "
     "lavapipe: apt-get install mesa-vulkan-drivers"),
    ({"WGPU_IL_ADAPTER": "nvidia"}, ("Vulkan",), "no adapter matches WGPU_IL_ADAPTER='nvidia' (backend "
     "vulkan); available: llvmpipe (Vulkan): set WGPU_IL_ADAPTER to part of one of these names, or unset it"),
])
def test_no_adapter_names_the_fix(monkeypatch, env, backends, message):
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.gpu.device import candidate_adapters

    for name in ("WGPU_IL_BACKEND", "WGPU_IL_ADAPTER"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    with pytest.raises(DeviceLimitError) as refused:
        candidate_adapters(_fake_wgpu(*backends))
    assert str(refused.value) == message


def test_the_backend_names_are_wgpus(monkeypatch):
    """Each WGPU_IL_BACKEND value but `any` is an adapter's backend_type as wgpu-native spells it."""
    from wgpu.backends.wgpu_native import _mappings

    from wgpu_il.gpu.device import BACKENDS

    spelled = {name.lower() for name in _mappings.enum_str2int["BackendType"]}
    assert set(BACKENDS) - {"any"} <= spelled, spelled


def test_info_says_a_field_the_driver_leaves_empty_is_not_reported():
    """The GL backend reports no vendor: `wgpu-il info` printed "vendor:    (CPU)"."""
    from wgpu_il.gpu.device import Gpu, describe

    info = {"device": "llvmpipe", "vendor": "", "adapter_type": "CPU", "backend_type": "OpenGL",
            "description": None}
    lines = describe(Gpu(None, None, info, frozenset(), {})).splitlines()
    assert lines[:4] == ["adapter:  llvmpipe", "vendor:   (not reported) (CPU)",
                         "backend:  OpenGL", "driver:   (not reported)"]


def test_every_backend_value_the_docs_give_is_one_the_code_takes():
    """Now that a value the code does not know is refused, the README's `WGPU_IL_BACKEND=X`
    (and `metal`, `d3d12` of the same list) must be ones it knows."""
    from pathlib import Path

    from wgpu_il.gpu.device import BACKENDS

    root = Path(__file__).resolve().parents[1]
    text = " ".join(p.read_text(encoding="utf-8") for p in [root / "README.md", *(root / "docs").glob("*.md")])
    named = set(re.findall(r"WGPU_IL_BACKEND=(\w+)", text))
    assert "opengl" in named and named <= set(BACKENDS), named
    assert "`WGPU_IL_BACKEND=opengl`, `metal`, `d3d12` or `any`" in text and {"metal", "d3d12"} <= set(BACKENDS)


@pytest.mark.parametrize("argv, hint", [
    (["render", "cornell", "--widht", "32"], "unrecognized arguments: --widht 32; did you mean --width?"),
    (["render", "cornell", "--il", "kernal"], "(choose from 'hybrid', 'kernel', 'naive4', 'full', 'off'); "
                                              "did you mean 'kernel'?"),
    (["render", "cornell", "--shadows", "Grid"], "did you mean 'grid'?"),
    (["rendr", "cornell"], "did you mean 'render'?"),
    (["view", "--hud", "txt"], "did you mean 'text'?"),
])
def test_a_misspelt_option_or_value_names_the_one_meant(capsys, argv, hint):
    """`--widht 32` was "unrecognized arguments: --widht 32", and a misspelt choice a list of
    every choice: each now names the near one, before the usual "(see ... --help)"."""
    code, _, err = run(capsys, *argv)
    assert code == 1 and hint in err and err.endswith("--help)"), err


def test_an_option_or_value_near_nothing_gets_no_guess(capsys):
    code, _, err = run(capsys, "render", "cornell", "--frobnicate", "3")
    assert code == 1 and "did you mean" not in err and "unrecognized arguments: --frobnicate 3" in err
    code, _, err = run(capsys, "render", "cornell", "--il", "xyz")
    assert code == 1 and "did you mean" not in err and "invalid choice: 'xyz'" in err


def test_a_misspelt_setting_value_in_python_names_the_one_meant():
    """Renderer(il="kernal") said "il must be one of [...], got 'kernal'"; the command line's
    choices now name the near one, and so does the Python API."""
    from wgpu_il.errors import SettingsError
    from wgpu_il.settings import RenderSettings

    with pytest.raises(SettingsError, match=r"^il must be one of \[.*\], got 'kernal' \(did you mean 'kernel'\?\)$"):
        RenderSettings.create(width=8, height=8, il="kernal")
    with pytest.raises(SettingsError, match=r"got 'sideways'$"):  # near nothing: no guess
        RenderSettings.create(width=8, height=8, il="sideways")
    # a numeric choice given as text: the number, not "did you mean '0.5'?" (the text again)
    with pytest.raises(SettingsError, match=r"^il_scale must be one of \[1\.0, 0\.5, 0\.25\], got '0\.5' "
                                            r"\(give the number 0\.5, not the text\)$"):
        RenderSettings.create(width=8, height=8, il_scale="0.5")


@pytest.mark.gpu
def test_a_buffer_the_frame_did_not_read_back_says_how_to_ask_for_it():
    """After render(scene, buffers=()) (the fast path), frame.buffers["il.lowres"] was a bare
    KeyError('il.lowres'); the README's own example reads it from a frame of buffers="all"."""
    import wgpu_il
    from wgpu_il import Renderer

    scene = wgpu_il.load_scene("cornell")
    frame = Renderer(16, 12, rsm_size=32, kernel=3, shadows="off").render(scene, buffers=["direct"])
    assert frame.buffers["direct"].shape[:2] == (12, 16) and frame.buffers.get("il.lowres") is None
    with pytest.raises(KeyError) as missing:
        frame.buffers["il.lowres"]
    assert missing.value.args[0] == (
        "'il.lowres' was not read back by this frame (it read: direct): ask for it, render(scene, "
        "buffers=['il.lowres']) or buffers='all' (renderer.buffer_names(scene) lists the names a frame has)")
    assert "il.lowres" not in frame.buffers and list(frame.buffers) == ["direct"]
    # a typo was told to ask for itself, render(scene, buffers=['direkt']), which no frame has
    with pytest.raises(KeyError) as typo:
        frame.buffers["direkt"]
    assert typo.value.args[0] == ("unknown buffer 'direkt' (did you mean 'direct'?): no frame "
                                  "has it (renderer.buffer_names(scene) lists the names a frame "
                                  "has)")


def test_view_with_a_display_that_is_not_there_says_so(tmp_path):
    """With DISPLAY naming no X server (an ssh session's left-over one), `wgpu-il view` printed
    glfw's warnings and died of glfw's assertion (`window != NULL`, exit status 134); the check
    for an unset DISPLAY did not see it. Now: one line naming the fix, status 1. (A process of
    its own: glfw, once initialised on a real display, would not look at DISPLAY again.)"""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY", "DISPLAY")}
    env.update(DISPLAY=":4717", PYTHONPATH=os.pathsep.join([str(root), env.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "wgpu_il", "view", "cornell", "--frames", "1"], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    assert proc.stderr == ("wgpu-il: error: cannot open the display (DISPLAY=:4717: X11: Failed to open "
                           "display :4717): set DISPLAY to a running X server (ssh -X, or the desktop's), or "
                           "run under Xvfb (xvfb-run wgpu-il view); `wgpu-il render` works without one\n")


@pytest.mark.parametrize("given, buffer, suggested", [
    ("DIR", None, "DIR/cornell.png"), ("new/", None, "new/cornell.png"), ("DIR", "direct", "DIR/cornell.direct.png")])
def test_render_into_a_directory_names_a_file_in_it(tmp_path, capsys, monkeypatch, given, buffer, suggested):
    """`render cornell -o out/` (meaning: into out/) said "output out: unknown extension ''"."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "DIR").mkdir()
    argv = ["render", "cornell", "-o", given, "--width", "8", "--height", "8"]
    argv += ["--buffer", buffer] if buffer else []
    code, _, err = run(capsys, *argv)
    verb = "is" if given == "DIR" else "names"
    assert code == 1 and err.endswith(f"-o {given} {verb} a directory; -o takes a file name: e.g. -o {suggested}"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["DIR"] and not any((tmp_path / "DIR").iterdir())
