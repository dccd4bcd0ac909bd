"""The subcommands' option handling (animate, bench, compare-shadows, render, view): each bad
or contradictory option is one line naming the fix and exit status 1, found before any frame
is rendered where it can be; no traceback, no "internal error"."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.cli import main
from wgpu_il.errors import SettingsError, WgpuIlError

TINY = ["--width", "16", "--height", "16", "--rsm-size", "16", "--kernel", "3"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv", [
    ["render", "cornell", "-o", "{ro}/x.png", *TINY],
    ["animate", "cornell", "--frames", "2", "-o", "{ro}/a.gif", *TINY],
    ["bench", "cornell", "--sizes", "8x8", "--frames", "1", "--warmup", "0", "--pipelined", "0",
     "--out", "{ro}/b.json"],
    ["compare-shadows", "cornell", "--size", "8x8", "--structures", "grid", "--frames", "1",
     "--warmup", "0", "--repeat", "1", "--out", "{ro}/c.json"],
    ["reference", "cornell", "-o", "{ro}", "--spp", "2", "--size", "8x8", "-q"],
])
def test_an_output_folder_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys,
                                                                           monkeypatch, argv):
    """A read-only output folder was found only when the result was written: after the
    render, the animation's frames, the benchmark's or compare-shadows' measurements or the
    path tracer's minutes, all lost ("cannot write ...: permission denied" at the end)."""
    from wgpu_il import renderer
    from wgpu_il.fidelity import reference
    from wgpu_il.output import files

    ro = tmp_path / "ro"
    ro.mkdir()
    real = files.make_temporary

    def read_only(path, *args, **kwargs):
        if Path(path).parent == ro:
            raise files.OutputError(f"cannot write {path}: permission denied")
        return real(path, *args, **kwargs)

    def no_work(*args, **kwargs):
        raise AssertionError("the work began before the output folder was checked")

    monkeypatch.setattr(files, "make_temporary", read_only)
    monkeypatch.setattr(renderer.Renderer, "__init__", no_work)
    monkeypatch.setattr(reference, "render_reference", no_work)
    code, out, err = run(capsys, *(a.replace("{ro}", str(ro)) for a in argv))
    assert code == 1 and f"cannot write {ro}" in err and "permission denied" in err, err
    assert len(err.strip().splitlines()) == 1 and list(ro.iterdir()) == []


@pytest.mark.parametrize("scene, lights, named", [
    ("cornell", ["--light", "point:0,1.5,0:5"], "'point' is a point light"),
    ("cornell", ["--light", "point:0,1.5,0:5", "--light", "spot:0,1.9,0:0,0,0:10"], "point light"),
    ("cornell_lamp", [], "has no light"),
])
def test_animate_light_sweep_needs_a_first_light_with_a_direction(tmp_path, capsys, scene,
                                                                  lights, named):
    """--light-sweep swings the first light's direction: with a point light first it was an
    internal error (AttributeError: 'PointLight' object has no attribute 'direction'), with a
    scene lit by its emitters alone the same for None, after the renderer was made."""
    code, _, err = run(capsys, "animate", scene, "-o", str(tmp_path / "f" / "%04d.png"),
                       "--frames", "2", "--light-sweep", *lights, *TINY)
    assert code == 1 and "internal error" not in err, err
    assert named in err and "--light spot:" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "f").exists()


@pytest.mark.parametrize("options, message", [
    (["--frames", "0"], "--frames must be at least 1, got 0"),
    (["--repeat", "0"], "--repeat must be at least 1, got 0"),
    (["--warmup", "-1"], "--warmup must be at least 0, got -1"),
    (["--markdown", "{tmp}"], "is a directory"),
    (["--markdown", "{tmp}/c.json"], "is the results file"),
    (["--structures", ","], "--structures: none given"),
    (["--scene-set", "occluder:rsm_size=32"], "'occluder' is not one of the scenes compared"),
    # --set kernel=5 replaced --kernel 3 without a word: --set is for the other settings
    (["--set", "kernel=5"], "--set kernel: use its own option, --kernel (or --scene-set "
                            "SCENE:kernel=VALUE for one scene)"),
    (["--set", "il=full"], "--set il: use its own option, --il"),
    # an internal KeyError: 'blocked' after the baseline's frames; grid measured twice
    (["--il", "off"], "cornell: il='off' has no indirect light, so no indirect shadows to "
                      "compare: give --il hybrid, kernel, naive4 or full"),
    (["--scene-set", "cornell:il=off"], "cornell: il='off' has no indirect light"),
    (["--structures", "grid,bvh,grid"], "--structures: grid named twice; name each once"),
    # every structure "failed" with it, and a table of none was written, exit status 0
    (["--set", "shadow_blockers=flor"], "cornell: shadow_blockers ['flor'] are not meshes of "
                                        "scene 'cornell'; its meshes: ['floor', "),
])
def test_compare_shadows_refuses_bad_counts_and_outputs_before_measuring(tmp_path, capsys,
                                                                         options, message):
    """--frames 0 was an internal error (AttributeError: 'NoneType' object has no attribute
    'stats') after the first scene was set up; --repeat 0 wrote tables with empty wall-clock
    columns; --warmup -1 ran as 0; --markdown naming a directory failed only after every scene
    was measured, and --markdown naming the --out file overwrote the results with the table;
    --structures naming none (",") measured the baseline and wrote an empty table; a
    --scene-set for a scene not compared was dropped without a word."""
    options = [o.replace("{tmp}", str(tmp_path)) for o in options]
    code, out, err = run(capsys, "compare-shadows", "cornell", "--size", "16x16", "--structures",
                         "grid", "--rsm-size", "16", "--kernel", "3", "--frames", "1",
                         "--warmup", "0", "--repeat", "1", "--out", str(tmp_path / "c.json"),
                         *options)
    assert code == 1 and message in err and "internal error" not in err, err
    assert out == "" and not (tmp_path / "c.json").exists()


def test_an_interrupted_compare_shadows_rerun_leaves_its_files_as_they_were(tmp_path, capsys,
                                                                          monkeypatch):
    """Each scene's results went onto --out and the table: Ctrl-C in a rerun left the first
    scene's in place of every scene's. They are kept beside them until the run is done."""
    import json

    from wgpu_il.bench.provenance import write_json
    from wgpu_il.cli import compare_shadows

    out, table = tmp_path / "c.json", tmp_path / "c.md"
    out.write_text('{"the": "previous results"}')
    table.write_text("the previous table\n")
    doc = {"scenes": [{"scene": "cornell"}], "device": {"adapter": "Sample GPU"}}

    def measured(*args, stop):
        write_json(doc, args[-3])  # the first scene's results and table, as run_compare
        args[-2].write_text("one scene\n")
        if stop:
            raise KeyboardInterrupt
        return doc

    argv = ["compare-shadows", "cornell", "--structures", "grid", "--out", str(out)]
    monkeypatch.setattr(compare_shadows, "run_compare", lambda *a: measured(*a, stop=True))
    code, _, err = run(capsys, *argv)
    partial, partial_table = tmp_path / "c.partial.json", tmp_path / "c.partial.md"
    assert code == 130 and out.read_text() == '{"the": "previous results"}'
    assert table.read_text() == "the previous table\n"
    assert (f"the scenes measured so far are in {partial} and {partial_table} ({out} and "
            f"{table} untouched)") in err
    monkeypatch.setattr(compare_shadows, "markdown_table", lambda doc: ["a table"])
    monkeypatch.setattr(compare_shadows, "run_compare", lambda *a: measured(*a, stop=False))
    assert run(capsys, *argv)[0] == 0
    assert json.loads(out.read_text()) == doc and table.read_text() == "one scene\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "c.json", "c.md", "c.partial.json", "c.partial.md"]  # the first run's, as it said


def test_bench_repeated_set_sweeps_every_value():
    """`--set pcf_radius=0 --set pcf_radius=2` benchmarked pcf_radius 2 only (the second
    replaced the first) while the results file's "command" listed both."""
    from wgpu_il.bench.options import BenchOptions, parse_set

    assert parse_set(["pcf_radius=0", "pcf_radius=2", "pcf_radius=2,3"]) == {"pcf_radius": [0, 2, 3]}
    assert parse_set(["pcf_radius=1", "shadow_map_size=none,64"]) == {
        "pcf_radius": [1], "shadow_map_size": [None, 64]}
    options = BenchOptions(sizes=[(16, 16)], kernels=[3], rsm_sizes=[16],
                           extra=parse_set(["pcf_radius=0", "pcf_radius=2"]))
    assert [kw["pcf_radius"] for _, kw in options.configurations()] == [0, 2]


@pytest.mark.parametrize("seed", ["-1", "5000"])
def test_reference_seed_out_of_the_samplers_range(tmp_path, capsys, seed):
    """The path tracer seeds wavefront k with seed·SEED_STRIDE + 1 + k, a 32-bit integer: --seed -1
    or 5000 was an internal error (TypeError: seed(): incompatible function arguments) once
    Mitsuba had loaded the scene. Now refused first, naming the range."""
    from wgpu_il.cli.reference import MAX_SEED
    from wgpu_il.fidelity.reference import SEED_STRIDE

    assert (MAX_SEED + 1) * SEED_STRIDE < 2**32  # room for SEED_STRIDE - 1 wavefronts
    code, out, err = run(capsys, "reference", "cornell", "--seed", seed, "--size", "8x8",
                         "--spp", "2", "-o", str(tmp_path), "-q")
    assert code == 1 and f"--seed must be in 0..{MAX_SEED}" in err and "internal" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_reference_spp_beyond_the_seeds_is_refused_first(tmp_path, capsys):
    """`--spp 1000000000000` was taken (an ETA of centuries, its wavefronts' seeds running into
    the next seed's): refused before Mitsuba loads, naming the most spp that fit."""
    from wgpu_il.fidelity.reference import SEED_STRIDE, wavefront_count, wavefront_spp

    code, out, err = run(capsys, "reference", "cornell", "--size", "8x8",
                         "--spp", "1000000000000", "-o", str(tmp_path), "-q")
    assert code == 1 and "wavefronts, more than the 1,000,002" in err, err
    assert len(err.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []
    most = int(err.rsplit("at most ", 1)[1].split()[0].replace(",", ""))
    chunk = wavefront_spp(most, 64)
    assert wavefront_count(most, 64) < SEED_STRIDE  # the figure named fits, and is the last
    with pytest.raises(WgpuIlError, match="wavefronts, more than"):
        wavefront_count(most + 2 * chunk, 64)  # one pair of wavefronts more does not
    assert wavefront_count(64, 8 * 8, lights=3) == 3 * 2 * -(-64 // (2 * wavefront_spp(64, 64)))


def test_reference_without_mitsuba_names_the_extra(tmp_path, capsys, monkeypatch):
    """Without the [reference] extra, `wgpu-il reference` was "internal error:
    ModuleNotFoundError: No module named 'drjit' ... please report it": render_reference
    imported drjit before import_mitsuba, whose message names the install."""
    monkeypatch.setitem(sys.modules, "drjit", None)  # `import drjit` raises ModuleNotFoundError
    monkeypatch.setitem(sys.modules, "mitsuba", None)
    code, out, err = run(capsys, "reference", "cornell", "--size", "8x8", "--spp", "2",
                         "-o", str(tmp_path), "-q")
    assert code == 1 and "pip install 'wgpu_il[reference]'" in err, err
    assert "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("variant, llvm, says, not_said", [
    ("bogus", True, "bogus: not built into this Mitsuba", "libLLVM"),
    ("scalar_rgb", True, "scalar_rgb: a scalar variant cannot", "libLLVM"),
    (None, False, "llvm_ad_rgb: no libLLVM ≥ 16 found", "give the variant"),
])
def test_an_unusable_mitsuba_variant_names_its_own_fix(monkeypatch, variant, llvm, says,
                                                       not_said):
    """Every unusable variant ended in "llvm_ad_rgb needs libLLVM ≥ 16 (Debian 12: apt-get
    install libllvm19)": `--variant bogus` too, on a machine where llvm_ad_rgb worked."""
    import types

    from wgpu_il.fidelity import mitsuba_scene

    fake = types.SimpleNamespace(variants=lambda: ["scalar_rgb", "llvm_ad_rgb"])
    monkeypatch.setitem(sys.modules, "mitsuba", fake)
    monkeypatch.setitem(sys.modules, "drjit", types.SimpleNamespace())
    monkeypatch.setattr(mitsuba_scene, "_choose_libllvm", lambda: llvm)
    with pytest.raises(mitsuba_scene.ReferenceUnavailable) as e:
        mitsuba_scene.import_mitsuba(variant)
    text = str(e.value)
    assert says in text and not_said not in text, text
    assert ("give the variant llvm_ad_rgb or cuda_ad_rgb (--variant)" in text) == bool(variant)
    assert ("apt-get install libllvm19" in text) == (not llvm)


def test_render_into_a_missing_folder_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    """-o into a folder that does not exist failed only when the finished frame was written:
    the whole render (minutes for a large scene on lavapipe) was lost first."""
    from wgpu_il import renderer

    def no_renderer(*args, **kwargs):
        raise AssertionError("a Renderer was made before the output folder was checked")

    monkeypatch.setattr(renderer, "Renderer", no_renderer)
    target = tmp_path / "missing" / "out.png"
    code, out, err = run(capsys, "render", "cornell", "-o", str(target), *TINY)
    assert code == 1 and "does not exist" in err and "mkdir -p" in err, err
    assert out == "" and not target.parent.exists()


@pytest.mark.parametrize("scene, options, message", [
    ("cornell4", ["--lights", "5"], "scene 'cornell4' has 4 lights; ask for at most 4"),
    ("cornell", ["--light", "point:0,1,0:1", "--light", "point:0,1.5,0:1", "--lights", "4"],
     "3 lights to choose from (the 2 --light ones, then the scene's 1); ask for at most 3"),
    ("cornell_lamp", ["--lights", "2"], "has no light (its emitters light it)"),
    # --lights first was accepted (rc 0) where --lights 1 was refused
    ("cornell_lamp", ["--lights", "first"], "--lights first: scene 'cornell_lamp' has no light "
                                            "(its emitters light it)"),
])
def test_lights_count_beyond_the_scenes_lights(tmp_path, capsys, scene, options, message):
    """--lights N asks for the first N lights: with fewer in the scene it rendered those,
    saying nothing, as if N had been honoured."""
    code, out, err = run(capsys, "render", scene, "-o", str(tmp_path / "x.png"), *options, *TINY)
    assert code == 1 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("options, message", [
    (["--light", ""], "is not of the form spot:"),
    (["--camera", ""], "is not of the form EX,EY,EZ"),
    (["--screenshot"], "give --frames"),
    (["--width", "0"], "image size must be at least 1×1"),
    (["--kernel", "4"], "kernel size K must be odd"),
    (["--exposure", "nan"], "--exposure must be a finite number"),
])
def test_view_reads_its_options_as_render_does(capsys, monkeypatch, options, message):
    """`wgpu-il view --light ''` (or --camera '') left the empty spec out, where `render` says
    it is malformed; --screenshot without --frames was ignored: no screenshot, nothing said;
    a bad setting (--width 0, --kernel 4) was found only once the window had opened. (All
    checked before the window opens: no display is needed.)"""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, out, err = run(capsys, "view", "cornell", *options)
    assert code == 1 and message in err and "no display" not in err, err


def test_bench_takes_a_scene_its_emitters_light(tmp_path, capsys, monkeypatch):
    """`bench cornell_lamp` was refused, "needs a camera and a light", though the lamp scene has
    a camera and its emitters light it (render, animate and compare-shadows take it); a scene
    without a camera is still refused, naming --camera's form."""
    from wgpu_il.bench import run as bench_run
    from wgpu_il.errors import WgpuIlError

    measured = []

    def fake_measure(scene, spec, kw, *args, **kwargs):
        measured.append(scene.name)
        raise WgpuIlError("not measured here")

    monkeypatch.setattr(bench_run, "measure", fake_measure)
    code, out, err = run(capsys, "bench", "cornell_lamp", "--sizes", "16x16", "--rsm-size", "16",
                         "--kernel", "3", "--frames", "1", "--warmup", "0", "--pipelined", "0",
                         "--out", str(tmp_path / "b.json"))
    assert measured == ["cornell_lamp"], err
    assert code == 1 and "1 of 1 configurations failed" in err and "needs a camera" not in err


def test_a_frame_pattern_may_number_folders(tmp_path):
    """`-o shots/%02d/beauty.png`: only frame 0's folder was made, so frame 1 failed ("folder
    shots/01 does not exist") after two frames had been rendered. Every frame's folder is made
    as needed, and an abort still removes the folders it made."""
    import numpy as np

    from wgpu_il.output.writers import FrameSequence

    class Frame:
        image = np.full((4, 6, 3), 200, np.uint8)
        color = np.ones((4, 6, 3), np.float32)

    frames = FrameSequence(str(tmp_path / "shots" / "%02d" / "beauty.png"), linear=False)
    frames.open((6, 4))
    for _ in range(3):
        frames.write(Frame())
    assert frames.close() == f"3 frames {tmp_path}/shots/%02d/beauty.png"
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*.png")) == [
        "shots/00/beauty.png", "shots/01/beauty.png", "shots/02/beauty.png"]
    aborted = FrameSequence(str(tmp_path / "other" / "%02d" / "x.png"), linear=False)
    aborted.open((6, 4))
    aborted.write(Frame())
    aborted.write(Frame())
    aborted.abort()
    assert not (tmp_path / "other").exists()


def test_bench_report_with_out_is_refused(tmp_path, capsys):
    """`bench --report a.json --out b.json` wrote the report and never b.json, saying nothing
    about the --out it ignored."""
    code, out, err = run(capsys, "bench", "--report", str(tmp_path / "a.json"),
                         "--out", str(tmp_path / "b.json"))
    assert code == 1 and "leave out --out" in err and "--report-dir" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["render", "view", "animate", "export-scene", "reference",
                                     "compare-reference", "bench"])
def test_scene_help_names_every_built_in_scene(capsys, command):
    """The SCENE help of render, export-scene and reference said "a built-in scene: cornell,
    occluder", two of the five (cornell4, cornell_lamp and atrium were missing); bench's
    (which compare-shadows refers to) still named three, without cornell4 and cornell_lamp."""
    from wgpu_il.scenes.builtins import BUILTIN_SCENES

    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in BUILTIN_SCENES:
        assert name in text, (command, name)
    assert "atrium:N" in text


def test_reference_takes_every_light_option():
    """`reference --light A --light B` traced B alone: its --light was a plain option, so the
    second replaced the first without a word, where render and compare-reference render both."""
    from wgpu_il.cli.common import load_scene_from_args
    from wgpu_il.cli.parser import build_parser

    lights = ["--light", "point:0,1,0:1", "--light", "spot:0,1.9,0:0,0,0:10"]
    for command in ("reference", "compare-reference", "render"):
        args = build_parser().parse_args([command, "cornell", *lights])
        scene = load_scene_from_args(args)
        assert [type(light).__name__ for light in scene.lights] == ["PointLight", "SpotLight"], command
        args = build_parser().parse_args([command, "cornell", *lights, "--lights", "first"])
        with pytest.warns(UserWarning, match="rendering 1 of"):
            assert len(load_scene_from_args(args).lights) == 1


def test_lights_picks_from_the_given_lights_then_the_scenes(capsys):
    """`--light` said it "overrides the scene's lights", but with `--lights all|N` the scene's
    came back after the given ones, and `--light A --light B --lights 1` warned "rendering 1
    of the scene's 3 lights" for a scene of one. The help, README and warning now say what
    --lights counts: the --light ones, then the scene's."""
    from wgpu_il.cli.common import load_scene_from_args
    from wgpu_il.cli.parser import build_parser

    spot, spot2 = "spot:0,0.5,0:0,0,0:1:60", "spot:0,0.4,0:0,0,0:2:50"
    parse = build_parser().parse_args
    scene = load_scene_from_args(parse(["render", "cornell", "--light", spot]))
    assert len(scene.lights) == 1  # --light alone replaces the scene's lights
    scene = load_scene_from_args(parse(["render", "cornell", "--light", spot, "--lights", "2"]))
    assert [light.name for light in scene.lights][1:] == ["ceiling_spot"]
    with pytest.warns(UserWarning, match=r"rendering 1 of 3 lights \(the 2 --light ones, then "
                                         r"the scene's 1\) \(--lights 1\)"):
        load_scene_from_args(parse(["render", "cornell", "--light", spot, "--light", spot2,
                                    "--lights", "1"]))
    with pytest.raises(SettingsError, match=r"--lights 3: 2 lights to choose from \(the --light "
                                            r"one, then the scene's 1\)"):
        load_scene_from_args(parse(["render", "cornell", "--light", spot, "--lights", "3"]))
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "replaces the scene's lights, unless --lights is given too" in text
    assert "of the --light ones followed by the scene's" in text
    assert "overrides the scene's lights" not in text


def test_buffer_without_output_has_its_own_name_and_size(tmp_path, capsys, monkeypatch):
    """`render cornell --buffer rsm.flux` with no -o wrote cornell.png, the final image's
    default name (replacing one rendered before), and said "32×24", the frame's size, for a
    256×256 RSM."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cornell.png").write_bytes(b"the final image")
    code, out, err = run(capsys, "render", "cornell", "--buffer", "rsm.flux", "--width", "16",
                         "--height", "12", "--rsm-size", "32", "--kernel", "3")
    assert code == 0, err
    assert (tmp_path / "cornell.png").read_bytes() == b"the final image"
    assert (tmp_path / "cornell.rsm.flux.png").is_file()
    # a .png of it is a picture, not its values, and the line says so
    assert ("wrote cornell.rsm.flux.png (buffer rsm.flux, 32×32, 4 channels, as a picture "
            "(.exr or .npy keep its values); frame 16×12,") in out + err


@pytest.mark.parametrize("argv", [
    ["render", "cornell", "-o", ""], ["animate", "cornell", "-o", ""],
    ["reference", "cornell", "-o", ""], ["export-scene", "cornell", ""],
    ["batch", "spec.json", "--out", ""], ["bench", "cornell", "--out", ""],
    ["compare-shadows", "cornell", "--markdown", ""],
])
def test_an_empty_output_path_is_a_usage_error(tmp_path, capsys, monkeypatch, argv):
    """`-o ""` (an unset shell variable, typically) wrote SCENE.png into the current folder
    (`render`), replacing a file of that name; `reference -o ""` wrote into the current
    folder. Now one usage line and exit status 1, with nothing written."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_status:  # argparse's usage error (OneLineParser)
        main(argv)
    err = capsys.readouterr().err
    assert exit_status.value.code == 1 and "an empty path" in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, blocker", [
    (["batch", "examples/batch_cornell.json", "--no-progress", "--out", "{tmp}/afile/sub"],
     "{tmp}/afile"),
    (["batch", "examples/batch_cornell.json", "--no-progress", "--out", "/dev/null/x"],
     "/dev/null"),
    (["bench", "cornell", "--sizes", "16x12", "--frames", "1", "--warmup", "0", "--pipelined",
      "0", "--out", "{tmp}/afile/x.json"], "{tmp}/afile"),
])
def test_an_output_folder_under_a_file_is_one_line(tmp_path, capsys, argv, blocker):
    """`batch --out afile/sub` (afile a regular file) was "internal error: NotADirectoryError",
    `bench --out afile/x.json` "internal error: FileExistsError", after the benchmark had run;
    render, export-scene and animate said it in one line."""
    from pathlib import Path

    (tmp_path / "afile").write_text("a file")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    root = Path(__file__).resolve().parent.parent
    argv = [str(root / a) if a.startswith("examples/") else a for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 1 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert f"{blocker.replace('{tmp}', str(tmp_path))} is not a folder" in err, err
    assert (tmp_path / "afile").read_text() == "a file"


def test_values_starting_with_a_minus_and_a_digit_are_values():
    """argparse reads only -5 and -.5 as negative numbers: `--exposure -1e3` was "argument
    --exposure: expected one argument", and so was a camera at negative x (`--camera
    -1,1,3:0,0,0`)."""
    from wgpu_il.cli.parser import build_parser

    args = build_parser().parse_args(["render", "cornell", "--exposure", "-1e3", "--camera",
                                      "-1,1,3:0,0,0:45", "--pcf", "-1"])
    assert args.exposure == -1000.0 and args.camera == "-1,1,3:0,0,0:45" and args.pcf_radius == -1
    args = build_parser().parse_args(["animate", "cornell", "-o", "x.gif", "--start", "-2.5e-1"])
    assert args.start == -0.25


def test_compare_reference_names_a_missing_json_and_has_no_none_defaults(tmp_path, capsys):
    """`compare-reference --reference bad.npz`, the .npz there but no .json beside it, said
    "no reference 'bad.npz'"; its --help showed "--width WIDTH ... (default None)"."""
    import shutil
    from importlib import resources

    npz = tmp_path / "bad.npz"
    with resources.as_file(resources.files("wgpu_il.fidelity") / "references" / "cornell.npz") as f:
        shutil.copy(f, npz)
    code, out, err = run(capsys, "compare-reference", "cornell", "--reference", str(npz))
    assert code == 1 and f"reference {npz} has no bad.json beside it" in err, err
    assert len(err.strip().splitlines()) == 1
    with pytest.raises(SystemExit):
        main(["compare-reference", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "None" not in text and "--width WIDTH image width in pixels: the reference's" in text


def test_compare_reference_finds_a_reference_by_its_json_or_stem_and_refuses_an_empty_one(
        tmp_path, capsys):
    """`--reference ref/cornell.json` (or ref/cornell) was read as the folder ref/cornell.json/
    ("no reference ... cornell.json/cornell.json.npz"); a reference whose every pixel is an
    edge (`reference --size 3x3`) compared as "indirect rel. RMSE 0.0000 ... over 0 pixels",
    exit status 0: a perfect score of nothing."""
    import shutil
    from importlib import resources

    from wgpu_il.fidelity.reference import load_reference

    for suffix in (".npz", ".json"):
        with resources.as_file(resources.files("wgpu_il.fidelity") / "references"
                               / f"cornell{suffix}") as f:
            shutil.copy(f, tmp_path / f"ref{suffix}")
    size = load_reference(tmp_path / "ref.npz").size
    assert load_reference(tmp_path / "ref.json").size == load_reference(tmp_path / "ref").size == size
    with np.load(tmp_path / "ref.npz") as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(tmp_path / "ref.npz", **{**arrays, "valid": np.zeros_like(arrays["valid"])})
    code, out, err = run(capsys, "compare-reference", "cornell", "--reference",
                         str(tmp_path / "ref.json"))
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert f"({size[0]}×{size[1]}) has no pixel to compare" in err and "--size 64x64" in err, err


@pytest.mark.parametrize("options, message", [
    # --limit -1 rendered all jobs but the last (pending[:-1]) and exited 0
    (["--limit", "-1"], "--limit must be an integer of at least 1, got -1 (leave it out for every "
                        "pending job)"),
    (["--limit", "0"], "--limit must be an integer of at least 1, got 0 (leave it out for every "
                       "pending job)"),
    (["--workers", "0"], "--workers must be an integer of at least 1, got 0"),
])
def test_batch_counts_below_one_are_one_line_and_nothing_is_written(tmp_path, capsys, options,
                                                                   message):
    from pathlib import Path

    spec = Path(__file__).resolve().parents[1] / "examples" / "batch_cornell.json"
    code, _, err = run(capsys, "batch", str(spec), "--out", str(tmp_path / "set"), *options,
                       "--no-progress")
    assert (code, err.strip()) == (1, f"wgpu-il: error: {message}")
    assert not (tmp_path / "set").exists()


@pytest.mark.parametrize("args, kw, message", [
    ((None, "set"), {}, "run_batch() takes the spec's path (a str or Path), got NoneType"),
    (("SPEC", None), {}, "run_batch() takes the dataset folder (a str or Path), got NoneType"),
    (("SPEC", "set"), {"workers": "2"}, "--workers must be an integer of at least 1, got '2'"),
    (("SPEC", "set"), {"job_timeout": "5"}, "--job-timeout must be a number of seconds above 0, "
                                            "got '5'"),
])
def test_run_batch_arguments_of_the_wrong_type_are_one_line(tmp_path, args, kw, message):
    """Python's TypeErrors from Path(None) and from `"2" < 1` before."""
    from pathlib import Path

    from wgpu_il.batch import run_batch
    from wgpu_il.errors import WgpuIlError

    spec = str(Path(__file__).resolve().parents[1] / "examples" / "batch_cornell.json")
    args = tuple(spec if a == "SPEC" else str(tmp_path / a) if a == "set" else a for a in args)
    with pytest.raises(WgpuIlError) as info:
        run_batch(*args, **kw)
    assert str(info.value) == message
    assert not (tmp_path / "set").exists()


@pytest.mark.parametrize("command, option, value, message", [
    ("compare-shadows", "--size", "0x0", "--size: '0x0': width and height must be at least 1"),
    ("compare-shadows", "--size", "abc", "--size: 'abc' is not WIDTHxHEIGHT (e.g. 1280x1024)"),
    ("bench", "--sizes", "0x24", "--sizes: '0x24': width and height must be at least 1"),
])
def test_a_bad_size_names_the_option_given(capsys, command, option, value, message):
    """compare-shadows --size 0x0 said '--sizes: ... is not WIDTHxHEIGHT' (bench's option, and
    a size of no pixels is a WIDTHxHEIGHT)."""
    code, _, err = run(capsys, command, "cornell", option, value)
    assert (code, err.strip()) == (1, f"wgpu-il: error: {message}")


@pytest.mark.parametrize("n", [1, 3, 4])
def test_a_small_grid_volume_is_a_volume(tmp_path, capsys, n):
    """grid.occupancy of a grid of N ≤ 4 cells a side (N×N×N) was told from an image by its
    shape: `--grid 4 --buffer grid.occupancy -o x.exr` wrote a 4×4 EXR of 4 channels (the
    README: a 3D buffer is refused for .exr), the .png was a 4×4 picture of the first slices as
    colour channels instead of the slices' mosaic, and the line said "4×4, 4 channels"."""
    from wgpu_il.output.views import occupancy_mosaic, picture

    counts = np.arange(n ** 3, dtype=np.uint32).reshape(n, n, n)
    np.testing.assert_array_equal(picture("grid.occupancy", counts), occupancy_mosaic(counts))
    grid = [*TINY, "--shadows", "grid", "--grid", str(n), "--buffer", "grid.occupancy"]
    code, _, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "v.exr"), *grid)
    assert code == 1 and "3D volume" in err and "v.npy" in err, err
    assert len(err.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []
    code, out, err = run(capsys, "render", "cornell", "-o", str(tmp_path / "v.png"), *grid)
    assert code == 0, err
    assert f"{n}×{n}×{n} volume, as a picture (.npy keeps its values)" in out, out
    import imageio.v3 as iio

    side = math.ceil(math.sqrt(n))  # the mosaic: one N×N tile per layer, lines between
    assert iio.imread(tmp_path / "v.png").shape[:2] == (math.ceil(n / side) * (n + 1) + 1,
                                                        side * (n + 1) + 1)


@pytest.mark.parametrize("output, kind", [("v.gif", "not an .mp4"),
                                          ("f/%04d.png", "a frame sequence")])
def test_animate_quality_is_for_an_mp4(tmp_path, capsys, output, kind):
    """--quality (libx264's compression) given for a GIF or frames was ignored without a word;
    it is refused before anything renders. An .mp4 still takes it (checked in range)."""
    code, out, err = run(capsys, "animate", "cornell", "-o", str(tmp_path / output),
                         "--frames", "2", "--quality", "5", *TINY)
    assert code == 1 and out == "" and list(tmp_path.iterdir()) == [], err
    assert err == (f"wgpu-il: error: --quality sets an .mp4's compression; {tmp_path / output} "
                   f"is {kind}, which has none: leave out --quality, or write an .mp4\n")
    code, _, err = run(capsys, "animate", "cornell", "-o", str(tmp_path / "v.mp4"),
                       "--frames", "2", "--quality", "11", *TINY)
    assert code == 1 and "--quality must be a finite number in [1, 10], got 11.0" in err, err
