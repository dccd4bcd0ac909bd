"""The benchmark harness (issue 3): `wgpu-il bench` runs on lavapipe at a tiny size and writes
every documented field; `--report` turns results into a table and plots; bad options fail
clearly."""

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.bench import memory, options, report, run
from wgpu_il.cli import bench as bench_cli
from wgpu_il.errors import SettingsError, WgpuIlError

TINY = ["--sizes", "32x24", "--kernel", "3", "--rsm-size", "32", "--frames", "2", "--warmup", "1",
        "--pipelined", "12", "--depth", "2"]
TOP_FIELDS = ("schema", "created", "command", "git", "host", "device", "options", "results")
RESULT_FIELDS = ("scene", "scene_spec", "triangles", "width", "height", "settings", "frames",
                 "warmup", "setup_ms", "passes", "frame_ms", "passes_sum_ms", "fps", "cpu_ms", "wall_ms", "wall_fps",
                 "pipelined", "real_fps", "stats", "vpl_evaluations_per_s", "segments_traced_per_s", "segments_pass",
                 "gpu_memory")
STATS_FIELDS = ("median", "p10", "p90", "min", "max", "mean", "n")


def _cli_has_bench() -> bool:
    from wgpu_il import cli

    for action in cli.build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            return "bench" in action.choices
    return False


def _local_parser():
    parser = argparse.ArgumentParser(prog="wgpu-il")
    sub = parser.add_subparsers(dest="command", required=True)
    bench_cli.add_parser(sub)
    return parser


def run_cli(argv) -> int:
    """`wgpu-il ARGV` through cli.main once bench is hooked in, else through our own parser
    with cli.main's error handling."""
    if _cli_has_bench():
        from wgpu_il import cli

        return cli.main(argv)
    import sys

    args = _local_parser().parse_args(argv)
    try:
        args.func(args)
    except WgpuIlError as e:
        print(f"wgpu-il: error: {e}", file=sys.stderr)
        return 1
    return 0


@pytest.fixture(scope="module")
def results(tmp_path_factory, gpu):
    out = tmp_path_factory.mktemp("bench") / "tiny.json"
    assert run_cli(["bench", "cornell", "atrium@10k", *TINY, "--out", str(out)]) == 0
    return out, json.loads(out.read_text())


def test_parser_registration():
    parser = _local_parser()
    args = parser.parse_args(["bench", "cornell", "atrium:2", "--kernel", "5,9"])
    assert args.func is bench_cli.run
    assert args.scenes == ["cornell", "atrium:2"] and args.kernel == "5,9"
    assert args.sizes == "640x512,1280x1024,1920x1080"
    args = parser.parse_args(["bench", "--report", "a.json", "b.json", "--report-dir", "out"])
    assert args.report == ["a.json", "b.json"] and args.report_dir == "out" and args.scenes == []


def test_json_has_every_field(results, capsys):
    path, doc = results
    for key in TOP_FIELDS:
        assert key in doc, key
    assert doc["schema"] == report.SCHEMA
    assert doc["device"]["adapter"] and doc["device"]["backend"] == "Vulkan"
    assert "driver" in doc["device"] and doc["device"]["timestamps"] is True
    assert doc["git"]["revision"] != ""
    assert doc["host"]["python"] and doc["host"]["wgpu"] == __import__("wgpu").__version__
    assert len(doc["host"]["load_average"]) == 3 and len(doc["host"]["load_average_end"]) == 3
    assert len(doc["results"]) == 2
    assert [r["scene_spec"] for r in doc["results"]] == ["cornell", "atrium@10k"]
    for r in doc["results"]:
        for key in RESULT_FIELDS:
            assert key in r, key
        assert "error" not in r
        assert (r["width"], r["height"]) == (32, 24) and r["settings"]["kernel"] == 3
        assert r["settings"]["rsm_size"] == 32 and r["settings"]["shadows"] == "off"
        assert r["frames"] == 2 and r["warmup"] == 1
        for name in ("gbuffer", "rsm", "indirect", "upsample", "composite", "tonemap"):
            assert name in r["passes"], name
        for stats in [*r["passes"].values(), r["frame_ms"], r["passes_sum_ms"], r["cpu_ms"], r["wall_ms"]]:
            assert tuple(stats) == STATS_FIELDS
            assert stats["n"] == 2 and stats["min"] <= stats["p10"] <= stats["median"] <= stats["p90"] <= stats["max"]
        assert r["fps"] == pytest.approx(1000 / r["frame_ms"]["median"])
        piped = r["pipelined"]
        assert piped["frames"] == 12 and piped["depth"] == 2 and piped["overflowed"] == 0
        assert piped["cpu_ms"]["n"] == piped["gpu_frame_ms"]["n"] == 12
        assert r["real_fps"] == piped["wall_fps"] == pytest.approx(12 / piped["wall_s"])
        assert piped["wall_over_gpu_fps"] == pytest.approx(piped["wall_fps"] / piped["gpu_fps"])
        assert r["passes_sum_ms"]["median"] > 0
        gather_ms = r["passes"]["indirect"]["median"] + r["passes"].get("far_field", {}).get("median", 0)
        assert r["vpl_evaluations_per_s"] == pytest.approx(r["stats"]["vpl_evaluations"] / (gather_ms / 1e3))
        assert r["segments_traced_per_s"] is None  # no indirect shadows: nothing traced
        mem = r["gpu_memory"]
        assert mem["peak_bytes"] == mem["textures_bytes"] + mem["buffers_bytes"]
        assert mem["textures_bytes"] >= 32 * 24 * 16 * 2  # at least two full-res rgba32float
        assert mem["buffers_bytes"] >= r["triangles"] * 12  # the index buffer at least
    assert doc["results"][1]["triangles"] > 9000  # atrium@10k → detail 1
    assert os.listdir(path.parent) == [path.name]  # atomic write: no temporary left behind
    assert "[#" not in capsys.readouterr().err  # no progress bar when stderr is not a terminal


def test_memory_count_matches_the_texture_registry(gpu):
    from wgpu_il import Renderer, load_scene
    from wgpu_il.gpu.resources import FORMATS

    r = Renderer(32, 24, rsm_size=32, kernel=3)
    scene = load_scene("cornell")
    r.render(scene, buffers=())
    mem = memory.renderer_gpu_memory(r)
    expected = sum(t.size[0] * t.size[1] * FORMATS[t.format][0] for t in r.textures.textures.values()
                   if t.format in FORMATS)
    assert mem["textures_bytes"] >= expected > 0
    gpu_scene = r._scene_cache[1]
    assert mem["buffers_bytes"] >= gpu_scene.indices.size + gpu_scene.positions.size


def test_segments_per_second_from_the_trace_pass(monkeypatch):
    """With a shadow mode that reports `segments_traced`, segments/s uses the trace pass."""
    import wgpu_il.renderer as renderer_module
    from wgpu_il.renderer import Frame
    from wgpu_il.settings import RenderSettings

    class FakeTextures:
        textures = {}

    class FakeRenderer:
        def __init__(self, width, height, **kw):
            self.settings = RenderSettings(width=width, height=height, **kw)
            self.textures = FakeTextures()

        def render(self, scene, buffers=(), read_image=True):
            img = np.zeros((2, 2, 3), np.float32)
            return Frame(img, img.astype(np.uint8), timings={"indirect": 2.0, "blocked": 4.0, "frame": 8.0},
                         stats={"vpl_evaluations": 1000, "segments_traced": 2000}, cpu_ms=1.0)

    monkeypatch.setattr(renderer_module, "Renderer", FakeRenderer)
    from wgpu_il import load_scene

    r = run.measure(load_scene("cornell"), "cornell", dict(width=8, height=8, rsm_size=32, kernel=3),
                      frames=3, warmup=0, pipelined=0)
    assert r["fps"] == pytest.approx(125.0)
    assert r["vpl_evaluations_per_s"] == pytest.approx(1000 / 2e-3)
    assert r["segments_pass"] == "blocked"
    assert r["segments_traced_per_s"] == pytest.approx(2000 / 4e-3)
    assert run.trace_pass(["gbuffer", "grid_build", "shadow_blur", "trace_segments"]) == "trace_segments"


def test_shadow_modes_are_the_settings_choices():
    from wgpu_il import settings

    assert options.parse_shadows("all") == list(settings.SHADOW_MODES) == list(settings.choices("shadows"))
    assert options.parse_shadows("off") == ["off"]
    with pytest.raises(SettingsError, match="unknown mode"):
        options.parse_shadows("bogus")
    assert options.parse_shadows("on", ("off", "grid", "lightmap")) == ["grid", "lightmap"]
    assert options.parse_shadows("off,all", ("off", "grid", "lightmap")) == ["off", "grid", "lightmap"]
    with pytest.raises(SettingsError, match="no indirect-shadow mode"):
        options.parse_shadows("on", ("off",))


def test_option_parsing():
    assert options.parse_sizes("640x512, 1280x1024") == [(640, 512), (1280, 1024)]
    # a value given twice measured its configuration twice, its rows repeated (--shadows and
    # --set took each once already)
    assert options.parse_sizes("64x48,64x48,32x24") == [(64, 48), (32, 24)]
    assert options.parse_ints("9,9,3", "--kernel") == [9, 3]
    assert options.parse_floats("0.5,0.50", "--il-scale") == [0.5]
    assert options.once(["hybrid", "kernel", "hybrid"]) == ["hybrid", "kernel"]
    assert options.parse_count("100k") == 1e5 and options.parse_count("1M") == 1e6
    assert options.resolve_scene_spec("atrium@1M") == "atrium:16"
    assert options.resolve_scene_spec("cornell") == "cornell"
    assert options.parse_set(["pcf_radius=0,2", "d_min=0.01"]) == {"pcf_radius": [0, 2], "d_min": [0.01]}
    configs = options.BenchOptions(scenes=["cornell"], sizes=[(32, 24), (64, 48)], kernels=[3, 5],
                                 rsm_sizes=[32], extra={"pcf_radius": [0, 1]}).configurations()
    assert len(configs) == 8
    assert configs[0] == ("cornell", dict(width=32, height=24, kernel=3, shadows="off", rsm_size=32,
                                          il="hybrid", il_scale=0.5, pcf_radius=0))


@pytest.mark.parametrize("argv, message", [
    (["--sizes", "640"], "WIDTHxHEIGHT"),
    (["--kernel", "4"], "odd"),
    (["--kernel", "five"], "integers"),
    (["--kernel", "9", "--rsm-size", "8"], "exceeds the RSM size"),
    (["--shadows", "bogus"], "unknown mode"),
    (["--frames", "0"], "--frames"),
    (["--warmup", "-1"], "--warmup"),
    (["--set", "nope=1"], "unknown setting"),
    (["--set", "pcf_radius"], "NAME=V1"),
    (["--il", "sideways"], "il must be one of"),
    (["--out", "results.txt"], ".json"),
])
def test_invalid_options(tmp_path, capsys, argv, message):
    args = ["bench", "cornell", "--sizes", "32x24", "--rsm-size", "32", "--kernel", "3",
            "--frames", "1", "--warmup", "0", "--out", str(tmp_path / "r.json")]
    assert run_cli(args + argv) == 1
    err = capsys.readouterr().err
    assert "error" in err and message in err, err
    assert not (tmp_path / "r.json").exists()
    with pytest.raises(SettingsError):
        bench_cli.run(_local_parser().parse_args(args + argv))


def test_set_names_what_it_takes_and_the_option_of_the_rest():
    """`--set kernl=3` listed kernel, il, width ... among the settings --set "knows", which
    --set then refused for their own options, naming all six options at once."""
    from wgpu_il.bench import options

    with pytest.raises(SettingsError, match=r"^--set: unknown setting 'kernl' \(did you mean "
                                            r"--kernel\?\); known: \[") as info:
        options.parse_set(["kernl=3"])
    known = str(info.value).partition("known: ")[2]
    assert "'pcf_radius'" in known and all(f"'{n}'" not in known for n in options.OWN_OPTIONS)
    with pytest.raises(SettingsError, match=r"did you mean 'pcf_radius'\?"):
        options.parse_set(["pcf_radios=1"])
    with pytest.raises(SettingsError, match=r"^--set rsm_size: use its own option, --rsm-size$"):
        options.parse_set(["rsm_size=64"])
    with pytest.raises(SettingsError, match=r"^--set height: use its own option, --sizes$"):
        options.parse_set(["height=64"])


def test_unknown_scene(tmp_path, capsys):
    assert run_cli(["bench", "nowhere.glb", *TINY, "--out", str(tmp_path / "r.json")]) == 1
    assert "does not exist" in capsys.readouterr().err


def _sample_results():
    """A hand-made results document: two sizes × two kernels of one scene, plus atrium at three
    triangle counts, and one failed configuration."""
    def stats(v):
        return {"median": v, "p10": 0.9 * v, "p90": 1.1 * v, "min": 0.8 * v, "max": 1.2 * v, "mean": v, "n": 5}

    results = []
    for spec, scene, tris in (("cornell", "cornell", 34), ("atrium:1", "atrium", 9580),
                              ("atrium:4", "atrium", 82140), ("atrium:16", "atrium", 1025260)):
        for (w, h) in ((640, 512), (1280, 1024)):
            for k in (5, 15):
                px = w * h / 1e6
                passes = {"gbuffer": stats(0.1 + tris * 1e-6 + px), "rsm": stats(0.05 + tris * 1e-6),
                          "indirect": stats(px * k * k / 100), "upsample": stats(0.3 * px)}
                frame = sum(p["median"] for p in passes.values()) + 0.1
                results.append({
                    "scene": scene, "scene_spec": spec, "triangles": tris, "width": w, "height": h,
                    "settings": {"width": w, "height": h, "kernel": k, "rsm_size": 256, "shadows": "off",
                                 "il": "kernel", "il_scale": 0.5},
                    "frames": 5, "warmup": 1, "setup_ms": 10.0, "passes": passes,
                    "frame_ms": stats(frame), "fps": 1000 / frame, "cpu_ms": stats(0.5),
                    "wall_ms": stats(frame + 1), "wall_fps": 1000 / (frame + 1),
                    "stats": {"vpl_evaluations": w * h / 4 * (k + 1) ** 2},
                    "vpl_evaluations_per_s": w * h / 4 * (k + 1) ** 2 / (passes["indirect"]["median"] / 1e3),
                    "segments_traced_per_s": None, "segments_pass": None,
                    "gpu_memory": {"peak_bytes": 2**24, "textures_bytes": 2**23, "buffers_bytes": 2**23,
                                   "wgpu_resource_mem_bytes": None, "method": memory.MEMORY_METHOD}})
    results.append({"scene": "cornell", "scene_spec": "cornell", "triangles": 34, "width": 1920,
                    "height": 1080, "settings": {}, "frames": 5, "warmup": 1, "error": "out of memory"})
    return {"schema": report.SCHEMA, "created": "2026-12-14T00:00:00+00:00", "command": ["wgpu-il", "bench"],
            "git": {"revision": "abc123", "dirty": False}, "host": {"python": "3.11", "wgpu": "0.32.0"},
            "device": {"adapter": "Sample GPU", "backend": "Vulkan", "driver": "1.0"},
            "options": {"frames": 5, "warmup": 1}, "results": results}


def test_report_table_and_plots(tmp_path, capsys):
    import imageio.v3 as iio

    sample = tmp_path / "sample.json"
    sample.write_text(json.dumps(_sample_results()))
    out = tmp_path / "report"
    assert run_cli(["bench", "--report", str(sample), "--report-dir", str(out)]) == 0
    md = (out / "REPORT.md").read_text()
    assert "| device | scene | triangles | size | K |" in md
    assert "| gbuffer ms | rsm ms | indirect ms | upsample ms |" in md
    assert md.count("| Sample GPU (Vulkan) |") == 16  # one row per successful configuration
    assert "out of memory" in md  # the failed configuration is listed
    assert "~280" in md and "~2.5" in md and "~70" in md and "~9" in md and "~300 M" in md
    assert "| 1280×1024, K=15 |" in md  # our result at the talk's configuration
    for name in ("time_vs_resolution.png", "time_vs_kernel.png", "time_vs_triangles.png"):
        assert f"]({name})" in md
        image = iio.imread(out / name)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert image[..., :3].std() > 5  # not blank


def test_report_of_a_real_run(results, tmp_path):
    path, _ = results
    written = report.make_report([path], tmp_path, log=lambda *a: None)
    md = written.read_text()
    assert "cornell" in md and "atrium@10k" in md and "(nearest measured)" in md
    assert "nothing to plot" in md  # one size, one kernel: the data supports no plot


def test_report_errors(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"hello": 1}))
    assert run_cli(["bench", "--report", str(bad)]) == 1
    assert "not a wgpu-il bench result" in capsys.readouterr().err
    assert run_cli(["bench", "--report", str(tmp_path / "missing.json")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert run_cli(["bench", "cornell", "--report", str(bad)]) == 1
    assert "not both" in capsys.readouterr().err


def test_report_outputs_are_written_whole_or_not_at_all(tmp_path, capsys, monkeypatch):
    """A file in the way of --report-dir, or a folder in the way of a plot, is one line (they
    were "internal error" lines); a plot's write that fails midway leaves the last report's
    plot as it was (savefig wrote onto it directly) and no temporary file."""
    from matplotlib.figure import Figure

    sample = tmp_path / "sample.json"
    sample.write_text(json.dumps(_sample_results()))
    blocker = tmp_path / "afile"
    blocker.write_bytes(b"")
    for folder in (blocker, blocker / "sub"):
        assert run_cli(["bench", "--report", str(sample), "--report-dir", str(folder)]) == 1
        err = capsys.readouterr().err
        assert f"--report-dir {folder}: cannot create the folder" in err
        assert "afile is not a folder" in err and "internal error" not in err
    out = tmp_path / "report"
    (out / "time_vs_kernel.png").mkdir(parents=True)
    assert run_cli(["bench", "--report", str(sample), "--report-dir", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"cannot write {out / 'time_vs_kernel.png'}: is a directory" in err
    assert "internal error" not in err and len(err.strip().splitlines()) == 1
    (out / "time_vs_kernel.png").rmdir()
    assert run_cli(["bench", "--report", str(sample), "--report-dir", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real_savefig = Figure.savefig

    def interrupted(self, path, *args, **kwargs):  # half a PNG, then Ctrl-C
        real_savefig(self, path, *args, **kwargs)
        Path(path).write_bytes(Path(path).read_bytes()[:100])
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", interrupted)
    with pytest.raises(KeyboardInterrupt):
        report.make_report([sample], out, log=lambda *a: None)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no temporary either


def test_an_interrupted_rerun_leaves_the_results_file_as_it_was(tmp_path, capsys, monkeypatch):
    """The results are kept after every configuration beside an existing --out (they went onto
    it: Ctrl-C in a rerun left 1 of its N results), the interrupt says where, and a finished
    run replaces the file and removes them."""
    from wgpu_il.bench.provenance import write_json

    out = tmp_path / "r.json"
    out.write_text('{"the": "previous results"}')
    doc = {"results": [{"scene": "cornell"}], "device": {"adapter": "Sample GPU"}}

    def interrupted(options, out=None, command=None):
        write_json(doc, out)  # one configuration measured
        raise KeyboardInterrupt

    monkeypatch.setattr(bench_cli, "run_bench", interrupted)
    assert run_cli(["bench", "cornell", "--out", str(out)]) == 130
    partial = tmp_path / "r.partial.json"
    assert out.read_text() == '{"the": "previous results"}'
    assert json.loads(partial.read_text()) == doc
    assert (f"interrupted: the configurations measured so far are in {partial} ({out} "
            "untouched)") in capsys.readouterr().err
    def finished(options, out=None, command=None):
        write_json(doc, out)
        return doc

    monkeypatch.setattr(bench_cli, "run_bench", finished)
    assert run_cli(["bench", "cornell", "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == doc
    # this run's own checkpoint (r.partial-2.json, r.partial.json being taken) is gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.partial.json"]
    capsys.readouterr()


def test_missing_matplotlib_says_how_to_install(monkeypatch, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    sample = tmp_path / "sample.json"
    sample.write_text(json.dumps(_sample_results()))
    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(WgpuIlError, match=r"pip install 'wgpu_il\[bench\]'"):
        report.make_report([sample], tmp_path / "r")
