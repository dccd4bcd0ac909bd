"""Choosing one of a multi-camera glTF's cameras: their names (node names, made unique), the
--camera NAME|INDEX rule beside the explicit E:T form, the one-line errors, the note naming the
camera used, render(camera=NAME|index), batch cameras entries and animate following an
animated camera node."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_loader import GltfBuilder

from wgpu_il.batch import SpecError, expand_jobs, parse_spec
from wgpu_il.cli import main
from wgpu_il.errors import SettingsError
from wgpu_il.scene import Camera
from wgpu_il.scenes.cameras import SceneCamera, parse_camera_option
from wgpu_il.scenes.load import load_scene

SMALL = ["--width", "32", "--height", "24", "--rsm-size", "64", "--il", "off"]
QUAD = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]
#: a camera named like the explicit form: only `name:` picks it
COLON_NAME = "1,2,3:0,0,0"


def multi_camera_gltf(folder, animated: bool = False):
    """A floor quad lit by a spot from above, seen by "Front", "Top", an unnamed camera whose
    camera object is named "Lens", and one named COLON_NAME; `animated`: "Top" slides along
    +X over one second."""
    b = GltfBuilder()
    b.add("meshes", {"name": "floor", "primitives": [b.primitive(QUAD, (0, 2, 1, 0, 3, 2))]})
    b.add("nodes", {"mesh": 0, "name": "floor"})
    persp = {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}}
    for name in ("Front", "Top", None, COLON_NAME):
        cam = b.add("cameras", dict(persp, name="Lens" if name is None else "shared"))
        node = {"camera": cam}
        if name is not None:
            node["name"] = name
        b.add("nodes", node)
    b.doc["nodes"][1].update(translation=[0, 0.5, 3])  # Front: looks down −Z at the floor
    b.doc["nodes"][2].update(translation=[0, 3, 0], rotation=[-0.7071068, 0, 0, 0.7071068])
    b.doc["nodes"][3].update(translation=[2, 1, 2])
    b.doc["nodes"][4].update(translation=[-2, 1, 2])
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 30, "spot": {"outerConeAngle": 0.9}}]}}
    b.add("nodes", {"name": "lamp", "translation": [0, 2, 0],
                    "rotation": [-0.7071068, 0, 0, 0.7071068],
                    "extensions": {"KHR_lights_punctual": {"light": 0}}})
    if animated:
        times = b.accessor(np.array([0.0, 1.0]))
        moves = b.accessor(np.array([[0, 3, 0], [0.8, 3, 0]]))
        b.add("animations", {"name": "slide", "samplers": [{"input": times, "output": moves}],
                             "channels": [{"sampler": 0, "target": {"node": 2,
                                                                    "path": "translation"}}]})
    b.doc["scenes"] = [{"nodes": list(range(len(b.doc["nodes"])))}]
    return b.write(folder, "multi", "glb")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cameras_are_named_by_their_nodes_made_unique(tmp_path):
    """The node's name, else the camera object's, else camera{i}; two of one name get _2."""
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene(multi_camera_gltf(tmp_path))
    assert [c.name for c in scene.cameras] == ["Front", "Top", "Lens", COLON_NAME]
    # export-scene keeps them (a camera made in code, without a name, is written camera{i})
    again = load_scene(export_gltf(scene, tmp_path / "again.glb"))
    assert [c.name for c in again.cameras] == ["Front", "Top", "Lens", COLON_NAME]
    scene.cameras.append(Camera.look_at((0, 1, 4), (0, 0, 0)))
    again = load_scene(export_gltf(scene, tmp_path / "again.glb"))
    assert [c.name for c in again.cameras][-1] == "camera4"
    b = GltfBuilder()
    b.mesh()
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}})
    b.add("nodes", {"mesh": 0})
    for _ in range(2):
        b.add("nodes", {"camera": 0, "name": "Cam", "translation": [0, 0, 2]})
    b.add("nodes", {"camera": 0, "translation": [0, 0, 3]})
    b.doc["scenes"] = [{"nodes": [0, 1, 2, 3]}]
    b.doc["extensionsUsed"] = []
    scene = load_scene(b.write(tmp_path, "dup"), light=None, lights=[])
    assert [c.name for c in scene.cameras] == ["Cam", "Cam_2", "camera0"]


def test_an_unnamed_camera_takes_no_name_another_camera_has(tmp_path):
    """An unnamed camera was exported as camera{index}, which a camera of the scene may be
    named: after the round trip two cameras were "camera1" (loaded as camera1 and camera1_2)
    and --camera camera1 picked the unnamed one. Names given come first, in export-scene and
    in the loader (whatever the order of the file's nodes): the unnamed one is camera1_2."""
    from argparse import Namespace

    from wgpu_il.cli.common import load_scene_with_camera
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene(multi_camera_gltf(tmp_path))
    scene.cameras[1].name = ""  # Front, (no name), Lens, COLON_NAME, camera1
    scene.cameras.append(Camera.look_at((0, 1, 4), (0, 0, 0), name="camera1"))
    path = export_gltf(scene, tmp_path / "clash.glb")
    doc_names = [c["name"] for c in json.loads(path.read_bytes()[20:20 + int.from_bytes(
        path.read_bytes()[12:16], "little")])["cameras"]]
    assert doc_names == ["Front", "camera1_2", "Lens", COLON_NAME, "camera1"]
    again = load_scene(path)
    assert [c.name for c in again.cameras] == doc_names
    picked = load_scene_with_camera(Namespace(scene=str(path), camera="camera1"), []).camera
    np.testing.assert_allclose(picked.position, (0, 1, 4))
    # a file whose unnamed camera comes before the one named "camera0": that one keeps it
    b = GltfBuilder()
    b.mesh()
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}})
    b.add("nodes", {"mesh": 0})
    b.add("nodes", {"camera": 0, "translation": [0, 0, 3]})
    b.add("nodes", {"camera": 0, "name": "camera0", "translation": [0, 0, 2]})
    b.doc["scenes"] = [{"nodes": [0, 1, 2]}]
    b.doc["extensionsUsed"] = []
    loaded = load_scene(b.write(tmp_path, "first"), light=None, lights=[])
    assert [c.name for c in loaded.cameras] == ["camera0_2", "camera0"]
    assert [c.name for c in load_scene(export_gltf(loaded, tmp_path / "back.glb"), light=None,
                                       lights=[]).cameras] == ["camera0_2", "camera0"]


def test_the_camera_option_rule_keeps_names_and_the_explicit_form_apart():
    assert isinstance(parse_camera_option("0,1,3:0,0,0"), Camera)
    assert parse_camera_option("2") == SceneCamera(2)
    assert parse_camera_option("Top") == SceneCamera("Top")
    assert parse_camera_option(f"name:{COLON_NAME}") == SceneCamera(COLON_NAME)
    assert parse_camera_option("name:2") == SceneCamera("2")
    with pytest.raises(SettingsError, match="name:NAME"):
        parse_camera_option("1,2:0,0,0")
    with pytest.raises(SettingsError, match="nor a scene camera's NAME or INDEX"):
        parse_camera_option(" ")


def test_render_picks_a_camera_by_name_or_index_and_says_which_by_default(tmp_path, capsys):
    path = str(multi_camera_gltf(tmp_path))
    images = {}
    for choice in (None, "Top", "1", "Lens", f"name:{COLON_NAME}", COLON_NAME):
        out = tmp_path / f"{len(images)}.npy"
        extra = [] if choice is None else ["--camera", choice]
        code, _, err = run(capsys, "render", path, *SMALL, "-o", str(out), *extra)
        assert code == 0, err
        images[choice] = np.load(out)
        if choice is None:
            assert err == ("wgpu-il: scene has 4 cameras; using 'Front' (0): --camera "
                           "NAME|INDEX picks another\n"), err
        elif choice == COLON_NAME:  # the explicit form, and said so
            assert "read as a camera at E looking at T" in err and f"name:{COLON_NAME}" in err
        else:
            assert err == "", err
    np.testing.assert_array_equal(images["Top"], images["1"])
    for a, b in ((None, "Top"), ("Top", "Lens"), ("Lens", f"name:{COLON_NAME}"),
                 (f"name:{COLON_NAME}", COLON_NAME)):
        assert not np.array_equal(images[a], images[b]), (a, b)


@pytest.mark.parametrize("choice, message", [
    ("Topp", "wgpu-il: error: --camera Topp: scene 'multi.glb' has 4 cameras and none is named "
             "'Topp': 0 'Front', 1 'Top', 2 'Lens', 3 '1,2,3:0,0,0'; did you mean 'Top'?"),
    ("7", "wgpu-il: error: --camera 7: scene 'multi.glb' has 4 cameras (indices 0 to 3): "
          "0 'Front', 1 'Top', 2 'Lens', 3 '1,2,3:0,0,0'"),
])
def test_an_unknown_camera_is_one_line_listing_the_scenes(tmp_path, capsys, choice, message):
    path = str(multi_camera_gltf(tmp_path))
    for command, out in (("render", "x.png"), ("animate", "x_%02d.png")):
        code, _, err = run(capsys, command, path, *SMALL, "-o", str(tmp_path / out),
                           "--camera", choice)
        assert code == 1 and err == message + "\n", err
    assert list(tmp_path.glob("x*")) == []


def test_a_scene_without_cameras_says_it_has_none(tmp_path, capsys):
    b = GltfBuilder()
    b.mesh()
    b.add("nodes", {"mesh": 0})
    b.doc["scenes"] = [{"nodes": [0]}]
    path = b.write(tmp_path, "bare")
    code, _, err = run(capsys, "render", str(path), *SMALL, "--light", "point:0,1,1:5",
                       "--camera", "Top")
    assert code == 1 and err.count("\n") == 1
    assert "--camera Top: scene 'bare.gltf' has no camera of its own" in err, err


def test_python_render_takes_a_camera_name_or_index(tmp_path):
    from wgpu_il import Renderer

    scene = load_scene(multi_camera_gltf(tmp_path))
    r = Renderer(32, 24, rsm_size=64, il="off")
    by_name = r.render(scene, camera="Top").image
    by_index = r.render(scene, camera=1).image
    by_object = r.render(scene, camera=scene.cameras[1]).image
    np.testing.assert_array_equal(by_name, by_index)
    np.testing.assert_array_equal(by_name, by_object)
    assert not np.array_equal(by_name, r.render(scene).image)
    with pytest.raises(SettingsError, match=r"camera='Topp': .*did you mean 'Top'\?"):
        r.render(scene, camera="Topp")
    with pytest.raises(SettingsError, match=r"camera=9: .* \(indices 0 to 3\)"):
        r.render(scene, camera=9)
    with pytest.raises(SettingsError, match=r"camera='1'.*camera=1 \(an int\) picks by index"):
        r.render(scene, camera="1")


def test_a_frame_names_the_camera_it_was_seen_from(tmp_path, capsys):
    """render() of a scene of several cameras without camera= rendered the first without a word
    (the command line says which in one line; Python code was told nothing): Frame.stats
    names it, as it does a camera picked by name or index, and says None for a Camera of the
    caller's own. Nothing on stderr, and frames() says the same of each frame."""
    from wgpu_il import Renderer

    scene = load_scene(multi_camera_gltf(tmp_path))
    r = Renderer(16, 12, rsm_size=16, il="off")
    capsys.readouterr()
    for camera, index, name in ((None, 0, "Front"), ("Top", 1, "Top"), (2, 2, "Lens"),
                                (scene.cameras[3], 3, COLON_NAME)):
        stats = r.render(scene, camera=camera, buffers=()).stats
        assert (stats["camera"], stats["camera_name"]) == (index, name), camera
    own = Camera.look_at((0, 1, 4), (0, 0, 0))
    assert (r.render(scene, camera=own).stats["camera"], own.name) == (None, "")
    frames = list(r.frames(scene, [None, (scene.cameras[1], None), (own, None)]))
    assert [(f.stats["camera"], f.stats["camera_name"]) for f in frames] == [
        (0, "Front"), (1, "Top"), (None, "")]
    assert capsys.readouterr().err == ""


def test_batch_cameras_pick_the_scenes_own(tmp_path, capsys):
    path = multi_camera_gltf(tmp_path)
    spec = {"scenes": [path.name], "outputs": ["image"]}
    jobs = expand_jobs(parse_spec({**spec, "cameras": ["all"]}, tmp_path))
    assert [j.camera["name"] for j in jobs] == ["Front", "Top", "Lens", COLON_NAME]
    jobs = expand_jobs(parse_spec({**spec, "cameras": ["Top", 0, {"scene": COLON_NAME}]},
                                  tmp_path))
    assert [j.camera["index"] for j in jobs] == [1, 0, 3]
    assert capsys.readouterr().err == ""
    # the command says which camera "scene" is; expand_jobs called from Python is quiet, as
    # render(scene) is (a bare stderr line that no warning filter could silence)
    from wgpu_il.core.messages import cli_session

    expand_jobs(parse_spec({**spec, "cameras": ["scene"]}, tmp_path))
    assert capsys.readouterr().err == ""
    with cli_session():
        expand_jobs(parse_spec({**spec, "cameras": ["scene"]}, tmp_path))
    assert capsys.readouterr().err == (
        "wgpu-il: multi.glb: scene has 4 cameras; \"scene\" uses 'Front' (0): a cameras entry "
        "NAME, INDEX or \"all\" picks others\n")
    with pytest.raises(SpecError, match=r"none is named 'Topp'.*did you mean 'Top'\?"):
        expand_jobs(parse_spec({**spec, "cameras": ["Topp"]}, tmp_path))
    with pytest.raises(SpecError, match=r"indices 0 to 3"):
        expand_jobs(parse_spec({**spec, "cameras": [4]}, tmp_path))
    # the images: the batch's "Top" is render --camera Top
    (tmp_path / "spec.json").write_text(json.dumps({**spec, "cameras": ["Top"], "settings": {
        "width": 32, "height": 24, "rsm_size": 64, "il": "off"}}))
    code, _, err = run(capsys, "batch", str(tmp_path / "spec.json"), "--out",
                       str(tmp_path / "out"))
    assert code == 0, err
    code, _, err = run(capsys, "render", str(path), *SMALL, "--camera", "Top", "-o",
                       str(tmp_path / "top.png"))
    assert code == 0, err
    from PIL import Image

    written = next((tmp_path / "out").rglob("*.png"))
    np.testing.assert_array_equal(np.asarray(Image.open(written)),
                                  np.asarray(Image.open(tmp_path / "top.png")))


def test_animate_follows_the_chosen_animated_camera(tmp_path, capsys):
    """--camera Top of a file whose Top node slides: the frames differ (it moved), and its
    first frame is render --camera Top's."""
    path = str(multi_camera_gltf(tmp_path, animated=True))
    code, _, err = run(capsys, "animate", path, *SMALL, "--camera", "Top", "--frames", "2",
                       "--fps", "1", "-o", str(tmp_path / "f_%02d.npy"))
    assert code == 0, err
    first, second = (np.load(tmp_path / f"f_{i:02d}.npy") for i in range(2))
    assert not np.array_equal(first, second)
    code, _, err = run(capsys, "render", path, *SMALL, "--camera", "Top", "-o",
                       str(tmp_path / "still.npy"))
    assert code == 0, err
    np.testing.assert_allclose(first, np.load(tmp_path / "still.npy"), atol=1e-6)


def test_render_sequence_takes_a_camera_name_and_follows_its_node(tmp_path):
    """render_sequence(camera="Top") is the CLI's animate --camera Top, frame for frame."""
    from wgpu_il import Renderer
    from wgpu_il.output.animate import render_sequence

    path = multi_camera_gltf(tmp_path, animated=True)
    r = Renderer(32, 24, rsm_size=64, il="off")
    render_sequence(load_scene(path), str(tmp_path / "py_%02d.npy"), r, frames=2, fps=1.0,
                    camera="Top", linear=True, progress=False)
    assert main(["animate", str(path), *SMALL, "--camera", "1", "--frames", "2", "--fps", "1",
                 "-o", str(tmp_path / "cli_%02d.npy")]) == 0
    for i in range(2):
        np.testing.assert_array_equal(np.load(tmp_path / f"py_{i:02d}.npy"),
                                      np.load(tmp_path / f"cli_{i:02d}.npy"))
    assert not np.array_equal(np.load(tmp_path / "py_00.npy"), np.load(tmp_path / "py_01.npy"))
    with pytest.raises(SettingsError, match="none is named 'Topp'"):
        render_sequence(load_scene(path), str(tmp_path / "x_%02d.npy"), r, frames=1,
                        camera="Topp", progress=False)


def test_render_and_render_sequence_say_the_same_of_a_wrong_camera(tmp_path, capsys):
    """render_sequence read camera= with its own copy of render()'s code: a wrong type was
    another error, in other words ("camera= must be a wgpu_il.Camera or ..."). Both read it
    with scenes/cameras.camera_argument now: one message each, the same for both, said before
    any frame is rendered or file written."""
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError
    from wgpu_il.output.animate import render_sequence

    scene = load_scene(multi_camera_gltf(tmp_path))
    r = Renderer(16, 12, rsm_size=16, il="off")
    for wrong in ("Topp", 9, "1", "", 2.5, True, (0, 1, 3)):
        said = []
        for call in (lambda w: r.render(scene, camera=w),
                     lambda w: render_sequence(scene, str(tmp_path / "s_%02d.npy"), r, frames=1,
                                               camera=w, progress=False)):
            with pytest.raises((SettingsError, SceneError)) as e:
                call(wrong)
            said.append((type(e.value), str(e.value)))
        assert said[0] == said[1] and "\n" not in said[0][1], (wrong, said)
        assert said[0][1].startswith(f"camera={wrong!r}" if isinstance(wrong, (str, int))
                                     and not isinstance(wrong, bool) else "camera= "), said
    assert said[0] == (SceneError, "camera= must be a wgpu_il.Camera (Camera.look_at(eye, "
                                   "target)) or a scene camera's name or index, got tuple")
    assert list(tmp_path.iterdir()) == [tmp_path / "multi.glb"]
    # and the commands: render and animate --camera Topp, the same line
    lines = {run(capsys, command, str(tmp_path / "multi.glb"), *SMALL, "--camera", "Topp", "-o",
                 str(tmp_path / out))[1:] for command, out in (("render", "x.npy"),
                                                               ("animate", "x_%02d.npy"))}
    assert len(lines) == 1 and next(iter(lines))[1].count("\n") == 1, lines
    assert "did you mean 'Top'?" in next(iter(lines))[1]


def test_the_reference_commands_take_a_scene_camera_too(tmp_path, capsys):
    """reference and compare-reference read --camera as render does: an unknown name is the
    same one line, before any tracing or reference file is needed."""
    path = str(multi_camera_gltf(tmp_path))
    for argv in (["reference", path, "-o", str(tmp_path)], ["compare-reference", path]):
        code, _, err = run(capsys, *argv, "--camera", "Topp")
        assert code == 1 and err.count("\n") == 1, err
        assert "none is named 'Topp': 0 'Front', 1 'Top'" in err and "did you mean 'Top'?" in err
    for command in ("reference", "compare-reference"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        help_text = capsys.readouterr().out
        assert "NAME|INDEX" in help_text and "name:NAME" in " ".join(help_text.split())


def test_cameras_all_is_held_to_the_job_limit_once_expanded(tmp_path, monkeypatch):
    """"all" counts as one camera before the scenes are loaded; expanded, the limit holds."""
    from wgpu_il.batch import spec as spec_module

    path = multi_camera_gltf(tmp_path)
    monkeypatch.setattr(spec_module, "MAX_JOBS", 3)
    parsed = parse_spec({"scenes": [path.name], "cameras": ["all"], "outputs": ["image"]},
                        tmp_path)  # 1 job as counted before loading: accepted
    with pytest.raises(SpecError, match="4 camera\\(s\\) the spec expands past 3 jobs"):
        expand_jobs(parsed)


def test_an_empty_camera_name_picks_no_camera():
    """A camera without a name has name "": camera="" (or --camera name:) picked the first
    such camera, as if it were its name."""
    from wgpu_il.core.arguments import frame_camera
    from wgpu_il.scene import Scene
    from wgpu_il.scenes.cameras import SceneCamera, find_camera

    scene = Scene(name="code", cameras=[Camera.look_at((0, 1, 3), (0, 0, 0), name="Front"),
                                        Camera.look_at((0, 3, 0.1), (0, 0, 0))])
    with pytest.raises(SettingsError, match=r"camera='': a camera's name is not empty: give "
                                            r"one of 0 'Front', 1 \(no name\), or its index"):
        frame_camera(scene, "")
    with pytest.raises(SettingsError, match=r"^--camera name:: a camera's name is not empty"):
        find_camera(scene, SceneCamera(""))
    assert frame_camera(scene, 1) is scene.cameras[1]


def test_a_camera_name_is_a_str():
    """export-scene writes it as the glTF name, which is a string (a number there is invalid
    glTF, and --camera NAME, a text, never found it)."""
    from wgpu_il.errors import SceneError

    with pytest.raises(SceneError, match="camera name must be a str, got int"):
        Camera(name=3)


def test_an_index_that_is_also_another_cameras_name_is_said(tmp_path, capsys):
    """--camera 2 is the index 2 (the rule); a scene whose camera 1 is named "2" is told how to
    pick that one, as the E:T form is, rather than silently rendering another camera."""
    from argparse import Namespace

    from wgpu_il.cli.common import load_scene_with_camera
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene(multi_camera_gltf(tmp_path))
    scene.cameras[1].name = "2"  # Front, "2", Lens, ...
    path = str(export_gltf(scene, tmp_path / "digits.glb"))
    for reorder in (True, False):
        loaded = load_scene_with_camera(Namespace(scene=path, camera="2"), [], reorder=reorder)
        err = capsys.readouterr().err
        assert err == ("wgpu-il: warning: --camera 2 is read as the index of camera 'Lens' (2); "
                       "the scene's camera named '2' is --camera name:2\n"), err
        assert (loaded.camera.name if reorder else loaded[1]) == ("Lens" if reorder else 2)
    # the camera named "2" by name, and an index whose camera is itself so named: nothing said
    assert load_scene_with_camera(Namespace(scene=path, camera="name:2"), []).camera.name == "2"
    scene.cameras[2].name = "2"
    scene.cameras[1].name = "Top"
    path = str(export_gltf(scene, tmp_path / "same.glb"))
    assert load_scene_with_camera(Namespace(scene=path, camera="2"), []).camera.name == "2"
    assert capsys.readouterr().err == ""


def test_batch_camera_entries_are_listed_and_a_slip_of_scene_or_all_is_named(tmp_path):
    """A text entry is a camera's name now (before, anything but "scene" was refused as one):
    "Scene" and "al" say which keyword was meant, and the messages listing the entries name
    the new ones."""
    path = multi_camera_gltf(tmp_path)
    spec = {"scenes": [path.name], "outputs": ["image"]}
    for slip, meant in (("Scene", "scene"), ("al", "all"), ("scnee", "scene")):
        with pytest.raises(SpecError, match=f"none is named '{slip}': .*; did you mean "
                                            f"\"{meant}\""):
            expand_jobs(parse_spec({**spec, "cameras": [slip]}, tmp_path))
    with pytest.raises(SpecError, match=r"none is named 'Scene': [^;]*$"):  # a name on purpose
        expand_jobs(parse_spec({**spec, "cameras": [{"scene": "Scene"}]}, tmp_path))
    with pytest.raises(SpecError, match=r"did you mean 'Top'\?$"):  # a near camera: its hint
        expand_jobs(parse_spec({**spec, "cameras": ["Topp"]}, tmp_path))
    with pytest.raises(SpecError, match=r"^cameras\[0\] must be a mapping, \"scene\", \"all\", "
                                        r"or a scene camera's name or index, got 1.5$"):
        parse_spec({**spec, "cameras": [1.5]}, tmp_path)
    with pytest.raises(SpecError, match=r"\(explicit, sampler, \"scene\", \"all\", or a scene "
                                        r"camera's name or index\), got \[\]$"):
        parse_spec({**spec, "cameras": []}, tmp_path)
    with pytest.raises(SpecError, match=r"^lights\[0\] must be a mapping or \"scene\", got 1.5"):
        parse_spec({**spec, "lights": [1.5]}, tmp_path)  # the lights' as they were


def test_a_negative_index_on_the_command_line_names_the_indices(tmp_path, capsys):
    """--camera -1 (Python's "the last") is a name by the rule: the line says what an index
    is, rather than only that no camera is named '-1'."""
    code, _, err = run(capsys, "render", str(multi_camera_gltf(tmp_path)), *SMALL, "-o",
                       str(tmp_path / "x.png"), "--camera", "-1")
    assert code == 1 and err == (
        "wgpu-il: error: --camera -1: scene 'multi.glb' has 4 cameras and none is named '-1': "
        "0 'Front', 1 'Top', 2 'Lens', 3 '1,2,3:0,0,0'; an index is 0 to 3 (0: the first)\n"), err
    assert not (tmp_path / "x.png").exists()


def test_many_cameras_of_one_name_are_named_in_linear_time(tmp_path, monkeypatch):
    """Cameras are named by their nodes, made unique: n nodes named "C" each searched C_2,
    C_3, ... from 2 (n² lookups: a 1 MB file of 40,000 such nodes took minutes to load). The
    names are those of that search, a name already taken ("C_3") skipped."""
    from wgpu_il.scenes import files, gltf

    lookups = []

    class Counting(files.NameSet):
        def __contains__(self, name):
            lookups.append(name)
            return super().__contains__(name)

    monkeypatch.setattr(gltf, "NameSet", Counting)
    n = 3000
    b = GltfBuilder()
    b.mesh()
    b.add("cameras", {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}})
    b.add("nodes", {"mesh": 0})
    b.add("nodes", {"camera": 0, "name": "C_3"})
    for _ in range(n):
        b.add("nodes", {"camera": 0, "name": "C"})
    b.doc["scenes"] = [{"nodes": list(range(n + 2))}]
    b.doc["extensionsUsed"] = []
    scene = load_scene(b.write(tmp_path, "many"), light=None, lights=[])
    assert [c.name for c in scene.cameras] == (
        ["C_3", "C", "C_2"] + [f"C_{k}" for k in range(4, n + 2)])
    assert len(lookups) < 4 * n, len(lookups)
