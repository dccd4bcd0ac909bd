"""benchmarks/targets_report.py: a folder of gpu_targets.sh results → a verdict per issue target
(PASS / FAIL / MISSING) and every file's figures. No GPU: the files are written here, in the
shapes the benchmark scripts write (bench JSON, light_cost.py, viewer_present.py,
batch_throughput.py)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
H100 = {"adapter": "NVIDIA H100 80GB HBM3", "backend": "Vulkan"}


@pytest.fixture(scope="module")
def targets_report():
    spec = importlib.util.spec_from_file_location("targets_report",
                                                  ROOT / "benchmarks" / "targets_report.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["targets_report"] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def stat(ms):
    return {"median": ms, "p10": ms, "p90": ms, "min": ms, "max": ms, "mean": ms, "n": 3}


def bench_row(scene, frame, passes, size=(1280, 1024), pipelined=None, **settings):
    return {"scene": scene, "scene_spec": scene, "width": size[0], "height": size[1],
            "settings": {"width": size[0], "height": size[1], "il": "hybrid", "shadows": "off",
                         "bvh_refit": False, "direct_shadows": "map", **settings},
            "frame_ms": stat(frame), "fps": 1e3 / frame,
            "passes": {k: stat(v) for k, v in passes.items()}, "pipelined": pipelined}


def write(folder, name, doc):
    (folder / name).write_text(json.dumps(doc))


def by_target(found):
    return {v.target: v for v in found}


def test_light_cost_viewer_and_batch_figures_are_reported(targets_report, tmp_path):
    """The three non-bench files of gpu_targets.sh keep their figures in nested objects; each
    reaches the report (before, only their top-level scalars did: no FPS, no ratio at all)."""
    write(tmp_path, "light-cost.json", {
        "benchmark": "light_cost", "revision": "abc", "device": H100, "size": [1280, 1024],
        "results": {"grid": {"rows": [{"variant": "cornell4", "frame_ms": 4.321, "gpu_fps": 231.4,
                                       "pipelined": {"wall_fps": 222.2}}],
                             "derived": {"cornell4_gpu_fps": 231.4,
                                         "extra_spot_over_single": 0.4567}}}})
    write(tmp_path, "viewer-present.json", {
        "schema": "wgpu_il.viewer_present/1", "device": H100,
        "settings": {"size": [1280, 1024], "frames": 300},
        "results": [{"shadows": "off", "bench": {"wall_fps": 512.5},
                     "texture": {"wall_fps": 432.1, "over_bench_wall_fps": 0.8431}}]})
    write(tmp_path, "batch-1000.json", {
        "schema": "wgpu_il.batch-benchmark/1", "device": H100["adapter"], "jobs": 1000,
        "settings": {"width": 512, "height": 512}, "outputs": ["image.png"],
        "single_renderer": {"frames_per_second": 301.5, "pipelined": {"frames_per_second": 345.6}},
        "batch": [{"workers": 1, "jobs_per_second": 321.9, "done": 1000, "failed": 0}]})
    text = targets_report.report(tmp_path)
    for figure in ("231.400", "0.457", "222.2", "432.1", "0.84", "345.60", "321.90"):
        assert figure in text, figure


def test_verdicts_pass_fail_and_never_pass_without_the_figure(targets_report, tmp_path):
    empty = targets_report.verdicts({})
    assert empty and {v.status for v in empty} == {"MISSING"}
    fl = {"device": H100, "results": [
        bench_row("cornell", 1.2, {"indirect": 0.3, "upsample": 0.1, "far_field": 0.1,
                                   "shadow_map": 0.2},
                  pipelined={"frames": 300, "wall_over_gpu_fps": 0.9, "cpu_ms": stat(0.8)}),
        bench_row("cornell", 2.5, {}, shadows="grid",
                  pipelined={"frames": 300, "wall_over_gpu_fps": 0.8, "cpu_ms": stat(0.6)}),
        bench_row("cornell", 2.0, {}, il="kernel", shadows="grid")]}
    found = by_target(targets_report.verdicts({"frameloop.json": fl}))
    il = found["cornell: the default frame's IL + upsampling, no shadows (ms)"]
    assert (il.figure, il.status, il.off_target) == (pytest.approx(0.5), "PASS", "")
    assert found["cornell: direct shadow map (ms)"].status == "FAIL"  # 0.2 > 0.15
    assert found["cornell: hybrid + grid frame / kernel + grid frame"].figure == pytest.approx(1.25)
    assert found["cornell, shadows off: wall-clock FPS / GPU-time FPS"].status == "PASS"
    assert found["cornell, shadows grid: wall-clock FPS / GPU-time FPS"].status == "FAIL"
    assert found["cornell, shadows off: Python CPU ms per frame"].status == "FAIL"
    assert found["cornell, shadows grid: Python CPU ms per frame"].status == "PASS"
    assert found["atrium@100k, shadows off: Python CPU ms per frame"].status == "MISSING"


def test_off_target_measurements_say_so(targets_report):
    lavapipe = {"adapter": "llvmpipe (LLVM 15.0.6, 256 bits)"}
    fl = {"device": lavapipe, "results": [
        bench_row("cornell", 50.0, {"indirect": 0.3}, size=(64, 64),
                  pipelined={"frames": 6, "wall_over_gpu_fps": 0.9, "cpu_ms": stat(0.5)})]}
    found = by_target(targets_report.verdicts({"frameloop.json": fl}))
    ratio = found["cornell, shadows off: wall-clock FPS / GPU-time FPS"]
    assert ratio.status == "PASS"
    assert ratio.off_target == "llvmpipe (LLVM 15.0.6, 256 bits), 64×64, 6 pipelined frames"
    assert "off target" in ratio.row()


def test_bvh_refit_and_traced_direct_are_read_from_their_passes(targets_report):
    """A refit is timed under the build pass's name (bvh_build) and the traced direct shadows
    under "direct": the names the renderer's timestamps carry."""
    refit = {"device": H100, "results": [
        bench_row("atrium@1M", 9.0, {"bvh_build": 0.8}, il="kernel", shadows="bvh"),
        bench_row("atrium@1M", 8.6, {"bvh_build": 0.25}, il="kernel", shadows="bvh",
                  bvh_refit=True),
        bench_row("cornell", 1.5, {"direct": 0.6}, il="kernel", shadows="bvh",
                  direct_shadows="traced")]}
    found = by_target(targets_report.verdicts({"bvh-refit-direct.json": refit}))
    assert (found["atrium@1M: per-frame BVH build (ms)"].figure, found[
        "atrium@1M: per-frame BVH build (ms)"].status) == (0.8, "PASS")
    assert (found["atrium@1M: per-frame BVH refit (ms)"].figure, found[
        "atrium@1M: per-frame BVH refit (ms)"].status) == (0.25, "PASS")
    traced = found["cornell: traced direct shadows, the direct pass (ms)"]
    assert (traced.figure, traced.status) == (0.6, "FAIL")


def test_batch_verdict_is_against_the_pipelined_frame_rate(targets_report):
    """Issue 17: ≥ 0.9 × one renderer's *pipelined* frame rate. A file with only the render()
    loop's rate (slower: each frame waits for itself) gives no verdict rather than a pass."""
    doc = {"schema": "wgpu_il.batch-benchmark/1", "device": H100["adapter"], "jobs": 1000,
           "settings": {"width": 512, "height": 512},
           "single_renderer": {"frames_per_second": 100.0},
           "batch": [{"workers": 1, "jobs_per_second": 95.0}]}
    (v,) = targets_report.issue17({"batch-1000.json": doc})
    assert v.status == "MISSING"
    doc["single_renderer"]["pipelined"] = {"frames_per_second": 125.0}
    (v,) = targets_report.issue17({"batch-1000.json": doc})
    assert (v.figure, v.status, v.off_target) == (pytest.approx(0.76), "FAIL", "")


def test_batch_benchmark_measures_the_pipelined_baseline(tmp_path):
    """benchmarks/batch_throughput.py's single renderer gives issue 17's baseline: the pipelined
    loop's frame rate over the same jobs and read-backs, beside the render() loop's."""
    spec_path = tmp_path / "tiny.json"
    spec_path.write_text(json.dumps({
        "name": "tiny", "seed": 3, "scenes": ["cornell"],
        "cameras": [{"sampler": "orbit", "count": 2, "distance": [1.9, 2.3],
                     "azimuth_deg": [-20, 20], "elevation_deg": [0, 20], "yfov_deg": 42}],
        "lights": ["scene"], "settings": {"width": 8, "height": 8, "il": "off",
                                          "rsm_size": 16},
        "outputs": ["image", "direct"]}))
    spec = importlib.util.spec_from_file_location("batch_throughput",
                                                  ROOT / "benchmarks" / "batch_throughput.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    single = bench.single_renderer(spec_path)
    assert single["frames"] == 2 and single["frames_per_second"] > 0
    piped = single["pipelined"]
    assert piped["frames"] == 2 and piped["depth"] == 3 and piped["frames_per_second"] > 0
    assert piped["buffers"] == ["direct"]


def test_default_frame_falls_back_to_the_filed_kernel_grid_frame(targets_report):
    """issue13-default.json measures the occluder, which frameloop.json does not: its ratio is
    then against the kernel + grid frame the issue was filed with (h100-final.json)."""
    default = {"device": H100, "results": [
        bench_row("occluder", 2.0, {}, shadows="auto", far_shadow_stride=4)]}
    (v,) = [v for v in targets_report.issue13({"issue13-default.json": default})
            if v.target.startswith("occluder")]
    assert v.figure == pytest.approx(2.0 / 1.441) and v.status == "PASS"
    assert "h100-final.json" in v.source
