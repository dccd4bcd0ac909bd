"""The batch renderer (issue 17): spec parsing and one-line errors for bad specs, deterministic
samplers, a small batch whose files equal single renders, resume after a kill, failed jobs
recorded while the batch goes on, and the engines (in-process, worker processes, Ray) writing
the same bytes."""

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.batch import SpecError, expand_jobs, load_spec, parse_spec
from wgpu_il.batch.manifest import read_records
from wgpu_il.batch.run import run_batch
from wgpu_il.cli import main

ROOT = Path(__file__).resolve().parent.parent
#: small and fast on lavapipe: 64² image, 64² RSM, 16² VPL map, 5×5 kernel
SMALL = {"width": 64, "height": 64, "rsm_size": 64, "kernel": 5}
ORBIT = {"sampler": "orbit", "count": 2, "distance": [1.9, 2.3], "azimuth_deg": [-25, 25],
         "elevation_deg": [0, 20], "yfov_deg": 42}
SPOTS = {"sampler": "spot", "count": 2, "intensity": [0.8, 2.0], "outer_deg": [40, 60]}


def six_jobs(**changes) -> dict:
    """2 orbit cameras × (the scene's light + 2 random spots) = 6 jobs: image + 2 AOVs."""
    spec = {"seed": 3, "scenes": ["cornell"], "cameras": [ORBIT], "lights": ["scene", SPOTS],
            "settings": dict(SMALL), "outputs": ["image", "gbuffer.normal", "direct"]}
    spec.update(changes)
    return spec


def write_spec(folder: Path, spec: dict, name="spec.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(spec))
    return path


def tree_digest(folder: Path) -> dict:
    """sha256 of every output file (not the manifest, whose timings differ)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in ("manifest.jsonl", "manifest.lock")}


# ----------------------------------------------------------------------------- spec, samplers


def test_example_spec_expands_to_the_cartesian_product():
    spec = load_spec(ROOT / "examples" / "batch_cornell.json")
    jobs = expand_jobs(spec)
    # 1 scene × 2 orbit cameras × (scene light + 2 spots) × shadows off/grid
    assert len(jobs) == 12
    assert [j.index for j in jobs] == list(range(12))
    assert jobs[0].id == "00000_cornell_c0_l0_s0" and jobs[11].id == "00011_cornell_c1_l2_s1"
    assert [j.settings["shadows"] for j in jobs[:4]] == ["off", "grid", "off", "grid"]
    assert jobs[0].light == {"scene": True} and jobs[2].light["type"] == "spot"
    # a sweep's settings see the same camera and light
    assert jobs[0].camera == jobs[1].camera and jobs[2].light == jobs[3].light
    assert len({j.key for j in jobs}) == 12
    assert [o.filename for o in jobs[0].outputs] == [
        "image.png", "color.exr", "gbuffer.normal.npy", "direct.npy", "il.upsampled.npy"]


def test_samplers_are_deterministic_and_independent_of_the_rest_of_the_spec():
    spec = {"seed": 11, "scenes": ["cornell"], "outputs": ["image"], "settings": SMALL,
            "cameras": [dict(ORBIT, count=3)],
            "lights": [dict(SPOTS, count=3), {"sampler": "sun", "count": 2}]}
    a = expand_jobs(parse_spec(spec))
    b = expand_jobs(parse_spec(json.loads(json.dumps(spec))))
    assert [j.describe() for j in a] == [j.describe() for j in b]
    # the draws of one entry depend on (seed, scene, entry, sample) only: more spots, a sweep or
    # another camera count leave the existing draws as they were
    more = expand_jobs(parse_spec({**spec, "lights": [dict(SPOTS, count=5), spec["lights"][1]],
                                   "sweep": {"exposure": [0, 1]}}))
    spots_a = [j.light for j in a[:3]]
    spots_more = [j.light for j in more[:10:2]]
    assert spots_more[:3] == spots_a
    other_seed = expand_jobs(parse_spec({**spec, "seed": 12}))
    assert other_seed[0].camera != a[0].camera and other_seed[0].light != a[0].light


def test_sampled_cameras_and_lights_lie_where_the_spec_says():
    from wgpu_il import load_scene

    spec = {"seed": 5, "scenes": ["cornell"], "outputs": ["image"],
            "cameras": [dict(ORBIT, count=40)],
            "lights": [dict(SPOTS, count=20, margin=0.1),
                       {"sampler": "sun", "count": 20, "elevation_deg": [30, 60], "lux": [2, 4]}]}
    jobs = expand_jobs(parse_spec(spec))
    lo, hi = load_scene("cornell").bounds()
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    cameras = {json.dumps(j.camera): j.camera for j in jobs}.values()
    assert len(cameras) == 40
    for c in cameras:
        offset = np.array(c["eye"]) - centre
        d = np.linalg.norm(offset)
        assert 1.9 * radius - 1e-9 <= d <= 2.3 * radius + 1e-9
        assert np.allclose(c["target"], centre)
        elevation = math.degrees(math.asin(offset[1] / d))
        azimuth = math.degrees(math.atan2(offset[0], offset[2]))
        assert -1e-9 <= elevation <= 20 + 1e-9 and -25 - 1e-9 <= azimuth <= 25 + 1e-9
    lights = list({json.dumps(j.light): j.light for j in jobs}.values())
    spots = [light for light in lights if light["type"] == "spot"]
    suns = [light for light in lights if light["type"] == "directional"]
    assert len(spots) == 20 and len(suns) == 20
    shrunk_lo, shrunk_hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    for s in spots:
        assert np.all(np.array(s["position"]) >= shrunk_lo) and np.all(np.array(s["position"]) <= shrunk_hi)
        assert np.all(np.array(s["target"]) >= lo) and np.all(np.array(s["target"]) <= hi)
        assert 0.8 <= s["intensity"] <= 2.0 and 40 <= s["outer_deg"] <= 60
        assert s["inner_deg"] == pytest.approx(0.7 * s["outer_deg"])
    for s in suns:
        d = np.array(s["direction"])
        assert np.linalg.norm(d) == pytest.approx(1.0)
        assert 30 - 1e-9 <= math.degrees(math.asin(-d[1])) <= 60 + 1e-9  # travels downwards
        assert 2 <= s["lux"] <= 4
    # the draws are spread out, not stuck: positions cover most of the shrunk box
    positions = np.array([s["position"] for s in spots])
    assert np.all(positions.max(0) - positions.min(0) > 0.4 * (shrunk_hi - shrunk_lo))


def test_point_lights_explicit_and_sampled():
    """A point light as an explicit entry (with glTF's range and a colour) and from the point
    sampler: normalised as the --light text form reads it, inside the shrunk bounds, and made
    into the PointLight a job renders."""
    from wgpu_il import load_scene
    from wgpu_il.batch.samplers import make_light
    from wgpu_il.scene import PointLight
    from wgpu_il.scenes.specs import parse_light_spec

    explicit = {"type": "point", "position": [0, 0.4, 0], "intensity": 2, "range": 1.5,
                "color": [1, 0.5, 0.25]}
    spec = {"seed": 2, "scenes": ["cornell"], "outputs": ["image"],
            "lights": [explicit, {"sampler": "point", "count": 10, "intensity": [1, 3],
                                  "margin": 0.2, "range": [2, 4]}]}
    jobs = expand_jobs(parse_spec(spec))
    lights = [j.light for j in jobs]
    assert lights[0] == {"type": "point", "position": [0.0, 0.4, 0.0], "intensity": 2.0,
                         "range": 1.5, "color": [1.0, 0.5, 0.25]}
    made = make_light(lights[0])
    text = parse_light_spec("point:0,0.4,0:2:1.5")
    assert isinstance(made, PointLight) and made.range == text.range == 1.5
    np.testing.assert_array_equal(made.position, text.position)
    np.testing.assert_allclose(made.color, [1, 0.5, 0.25])
    lo, hi = load_scene("cornell").bounds()
    shrunk_lo, shrunk_hi = lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo)
    sampled = lights[1:]
    assert len({json.dumps(light) for light in sampled}) == 10
    for light in sampled:
        assert sorted(light) == ["intensity", "position", "range", "type"]
        p = np.array(light["position"])
        assert np.all(p >= shrunk_lo) and np.all(p <= shrunk_hi)
        assert 1 <= light["intensity"] <= 3 and 2 <= light["range"] <= 4
        assert isinstance(make_light(light), PointLight)


BAD_SPECS = [
    ([], "is a mapping"),
    ({"scenes": [], "outputs": ["image"]}, "'scenes' must be a non-empty list"),
    ({"scenes": ["cornell"], "outputs": ["image"], "colour": 1}, "unknown spec key(s) ['colour']"),
    ({"scenes": ["cornell"]}, "'outputs' must be a non-empty list"),
    ({"scenes": ["cornell"], "outputs": ["image:exr"]}, "image can be written as png"),
    ({"scenes": ["cornell"], "outputs": ["direct:jpg"]}, "direct can be written as npy, exr"),
    ({"scenes": ["cornell"], "outputs": ["image", "image"]}, "outputs list a file twice"),
    ({"scenes": ["cornell"], "outputs": ["image"], "seed": -1}, "'seed' must be a non-negative integer"),
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": [{"sampler": "spiral"}]},
     "cameras[0]: unknown sampler 'spiral'"),
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": [{"sampler": "orbit", "count": 0}]},
     "cameras[0]: 'count' must be an integer in 1..100000"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "cameras": [{"sampler": "orbit", "distance": [3, 1]}]}, "cameras[0]: 'distance'"),
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": [{"eye": [0, 1, 2], "target": [0, 1, 2]}]},
     "cameras[0]: look direction"),
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": [{"eye": [0, 1], "target": [0, 0, 0]}]},
     "cameras[0]: 'eye' must be a list of 3 numbers"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"type": "area"}]},
     "lights[0]: a light needs \"type\""),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "spot", "position": [0, 1, 0], "target": [0, 0, 0], "outer_deg": 89}]},
     "lights[0]: spot outer cone angle 89° is above 85°"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "point", "position": [0, 1, 0], "range": 0}]},
     "lights[0]: 'range' must be a positive distance in metres (leave it out for no cutoff), got 0"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "point", "position": [0, 1, 0], "target": [0, 0, 0]}]},
     "lights[0]: a point light has no key(s) ['target']"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"group": []}]},
     "'lights[0].group' must be a non-empty list of entries"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"group": ["scene"], "count": 2}]},
     "lights[0]: a group is {\"group\": [lights]} alone, got the key(s) ['count'] beside it"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"group": ["scene", {"group": ["scene"]}]}]},
     "lights[0].group: a group cannot hold another group"),
    # review 12: a group alone in a group was refused as a light without a "type"
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"group": {"group": ["scene"]}}]},
     "lights[0].group: a group cannot hold another group"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"group": ["scene", {"type": "point", "position": [0, 1, 0], "range": -1}]}]},
     "lights[0].group[1]: 'range' must be a positive distance"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"type": "point"}]},
     "lights[0]: a point light needs 'position'"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "directional", "direction": [0, -1], "lux": 2}]},
     "lights[0]: 'direction' must be a list of 3 numbers, got [0, -1]"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"sampler": "sun", "lux": -1}]},
     "lights[0]: 'lux'"),
    ({"scenes": ["cornell"], "outputs": ["image"], "settings": {"kernal": 5}},
     "unknown setting(s) ['kernal']"),
    ({"scenes": ["cornell"], "outputs": ["image"], "sweep": {"kernel": [5, 4]}},
     "settings {'kernel': 4}: kernel size K must be odd"),
    # the same files again under another id, as a scene or a sweep value twice (review19)
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": ["scene", "scene"]},
     "cameras[1] is cameras[0] again: each of its jobs would render the same files as that "
     "entry's under another id; keep one"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "point", "position": [0, 1, 0]}, "scene",
                 {"type": "point", "position": [0, 1.0, 0.0], "intensity": 40}]},
     "lights[2] is lights[0] again"),
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"group": ["scene"]},
                                                              {"group": ["scene"]}]},
     "lights[1] is lights[0] again"),
    ({"scenes": ["cornell"], "outputs": ["image"], "sweep": {"exposure": [1, 1.0]}},
     "sweep 'exposure' lists 1 more than once: keep one"),  # the same render, two job ids
    ({"scenes": ["cornell"], "outputs": ["image"], "sweep": {"kernel": []}},
     "sweep 'kernel' must be a non-empty list"),
    ({"scenes": ["cornell"], "outputs": ["image"], "settings": {"kernel": 5}, "sweep": {"kernel": [3]}},
     "both in 'settings' and in 'sweep'"),
    # review 12: a JSON integer too large for a float (Python's json reads it whole) was an
    # internal OverflowError, in a light's mapping, a sampler's range and a camera alike
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "point", "position": [0, 1, 0], "intensity": 10 ** 400}]},
     "lights[0]: 'intensity' must be a number, got 1000"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"sampler": "point", "intensity": [1, 10 ** 400]}]},
     "lights[0]: 'intensity' must be a number or a [low, high] pair"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "cameras": [{"eye": [10 ** 400, 0, 0], "target": [0, 0, 0]}]},
     "cameras[0]: 'eye' must be a list of 3 numbers"),
    # review 12: an internal ValueError (math domain error) of the draws, each infinite
    ({"scenes": ["cornell"], "outputs": ["image"],
      "cameras": [{"sampler": "orbit", "azimuth_deg": [-1e308, 1e308]}]},
     "cameras[0]: 'azimuth_deg' = [-1e+308, 1e+308] is a range wider than a float holds"),
    # review 12: an internal TypeError (a list is unhashable)
    ({"scenes": ["cornell"], "outputs": ["image"], "lights": [{"sampler": ["spot"]}]},
     "lights[0]: unknown sampler ['spot']; lights samplers: ['point', 'spot', 'sun']"),
    ({"scenes": ["cornell"], "outputs": ["image"], "cameras": [{"sampler": {"orbit": 1}}]},
     "cameras[0]: unknown sampler {'orbit': 1}; cameras samplers: ['orbit']"),
    # review 12: the spec passed and each job it lit failed, after the batch had started
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "point", "position": [0, 0.4, 0], "intensity": 1e20}]},
     "lights[0]: light 'point': colour × intensity 1e+20 exceeds 1e+15"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "spot", "position": [1e300, 1, 0], "target": [0, 0, 0]}]},
     "lights[0]: light 'spot' position reaches 1e+300, beyond ±1e+09"),
    # review 12: null (YAML's `intensity:` with its value forgotten) rendered the default
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "spot", "position": [0, 1, 0], "target": [0, 0, 0], "intensity": None}]},
     "lights[0]: 'intensity' must be a number, got None"),
    ({"scenes": ["cornell"], "outputs": ["image"],
      "lights": [{"type": "directional", "direction": [0, -1, 0], "lux": None}]},
     "lights[0]: 'lux' must be a number, got None"),
    # audit 11: it passed the spec and failed every job after rendering it
    ({"scenes": ["cornell"], "outputs": ["grid.occupancy:exr"], "settings": {"shadows": "grid"}},
     "output 'grid.occupancy:exr': grid.occupancy is a 3D volume (N×N×N cells), which a 2D EXR "
     "image cannot hold; write grid.occupancy:npy"),
]


@pytest.mark.parametrize("spec, message", BAD_SPECS, ids=[m for _, m in BAD_SPECS])
def test_bad_spec_is_one_line_error(spec, message, tmp_path, capsys):
    with pytest.raises(SpecError) as e:
        parse_spec(spec)
    assert message in str(e.value) and "\n" not in str(e.value)
    code = main(["batch", str(write_spec(tmp_path, spec)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_entries_that_draw_anew_may_repeat():
    """Two equal samplers draw each their own values, and so do groups holding one; a group's
    own members may repeat (the same light listed twice in a frame is twice as bright)."""
    spec = parse_spec({"scenes": ["cornell"], "outputs": ["image"],
                       "cameras": [{"sampler": "orbit"}, {"sampler": "orbit"}],
                       "lights": [{"sampler": "spot"}, {"sampler": "spot"},
                                  {"group": [{"sampler": "point"}]},
                                  {"group": [{"sampler": "point"}]}, {"group": ["scene", "scene"]}]})
    assert len(spec.cameras) == 2 and len(spec.lights) == 5


def test_bad_spec_files_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "broken.json").write_text('{"scenes": ["cornell"],\n "outputs": [image]}')
    cases = [(tmp_path / "broken.json", "not valid JSON at line 2"),
             (tmp_path / "missing.json", "does not exist"),
             (write_spec(tmp_path, {"scenes": ["nosuch.glb"], "outputs": ["image"]}, "s.json"),
              "nosuch.glb")]
    for path, message in cases:
        code = main(["batch", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
        err = capsys.readouterr().err
        assert code == 1 and message in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) == 1, err


def test_yaml_spec_equals_json_spec(tmp_path):
    yaml = pytest.importorskip("yaml")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(six_jobs()))
    from_yaml = expand_jobs(load_spec(tmp_path / "s.yaml"))
    from_json = expand_jobs(load_spec(write_spec(tmp_path, six_jobs())))
    assert [j.describe() for j in from_yaml] == [j.describe() for j in from_json]


def test_yaml_spec_reads_exponent_floats_as_numbers(tmp_path):
    """PyYAML's YAML 1.1 reads `1e3` (no dot) as a string; a spec reads it as JSON would, and a
    quoted "1e3" stays a string, which the settings refuse."""
    pytest.importorskip("yaml")
    text = ("scenes: [cornell]\ncameras: [scene]\nlights: [scene]\noutputs: [image]\n"
            "settings: {width: 64, height: 64, rsm_size: 64, exposure: 1e0, d_min: 2E-2}\n")
    (tmp_path / "s.yaml").write_text(text)
    settings = expand_jobs(load_spec(tmp_path / "s.yaml"))[0].settings
    assert settings["exposure"] == 1.0 and settings["d_min"] == 0.02
    (tmp_path / "q.yaml").write_text(text.replace("exposure: 1e0", 'exposure: "1e0"'))
    with pytest.raises(SpecError, match="exposure must be a number, got '1e0'"):
        expand_jobs(load_spec(tmp_path / "q.yaml"))


def test_yaml_spec_reads_signed_dot_floats_as_numbers(tmp_path):
    """YAML 1.2 (and JSON-minded writers) read `-.5` and `+.25` as numbers; PyYAML's YAML 1.1
    float pattern only allows a dot-first float unsigned (`.5`), so `exposure: -.5` was the
    text '-.5' and refused as "not a number" in a spec that looks right."""
    pytest.importorskip("yaml")
    text = ("scenes: [cornell]\ncameras: [scene]\nlights: [scene]\noutputs: [image]\n"
            "settings: {width: 64, height: 64, rsm_size: 64, exposure: -.5, d_min: +.25,"
            " il_scale: .5}\n")
    (tmp_path / "s.yaml").write_text(text)
    settings = expand_jobs(load_spec(tmp_path / "s.yaml"))[0].settings
    assert (settings["exposure"], settings["d_min"], settings["il_scale"]) == (-0.5, 0.25, 0.5)


# ----------------------------------------------------------------------------- rendering


def test_six_job_batch_equals_single_renders(tmp_path):
    """6 jobs at 64² (image + 2 AOVs): every file is what Renderer.render gives for the job's
    camera, light and settings, and the manifest says so."""
    import imageio.v3 as iio

    from wgpu_il import load_scene
    from wgpu_il.batch.samplers import make_camera, make_light
    from wgpu_il.renderer import Renderer

    out = tmp_path / "out"
    result = run_batch(write_spec(tmp_path, six_jobs()), out, progress=False)
    assert (result.total, result.done, result.failed, result.skipped) == (6, 6, 0, 0)
    records, bad = read_records(out / "manifest.jsonl")
    assert bad == 0 and len(records) == 6
    renderer = Renderer(**SMALL)
    scene = load_scene("cornell")
    images = []
    for record in records:
        assert record["status"] == "done" and record["error"] is None
        assert record["revision"] and "llvmpipe" in record["device"]
        assert record["timings"]["render_ms"] > 0 and record["settings"]["width"] == 64
        assert sorted(record["files"]) == ["direct.npy", "gbuffer.normal.npy", "image.png"]
        folder = out / record["job"]
        frame = renderer.render(scene, camera=make_camera(record["camera"]),
                                light=make_light(record["light"]), buffers=["gbuffer.normal", "direct"])
        image = iio.imread(folder / "image.png")
        np.testing.assert_array_equal(image, frame.image)
        np.testing.assert_array_equal(np.load(folder / "gbuffer.normal.npy"), frame.buffers["gbuffer.normal"])
        np.testing.assert_array_equal(np.load(folder / "direct.npy"), frame.buffers["direct"])
        for name, info in record["files"].items():
            data = (folder / name).read_bytes()
            assert info == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        images.append(image)
    assert len({im.tobytes() for im in images}) == 6  # six different views or lights
    assert sum(im.std() > 5 for im in images) >= 4  # most are lit (random spots can miss)
    again = run_batch(write_spec(tmp_path, six_jobs()), out, progress=False)
    assert (again.done, again.skipped) == (0, 6)


@pytest.mark.gpu
def test_a_light_group_lights_one_job_with_all_its_members(tmp_path):
    """{"group": [the scene's light, an explicit spot, 2 sampled point lights]}: one job, the
    manifest records the four, and its image is render(lights=[...]) of them; the group's draws
    are its own (not the point sampler's beside it) and stay put when the spot changes."""
    import imageio.v3 as iio

    from wgpu_il import load_scene
    from wgpu_il.batch.samplers import make_light
    from wgpu_il.renderer import Renderer

    spot = {"type": "spot", "position": [0.3, 0.45, 0.1], "target": [0, 0, 0], "intensity": 0.6}
    points = {"sampler": "point", "count": 2, "intensity": [0.05, 0.1], "margin": 0.25}
    spec = six_jobs(cameras=["scene"], lights=[{"group": ["scene", spot, points]}, points],
                    outputs=["image"])
    out = tmp_path / "out"
    result = run_batch(write_spec(tmp_path, spec), out, progress=False)
    assert (result.total, result.done) == (3, 3)
    records, _ = read_records(out / "manifest.jsonl")
    group = records[0]["light"]["group"]
    assert [m.get("type", "scene") for m in group] == ["scene", "spot", "point", "point"]
    assert group[2]["position"] not in (records[1]["light"]["position"],
                                        records[2]["light"]["position"])
    scene = load_scene("cornell")
    lights = make_light(records[0]["light"], scene)
    assert len(lights) == 4 and lights[0] is scene.lights[0]
    frame = Renderer(**SMALL).render(scene, lights=lights, buffers=())
    np.testing.assert_array_equal(iio.imread(out / records[0]["job"] / "image.png"), frame.image)
    moved = dict(spot, intensity=0.9)
    again = expand_jobs(parse_spec(six_jobs(cameras=["scene"], lights=[
        {"group": ["scene", moved, points]}])))
    assert again[0].light["group"][2:] == group[2:] and again[0].light["group"][1] != group[1]


def test_log_progress_stopped_early_says_no_time_left():
    """Into a log, the line said when a batch stops short (Ctrl-C, --limit) gives where it
    stopped but no time left (review 12: "23 s left" of a batch that had ended); one still
    running does."""
    import io

    from wgpu_il.batch.run import _LogProgress

    stream = io.StringIO()
    bar = _LogProgress(total=10, initial=2, stream=stream, interval=0.0)
    bar.update(1)
    bar.set_postfix(failed=1)
    bar.update(1)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and "s left" in lines[0] and "s left" not in lines[-1], lines
    assert lines[-1].startswith("batch: 4/10 jobs (2 already done, 1 failed), ")


def test_failed_job_is_recorded_and_the_batch_goes_on(tmp_path, capsys):
    """shadow.blocked exists only with indirect shadows on: the 'off' jobs fail, one line each
    in the manifest, the 'grid' jobs render; the command exits 1 with one line; a rerun retries
    the failed jobs only."""
    spec = six_jobs(lights=["scene"], outputs=["image", "shadow.blocked"],
                    sweep={"shadows": ["off", "grid"]})
    path, out = write_spec(tmp_path, spec), tmp_path / "out"
    code = main(["batch", str(path), "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1 and "2 job(s) failed" in captured.err and "Traceback" not in captured.err
    assert "batch: 2 rendered, 0 already done, 2 failed of 4 jobs" in captured.out
    records, _ = read_records(out / "manifest.jsonl")
    by_status = {r["job"]: r for r in records}
    failed = [r for r in records if r["status"] == "failed"]
    assert [r["settings"]["shadows"] for r in failed] == ["off", "off"]
    for r in failed:
        assert "shadow.blocked" in r["error"] and "not produced" in r["error"] and "\n" not in r["error"]
        # the settings that produce it, as render's message names them (frame.readback.MADE_WITH)
        assert "it needs indirect light and indirect shadows on: shadows other than 'off'" in r["error"]
        assert r["files"] == {} and not (out / r["job"] / "image.png").exists()
    done = [r for r in records if r["status"] == "done"]
    assert len(done) == 2 and all((out / r["job"] / "shadow.blocked.npy").is_file() for r in done)
    mtimes = {r["job"]: (out / r["job"] / "image.png").stat().st_mtime_ns for r in done}
    rerun = run_batch(path, out)  # progress on, into pytest's captured stderr: not a terminal
    assert (rerun.skipped, rerun.done, rerun.failed) == (2, 0, 2)
    lines = capsys.readouterr().err.splitlines()
    # whole lines for a log, no carriage-return redraws, and the last state said once
    assert not any("\r" in line for line in lines)
    assert sum("job" in line and "failed:" in line and "not produced" in line for line in lines) == 2
    assert lines[-1].startswith("batch: 4/4 jobs (2 already done, 2 failed), ")
    assert sum(line.startswith("batch: 4/4 jobs") for line in lines) == 1
    assert mtimes == {j: (out / j / "image.png").stat().st_mtime_ns for j in mtimes}
    assert len(by_status) == 4


def test_resume_after_a_kill_redoes_nothing_and_leaves_no_partial_files(tmp_path):
    """A batch in a subprocess is SIGKILLed after k jobs; the files it left are whole; a rerun
    renders only the rest, leaves the finished jobs' files untouched, and ends with the same
    files as an uninterrupted batch."""
    spec = six_jobs(cameras=[dict(ORBIT, count=4)], lights=["scene", dict(SPOTS, count=3)])
    path, out = write_spec(tmp_path, spec), tmp_path / "out"
    total, k = 16, 5
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "wgpu_il", "batch", str(path), "--out", str(out),
                             "--no-progress"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.is_file() and len(manifest.read_text().splitlines()) >= k:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    finished, _ = read_records(manifest)
    assert k <= len(finished) < total, "the kill should land mid-batch"
    # whatever the kill left visible is whole
    for p in out.rglob("*"):
        if p.is_file() and not p.name.startswith(".") and p.suffix == ".npy":
            assert np.load(p).shape[:2] == (64, 64)
        elif p.is_file() and p.suffix == ".png" and not p.name.startswith("."):
            import imageio.v3 as iio

            assert iio.imread(p).shape == (64, 64, 3)
    # and a kill in the middle of a write leaves these two behind: a cut-off manifest line and
    # a temporary file (simulated, since the real kill rarely lands exactly there)
    pending = sorted({f"{i:05d}" for i in range(total)} - {r["job"][:5] for r in finished})
    stale_job = next(j for j in expand_jobs(load_spec(path)) if j.id[:5] == pending[0])
    (out / stale_job.id).mkdir(exist_ok=True)
    (out / stale_job.id / ".image.png.kx81a2z0.png").write_bytes(b"\x89PNG cut off")
    with open(manifest, "a") as f:
        f.write('{"job": "00099_cut", "sta')
    before = {r["job"]: (out / r["job"] / "image.png").stat().st_mtime_ns for r in finished}
    result = run_batch(path, out, progress=False)
    assert result.skipped == len(finished) and result.done == total - len(finished)
    assert result.failed == 0
    assert before == {j: (out / j / "image.png").stat().st_mtime_ns for j in before}  # not redone
    records, bad = read_records(manifest)
    assert bad == 0 and len(records) == total and len({r["job"] for r in records}) == total
    assert not [p for p in out.rglob(".*")], "temporary files left behind"
    uninterrupted = tmp_path / "straight"
    run_batch(path, uninterrupted, progress=False)
    assert tree_digest(out) == tree_digest(uninterrupted)


def test_worker_processes_and_ray_write_the_same_bytes_as_one_renderer(tmp_path):
    """The same spec and seed give bit-identical files from the in-process engine, two local
    worker processes and Ray actors on a local Ray instance (lavapipe, num_gpus=0)."""
    spec = write_spec(tmp_path, six_jobs(outputs=["image", "color:exr", "gbuffer.normal"],
                                         sweep={"shadows": ["off", "grid"]}, lights=["scene"]))
    run_batch(spec, tmp_path / "inline", workers=1, progress=False)
    expected = tree_digest(tmp_path / "inline")
    assert len(expected) == 4 * 3
    processes = run_batch(spec, tmp_path / "processes", workers=2, progress=False)
    assert processes.done == 4
    assert tree_digest(tmp_path / "processes") == expected
    records, _ = read_records(tmp_path / "processes" / "manifest.jsonl")
    assert len({r["worker"] for r in records}) == 2  # both workers rendered
    ray = pytest.importorskip("ray", reason="the Ray engine needs wgpu_il[distributed]")
    sigterm = signal.getsignal(signal.SIGTERM)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    signal.signal(signal.SIGTERM, sigterm)  # ray.init leaves its own (conftest checks)
    try:
        on_ray = run_batch(spec, tmp_path / "ray", ray=True, workers=2, progress=False)
    finally:
        ray.shutdown()
    assert on_ray.done == 4 and on_ray.failed == 0
    assert tree_digest(tmp_path / "ray") == expected
    records, _ = read_records(tmp_path / "ray" / "manifest.jsonl")
    assert len({r["worker"] for r in records}) == 2  # both actors rendered
    nodes = {r["node"] for r in records}  # the Ray node that rendered each job
    assert len(nodes) == 1 and all(isinstance(n, str) and len(n) >= 16 for n in nodes), nodes
    assert {r["node"] for r in read_records(tmp_path / "processes" / "manifest.jsonl")[0]} == {None}


class FakeRay:
    """Just enough of Ray's API for run_ray's scheduling: actors whose node dies after
    `lives[i]` jobs (then every job sent to them fails, as Ray's ActorDiedError does, with
    `died`, RayActorError or its ActorUnavailableError); ray.wait returns results in submission
    order. `unshared`: actors that do not see the driver's DIR; `poison`: job indices that kill
    every actor they are sent to; `broken`: job indices that fail inside the renderer; `hang`:
    job indices that never finish (nor do the jobs behind them on their actor) until
    ray.kill kills the actor."""

    class exceptions:
        class RayError(Exception):
            pass

        class RayActorError(RayError):
            pass

        class ActorUnavailableError(RayActorError):
            pass

    class Ref:  # an object ref: hashable by identity
        def __init__(self, number, job, alive):
            self.number, self.job, self.alive = number, job, alive

    def __init__(self, nodes: int, lives: list[int], unshared=(), poison=(), broken=(),
                 died=None, hang=()):
        self.node_count, self.lives, self.actors, self.sent = nodes, list(lives), 0, []
        self.unshared = unshared  # actors that do not see the driver's DIR
        self.poison, self.broken = poison, broken
        self.died = died or self.exceptions.RayActorError
        self.hang, self.killed = hang, set()

    def is_initialized(self):
        return True

    def cluster_resources(self):
        return {"CPU": float(self.node_count)}

    def nodes(self):
        return [{"Alive": True, "Resources": {"CPU": 1.0}}] * self.node_count

    def remote(self, **options):
        assert options["num_gpus"] == 0 and options["scheduling_strategy"] == "SPREAD"
        fake = self

        class ActorClass:
            @staticmethod
            def remote(*args):
                number = fake.actors
                fake.actors += 1
                served = []

                class Run:
                    @staticmethod
                    def remote(job):
                        served.append(job)
                        if job.index in fake.poison:  # its node goes down while rendering it
                            fake.lives[number] = min(fake.lives[number], len(served) - 1)
                        alive = len(served) <= fake.lives[number]
                        fake.sent.append((number, job))
                        return FakeRay.Ref(number, job, alive)

                return type("Actor", (), {"run": Run, "number": number})()

        return lambda cls: ActorClass

    def wait(self, refs, num_returns, timeout=None):
        stuck, ready = set(), []  # actors whose job hangs: it and the jobs behind it wait
        for ref in refs:
            if ref.number not in self.killed and (ref.number in stuck or ref.job.index in self.hang):
                stuck.add(ref.number)
            else:
                ready.append(ref)
        if not ready:
            assert timeout is not None, "ray.wait without a timeout would wait forever"
            time.sleep(timeout)
        return ready[:num_returns], [r for r in refs if r not in ready[:num_returns]]

    def kill(self, actor, no_restart=True):
        self.killed.add(actor.number)

    def get(self, ref):
        number, job, alive = ref.number, ref.job, ref.alive
        if number in self.killed:
            raise self.exceptions.RayActorError("The actor was killed by ray.kill.\nmore lines")
        if not alive:
            raise self.died("The actor died unexpectedly before finishing this task.\nmore lines")
        if number in self.unshared:
            return {"job": job.id, "status": "failed", "node": f"n{number}", "unusable": True,
                    "error": "DIR is not the folder this batch writes: --out must be shared storage"}
        if job.index in self.broken:
            return {"job": job.id, "status": "failed", "worker": f"w{number}",
                    "node": f"n{number}", "error": "scene: the renderer refused it"}
        return {"job": job.id, "status": "done", "worker": f"w{number}", "node": f"n{number}"}


def test_a_ray_actor_that_does_not_see_the_drivers_folder_says_so(monkeypatch, tmp_path):
    """An actor on a node without the shared DIR would write the files to its own disk (and
    every rerun would render them again): it fails its jobs with one line instead."""
    from wgpu_il.batch import engines

    fake_ray = type(sys)("ray")
    fake_ray.get_runtime_context = lambda: type("Context", (), {"get_node_id": lambda self: "ab" * 28})()
    monkeypatch.setitem(sys.modules, "ray", fake_ray)
    (tmp_path / "manifest.lock").write_text("token-1")
    job = expand_jobs(parse_spec(six_jobs(), tmp_path))[0]
    assert engines.RayWorker(tmp_path, tmp_path, use_gpu=False, token="token-1").unshared is None
    elsewhere = engines.RayWorker(tmp_path / "local-disk", tmp_path, use_gpu=False, token="token-1")
    record = elsewhere.run(job)
    assert record["status"] == "failed" and record["unusable"] and record["node"] == "ab" * 28
    assert "must be shared storage mounted at the same path on every node" in record["error"]
    assert not (tmp_path / "local-disk").exists()  # nothing written there


@pytest.mark.parametrize("died", ["RayActorError", "ActorUnavailableError"])
def test_a_dead_ray_actors_jobs_go_to_the_actors_left(monkeypatch, tmp_path, died):
    """A node that drops out: the jobs in flight on its actor go to the live actors (attempt 2)
    and the batch finishes; the dead actor gets nothing more (before: each job sent to it
    failed at once, so it drained the queue into failures). With every actor dead, the jobs
    in flight fail with their own error and the rest with one line saying no actor is left."""
    from wgpu_il.batch import engines

    jobs = expand_jobs(parse_spec(six_jobs(cameras=[{**ORBIT, "count": 4}]), tmp_path))  # 12
    fake = FakeRay(nodes=2, lives=[99, 1], died=getattr(FakeRay.exceptions, died))
    monkeypatch.setitem(sys.modules, "ray", fake)
    records = []
    with pytest.warns(UserWarning, match=rf"node n1 is gone \(Ray: {died}: The actor died[^\n]*\); "
                                         r"its jobs go to the 1 Ray actor\(s\) left"):
        engines.run_ray(jobs, tmp_path, tmp_path, records.append)
    assert fake.actors == 2  # one actor per node by default
    assert all(r["status"] == "done" for r in records) and len(records) == len(jobs)
    # jobs go round robin, 2 in flight per actor (IN_FLIGHT_PER_WORKER): actor 1 had jobs 1
    # and 3, took job 5 after job 1 and died during job 3: 3 and 5 went to actor 0
    again = {r["job"]: r for r in records if r["attempts"] == 2}
    assert sorted(again) == [jobs[3].id, jobs[5].id]
    assert all(r["node"] == "n0" for r in again.values())
    assert all(r["attempts"] == 1 for r in records if r["job"] not in again)
    assert sorted(r["job"] for r in records) == sorted(j.id for j in jobs)  # each job once
    assert len(fake.sent) == len(jobs) + 2  # nothing sent to the dead actor after it died
    assert [j.index for n, j in fake.sent if n == 1] == [1, 3, 5]

    fake = FakeRay(nodes=2, lives=[1, 1])
    monkeypatch.setitem(sys.modules, "ray", fake)
    records = []
    with pytest.warns(UserWarning) as caught:
        engines.run_ray(jobs, tmp_path, tmp_path, records.append)
    assert [str(w.message).split("; ")[-1] for w in caught] == [
        "its jobs go to the 1 Ray actor(s) left", "no Ray actor is left"]
    assert len(records) == len(jobs) and sum(r["status"] == "done" for r in records) == 2
    own = [r for r in records if "RayActorError" in (r.get("error") or "")]
    assert len(own) == 3 and records[-1]["error"].startswith("no Ray actor is left to render it")
    # job 2 went back to the queue when actor 0 died, and actor 1 died before it took it
    assert {r["job"]: r["attempts"] for r in records}[jobs[2].id] == 1
    assert sorted(r["job"] for r in records) == sorted(j.id for j in jobs)
    with pytest.warns(UserWarning, match="room for 2 actor"):
        assert engines.ray_actor_count(FakeRay(nodes=2, lives=[]), workers=3) == (2, False)


def test_ray_actors_with_gpus_fit_each_node():
    """With GPUs an actor takes one GPU and one CPU of the same node: a node of 4 GPUs and 1 CPU
    beside a CPU-only node of 8 holds one actor, not min(4, 9) (three would never start, and the
    jobs queued on them would wait forever); GPU nodes without a CPU are a one-line error."""
    from wgpu_il.batch import engines
    from wgpu_il.errors import WgpuIlError

    class Cluster:
        def __init__(self, *nodes):
            self.resources = nodes

        def cluster_resources(self):
            return {k: sum(n.get(k, 0) for n in self.resources) for k in ("GPU", "CPU")}

        def nodes(self):
            return [{"Alive": True, "Resources": n} for n in self.resources]

    lopsided = Cluster({"GPU": 4.0, "CPU": 1.0}, {"CPU": 8.0})
    with pytest.warns(UserWarning, match="room for 1 actor"):
        assert engines.ray_actor_count(lopsided, workers=None) == (1, True)
    assert engines.ray_actor_count(Cluster({"GPU": 2.0, "CPU": 16.0}, {"GPU": 2.0, "CPU": 2.0}),
                                   workers=None) == (4, True)
    with pytest.raises(WgpuIlError, match="no node of the Ray cluster has both a GPU and a CPU"):
        engines.ray_actor_count(Cluster({"GPU": 2.0, "CPU": 0.0}, {"CPU": 4.0}), workers=None)


def test_ray_engine_without_ray_says_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    code = main(["batch", str(write_spec(tmp_path, six_jobs())), "--out", str(tmp_path / "o"),
                 "--ray", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "pip install 'wgpu_il[distributed]'" in err and "Traceback" not in err


def test_a_second_batch_on_the_same_folder_is_refused(tmp_path, capsys):
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    with open(out / "manifest.lock", "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code = main(["batch", str(write_spec(tmp_path, six_jobs())), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "another wgpu-il batch is writing" in err and "Traceback" not in err
    assert not (out / "manifest.jsonl").exists()


# ----------------------------------------------------------------------------- adapter, Jupyter


def test_adapter_index_picks_an_adapter_or_says_which_exist(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    ok = subprocess.run([sys.executable, "-m", "wgpu_il", "info"], capture_output=True, text=True, check=False,
                        env={**env, "WGPU_IL_ADAPTER_INDEX": "0"}, timeout=60)
    assert ok.returncode == 0 and "adapter:" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "wgpu_il", "info"], capture_output=True, text=True, check=False,
                         env={**env, "WGPU_IL_ADAPTER_INDEX": "7"}, timeout=60)
    assert bad.returncode == 1 and "WGPU_IL_ADAPTER_INDEX='7' must be an adapter index 0.." in bad.stderr
    assert "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_frame_shows_as_png_in_jupyter():
    import imageio.v3 as iio

    import wgpu_il
    from wgpu_il.renderer import Frame, Renderer

    frame = Renderer(**SMALL).render(wgpu_il.load_scene("cornell"), buffers=())
    png = frame._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(iio.imread(png), frame.image)
    assert Frame(color=None, image=None)._repr_png_() is None


def test_a_scenes_load_warning_is_printed_once(tmp_path, capsys):
    """batch loads each scene twice (for the spec's samplers, then to render it), and printed
    its load warnings twice: Python's once-per-place registry is reset by any catch_warnings
    in between. One warning line per skipped item."""
    (tmp_path / "floor.obj").write_text("mtllib missing.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\n"
                                        "v -1 0 1\nf 1 3 2\nf 1 4 3\n")
    spec = write_spec(tmp_path, {"scenes": ["floor.obj"], "cameras": [dict(ORBIT, count=1)],
                                 "lights": [dict(SPOTS, count=1)],
                                 "settings": {"width": 16, "height": 12, "rsm_size": 16,
                                              "kernel": 3}, "outputs": ["image"]})
    code = main(["batch", str(spec), "--out", str(tmp_path / "set"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 0, err
    lines = [line for line in err.splitlines() if "missing.mtl" in line]
    assert len(lines) == 1 and lines[0].startswith("wgpu-il: warning:"), err


def test_the_volume_buffers_are_the_grids_debug_views():
    """VOLUME_BUFFERS is a list beside the structures: it must name their 3D debug buffers."""
    from wgpu_il.frame.readback import VOLUME_BUFFERS
    from wgpu_il.passes.structures.grid import GridPass
    from wgpu_il.passes.structures.occupancy import OccupancyPass

    assert {GridPass.debug_buffer, OccupancyPass.debug_buffer} == set(VOLUME_BUFFERS)


def test_a_file_in_the_way_of_a_job_folder_is_one_line(tmp_path):
    """It was "FileExistsError: [Errno 17] File exists: ... (at pathlib.py:1116)" in the
    job's record and the batch's summary."""
    from types import SimpleNamespace

    from wgpu_il.batch.spec import Output
    from wgpu_il.batch.writing import write_job_files
    from wgpu_il.output.files import OutputError

    (tmp_path / "job").write_bytes(b"")
    job = SimpleNamespace(id="job", outputs=[Output("image", "png")])
    frame = SimpleNamespace(image=np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(OutputError, match=f"^job job: cannot create the folder {tmp_path / 'job'}: "
                                          f"{tmp_path / 'job'} is not a folder$"):
        write_job_files(tmp_path, job, frame)
