"""`wgpu-il batch` used the way a demanding dataset builder uses it: signals mid-batch, a full
disk, specs that multiply to millions of jobs, a changed spec rerun into the same folder.
Each test fails without the fix it names (tiny renders: 32² on lavapipe)."""

import json
import os
import re
import signal
import threading
import time
from pathlib import Path

import pytest
from test_batch_local_requeue import TINY

from wgpu_il.batch import engines, pipeline
from wgpu_il.batch.manifest import read_records
from wgpu_il.batch.run import run_batch
from wgpu_il.cli import main
from wgpu_il.errors import WgpuIlError
from wgpu_il.output import files as io


def spec_file(folder, spec=None, name="spec.json"):
    path = folder / name
    path.write_text(json.dumps(TINY if spec is None else spec))
    return path


# ----------------------------------------------------------------------------- signals


def test_sigterm_exits_143_as_the_readme_says(monkeypatch, tmp_path, capsys):
    """The batch's own SIGTERM handler raised a plain KeyboardInterrupt: the CLI exited 130
    (a Ctrl-C's status) instead of 143."""

    def terminated_mid_batch(*args, **kw):
        signal.raise_signal(signal.SIGTERM)
        time.sleep(10)  # the handler raises before this ends

    monkeypatch.setattr(engines, "run_inline", terminated_mid_batch)
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(tmp_path / "out"),
                 "--no-progress"])
    assert code == 143, capsys.readouterr()


def test_an_interrupt_never_lands_inside_a_frame_being_recorded(monkeypatch, tmp_path):
    """A SIGTERM that arrives while the in-process engine records a job's frame is raised
    after that call, between two jobs: raised where it landed (inside wgpu-py, mapping a
    buffer), it left a GPU wait that never ended (2 of 14 signalled 400-job batches hung at
    100 % CPU). The batch then ends with io.Terminated, every recorded job whole."""
    submit, finished = pipeline.JobPipeline._submit, []

    def submit_then_signalled(self, entry):
        if entry.job.index == 2:
            signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        submit(self, entry)  # raised inside here, or before it, without the deferral
        finished.append(entry.job.index)

    monkeypatch.setattr(pipeline.JobPipeline, "_submit", submit_then_signalled)
    out = tmp_path / "out"
    with pytest.raises(io.Terminated) as raised:
        run_batch(spec_file(tmp_path), out, progress=False)
    assert raised.value.signum == signal.SIGTERM
    assert 2 in finished, "the interrupt was raised inside the job's frame"
    records, bad = read_records(out / "manifest.jsonl")
    assert bad == 0 and len(records) < 6
    for record in records:
        assert record["status"] == "done"
        for name, info in record["files"].items():
            assert (out / record["job"] / name).stat().st_size == info["bytes"]
    assert not list(out.rglob(".*")), "temporary files left behind"


# ----------------------------------------------------------------------------- disk


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (Linux)")
def test_a_manifest_on_a_full_disk_is_one_line(tmp_path, capsys):
    """manifest.jsonl on a full disk (a link to /dev/full: every write is ENOSPC) was
    'internal error: OSError: [Errno 28] No space left on device'; now one line naming the
    manifest and what to do."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.jsonl").symlink_to("/dev/full")
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err, err
    assert re.search(r"cannot record job 00000_\S+ in .*manifest\.jsonl: no space left on "
                     r"the device; .*run the same command again", err), err
    assert len(err.strip().splitlines()) == 1, err


def test_a_short_manifest_write_is_carried_on(monkeypatch, tmp_path):
    """os.write may write part of a line (a disk filling up): the rest was dropped, and the
    next line glued to the cut one made both unreadable (a done job lost to the rerun)."""
    from wgpu_il.batch import manifest as manifest_module

    real, calls = manifest_module.os.write, []

    def half_first(fd, data):
        calls.append(len(data))
        return real(fd, bytes(data)[:max(1, len(data) // 2)] if len(calls) == 1 else data)

    monkeypatch.setattr(manifest_module.os, "write", half_first)
    m = manifest_module.Manifest(tmp_path)
    m.append({"job": "a", "status": "done"})
    m.append({"job": "b", "status": "done"})
    m.close()
    monkeypatch.undo()
    assert read_records(tmp_path / "manifest.jsonl") == (
        [{"job": "a", "status": "done"}, {"job": "b", "status": "done"}], 0)


def test_a_whole_last_line_without_its_newline_gets_one_before_the_next(tmp_path):
    """A manifest whose last record is whole but lacks its newline (a kill between the two
    writes of a short write, an editor that drops the final newline): the next record was
    glued to it, and that line, no longer the last, stopped every later run of the batch as
    'no batch record' (a folder this batch wrote refused as another tool's)."""
    from wgpu_il.batch import manifest as manifest_module

    (tmp_path / "manifest.jsonl").write_text(json.dumps({"job": "a", "status": "done"}))
    m = manifest_module.Manifest(tmp_path)
    m.append({"job": "b", "status": "done"})
    m.close()
    assert read_records(tmp_path / "manifest.jsonl") == (
        [{"job": "a", "status": "done"}, {"job": "b", "status": "done"}], 0)
    manifest_module.Manifest(tmp_path).close()  # the next run reads it


def test_only_our_temporaries_are_removed_beside_a_jobs_files(tmp_path):
    """A resume (worker.remove_stale_temporaries) and --update (manifest.remove_job_files)
    remove the temporaries a killed writer left, `.image.png.XXXXXXXX.png`; the pattern
    `.image.png.*` also took a file of the user's such as `.image.png.bak` or
    `.image.png.notes.txt`."""
    from wgpu_il.batch.manifest import remove_job_files
    from wgpu_il.batch.spec import Job, Output
    from wgpu_il.batch.worker import remove_stale_temporaries

    job = Job(id="00000_x", index=0, scene="cornell", seed=1, camera={}, light={},
              settings={}, outputs=[Output("image", "png")])
    folder = tmp_path / job.id
    folder.mkdir()
    mine = [folder / ".image.png.bak", folder / ".image.png.notes.txt"]
    for path in mine:
        path.write_text("the user's")
    made = io.make_temporary(folder / "image.png")
    io._live_temporaries.discard(made)  # left by a killed writer: this process never made it
    assert remove_stale_temporaries(tmp_path, job) == 1 and not made.exists()
    made = io.make_temporary(folder / "image.png")
    io._live_temporaries.discard(made)
    (folder / "image.png").write_bytes(b"png")
    assert remove_job_files(tmp_path, {"job": job.id, "files": {"image.png": 3}}) == 2
    assert not made.exists() and all(p.read_text() == "the user's" for p in mine)


def test_a_folder_whose_lock_cannot_be_opened_is_one_line(tmp_path, capsys):
    """DIR/manifest.lock not writable (here a folder stands there; a read-only file system
    gives the same OSError) was 'internal error: OSError: [Errno 30] Read-only file system'."""
    out = tmp_path / "out"
    (out / "manifest.lock").mkdir(parents=True)
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err, err
    assert "cannot write" in err and "manifest.lock" in err and "give a folder" in err, err


def test_a_manifest_that_cannot_be_written_stops_the_batch_before_any_job(tmp_path, capsys,
                                                                          monkeypatch):
    """A manifest.jsonl that cannot be opened for writing (read-only, a folder in its place)
    was found at the first record, after that job had rendered and its files had replaced the
    ones there; now before any job, the folder as it was."""
    out = tmp_path / "out"
    (out / "manifest.jsonl").mkdir(parents=True)
    monkeypatch.setattr(engines, "run_inline", lambda *a, **kw: pytest.fail("a job rendered"))
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert re.search(r"cannot write .*manifest\.jsonl: is a directory; nothing was rendered: "
                     r"fix it, or give another --out$", err.strip()), err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl", "manifest.lock"]


# ----------------------------------------------------------------------------- job counts


def test_a_spec_of_millions_of_jobs_is_one_line_at_once(tmp_path, capsys):
    """A sweep of 100 × 100 × 100 values: the batch listed and checked every combination
    (a RenderSettings each, 0.75 ms) before a word: minutes with no output, then a
    manifest of gigabytes. Refused at once, with its factors."""
    spec = dict(TINY, sweep={"exposure": [i / 100 for i in range(100)],
                             "d_min": [i / 1000 for i in range(100)],
                             "temporal": [i / 100 for i in range(100)]})
    t0 = time.perf_counter()
    code = main(["batch", str(spec_file(tmp_path, spec)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and time.perf_counter() - t0 < 5, err
    assert ("the spec multiplies to 6,000,000 jobs (1 scene(s) × 3 camera(s) × 2 light(s) × "
            "1,000,000 sweep combination(s)); a batch holds at most 1,000,000") in err, err
    assert not (tmp_path / "out").exists()


def test_a_large_batch_expands_in_seconds_with_ids_in_job_order(tmp_path):
    """200,000 jobs (2000 cameras × 100 lights): 30,000 took 22 s to expand, each job's
    settings checked again; now once per sweep combination. Past 100,000 jobs the ids get a
    sixth digit for all, so that listing the folder by name lists the jobs in order."""
    from wgpu_il.batch import expand_jobs, parse_spec

    spec = dict(TINY, cameras=[dict(TINY["cameras"][0], count=2000)],
                lights=[{"sampler": "spot", "count": 100}], sweep={"shadows": ["off"]})
    t0 = time.perf_counter()
    jobs = expand_jobs(parse_spec(spec, tmp_path))
    assert time.perf_counter() - t0 < 15  # ~1 s here; ~30 s before
    assert len(jobs) == 200_000
    assert jobs[0].id == "000000_cornell_c0_l0_s0" and jobs[-1].id.startswith("199999_")
    ids = [j.id for j in jobs]
    assert sorted(ids) == ids
    small = expand_jobs(parse_spec(TINY, tmp_path))
    assert small[0].id == "00000_cornell_c0_l0_s0"  # batches as before keep their ids


# ----------------------------------------------------------------------------- changed specs


def test_a_changed_spec_rerun_into_the_same_folder_is_refused_or_updated(tmp_path, capsys):
    """6 jobs rendered; the spec then has 2 cameras (4 jobs), then drops an output. Before, a
    rerun kept jobs 4 and 5 (folders and manifest lines) beside the new spec's, and the
    dropped output's files beside the new images: a dataset of two specs, without a word.
    Now each rerun is refused in one line naming --update; with it, DIR becomes what a fresh
    batch of the new spec writes, and its manifest lists only that spec's jobs."""
    from test_batch import tree_digest

    out = tmp_path / "out"
    assert run_batch(spec_file(tmp_path), out, progress=False).done == 6
    fewer = dict(TINY, cameras=[dict(TINY["cameras"][0], count=2)])
    path = spec_file(tmp_path, fewer, "fewer.json")
    code = main(["batch", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert ("holds the dataset of another spec: 2 job(s) this spec does not have (e.g. "
            "00004_cornell_c2_l0_s0); give another --out, or --update") in err, err
    assert (out / "00004_cornell_c2_l0_s0" / "image.png").is_file()  # refused: untouched
    result = run_batch(path, out, progress=False, update=True)
    assert (result.skipped, result.done, result.removed) == (4, 0, 2)
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == [
        "00000_cornell_c0_l0_s0", "00001_cornell_c0_l1_s0", "00002_cornell_c1_l0_s0",
        "00003_cornell_c1_l1_s0"]
    assert len({r["job"] for r in read_records(out / "manifest.jsonl")[0]}) == 4

    images = spec_file(tmp_path, dict(fewer, outputs=["image"]), "images.json")
    code = main(["batch", str(images), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "4 job(s) rendered otherwise (e.g. 00000_cornell_c0_l0_s0: " in err
    assert main(["batch", str(images), "--out", str(out), "--no-progress", "--update"]) == 0
    said = capsys.readouterr().out
    assert "batch: 4 rendered, 0 already done, 0 failed of 4 jobs in " in said, said
    fresh = tmp_path / "fresh"
    run_batch(images, fresh, progress=False)
    assert tree_digest(out) == tree_digest(fresh)  # no direct.npy left over
    assert run_batch(images, out, progress=False).skipped == 4  # and no longer refused


def test_update_takes_a_bool_only(tmp_path):
    with pytest.raises(WgpuIlError, match=r"update=\.\.\.\) takes True or False, got 'no'"):
        run_batch(spec_file(tmp_path), tmp_path / "out", update="no")


def test_update_that_cannot_remove_a_file_is_one_line(tmp_path, capsys, monkeypatch):
    """--update removing the jobs of another spec from a read-only job folder was "internal
    error: PermissionError: [Errno 13]"; now one line naming the file, before anything renders,
    the manifest still listing the job for the rerun that can remove it."""
    out = tmp_path / "out"
    (out / "00009_other_c0_l0_s0").mkdir(parents=True)
    stuck = out / "00009_other_c0_l0_s0" / "image.png"
    stuck.write_bytes(b"png")
    line = json.dumps({"job": stuck.parent.name, "status": "done", "key": "x",
                       "files": {"image.png": {"bytes": 3}}}) + "\n"
    (out / "manifest.jsonl").write_text(line)
    real_unlink = Path.unlink

    def read_only(path, *args, **kwargs):
        if path == stuck:
            raise PermissionError(13, "Permission denied", str(path))
        return real_unlink(path, *args, **kwargs)

    monkeypatch.setattr(Path, "unlink", read_only)
    monkeypatch.setattr(engines, "run_inline", lambda *a, **kw: pytest.fail("a job rendered"))
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress",
                 "--update"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert f"--update cannot remove {stuck}: permission denied" in err, err
    assert stuck.exists() and (out / "manifest.jsonl").read_text() == line


def test_a_manifest_that_cannot_be_read_is_one_line(tmp_path, capsys, monkeypatch):
    """An unreadable manifest.jsonl (another user's, mode 000) was "internal error:
    PermissionError: [Errno 13]"."""
    from wgpu_il.batch import manifest as manifest_module

    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.jsonl").write_text(json.dumps({"job": "x", "status": "done"}) + "\n")

    def unreadable(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(manifest_module, "open", unreadable, raising=False)
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert "cannot read" in err and "manifest.jsonl: permission denied" in err, err


def test_a_done_job_whose_folder_cannot_be_read_renders_again(tmp_path, monkeypatch):
    """The resume's check of a done job's files in a folder the user cannot read (mode 000)
    was an internal PermissionError before any job rendered; such a job is not known to be
    done: it renders again, and its write says what is wrong with the folder."""
    from wgpu_il.batch.manifest import is_complete
    from wgpu_il.batch.spec import Job, Output

    job = Job(id="00000_x", index=0, scene="cornell", seed=1, camera={}, light={},
              settings={}, outputs=[Output("image", "png")])
    (tmp_path / job.id).mkdir()
    (tmp_path / job.id / "image.png").write_bytes(b"png")
    record = {"job": job.id, "status": "done", "key": job.key,
              "files": {"image.png": {"bytes": 3}}}
    assert is_complete(job, record, tmp_path)
    monkeypatch.setattr(Path, "stat", lambda *a, **kw: (_ for _ in ()).throw(
        PermissionError(13, "Permission denied")))
    assert not is_complete(job, record, tmp_path)


def test_a_stale_temporary_that_cannot_be_removed_is_left_to_the_jobs_write(tmp_path,
                                                                            monkeypatch):
    """A killed writer's temporary in a job folder made read-only since: the resume's clean-up
    was an internal PermissionError before any job rendered; it is left, and the job's own
    write says what is wrong with the folder."""
    from wgpu_il.batch.spec import Job, Output
    from wgpu_il.batch.worker import remove_stale_temporaries

    job = Job(id="00000_x", index=0, scene="cornell", seed=1, camera={}, light={},
              settings={}, outputs=[Output("image", "png")])
    (tmp_path / job.id).mkdir()
    made = io.make_temporary(tmp_path / job.id / "image.png")
    io._live_temporaries.discard(made)
    monkeypatch.setattr(Path, "unlink", lambda *a, **kw: (_ for _ in ()).throw(
        PermissionError(13, "Permission denied")))
    assert remove_stale_temporaries(tmp_path, job) == 0 and made.exists()


def test_update_never_removes_outside_the_folder(tmp_path):
    """A hand-edited manifest line naming '../victim' as a job or a file is left alone."""
    from wgpu_il.batch.manifest import remove_job_files

    out, victim = tmp_path / "out", tmp_path / "victim.png"
    (out / "job").mkdir(parents=True)
    victim.write_bytes(b"keep")
    assert remove_job_files(out, {"job": "..", "files": {"victim.png": {}}}) == 0
    assert remove_job_files(out, {"job": "job", "files": {"../../victim.png": {}}}) == 0
    assert victim.read_bytes() == b"keep"
    # review 13b: a job folder linked elsewhere had the listed files inside its target removed
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "image.png").write_bytes(b"keep")
    (out / "linked").symlink_to(elsewhere, target_is_directory=True)
    assert remove_job_files(out, {"job": "linked", "files": {"image.png": {}}}) == 0
    assert (elsewhere / "image.png").read_bytes() == b"keep" and (out / "linked").is_symlink()


# ----------------------------------------------------------------------------- scene files

#: a floor and a box as OBJ text; `lift` raises the box's top (the bounds stay those of the
#: floor's corners and the box's foot, the camera and the light are explicit)
OBJ = """v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1
v -0.2 0 -0.2\nv 0.2 0 -0.2\nv 0.2 0 0.2\nv -0.2 0 0.2
v -0.2 {top} -0.2\nv 0.2 {top} -0.2\nv 0.2 {top} 0.2\nv -0.2 {top} 0.2
v 0 1 0
f 1 3 2\nf 1 4 3\nf 9 11 10\nf 9 12 11\nf 5 6 10\nf 5 10 9\nf 8 12 11\nf 8 11 7
f 5 9 12\nf 5 12 8\nf 6 7 11\nf 6 11 10
"""
OBJ_SPEC = dict(TINY, scenes=["box.obj"],
                cameras=[{"eye": [0, 0.8, 2], "target": [0, 0.2, 0], "yfov_deg": 50}],
                lights=[{"type": "spot", "position": [0, 0.9, 0.5], "target": [0, 0, 0],
                         "intensity": 3, "outer_deg": 60}])


def test_a_scene_file_edited_in_place_is_a_changed_job(tmp_path, capsys):
    """The job key names a scene by its path: after the box was edited, a rerun said "1
    already done" and kept the old box's image. Now the manifest records the file's sha256,
    a rerun is refused as rendered otherwise, and --update renders the new box."""
    (tmp_path / "box.obj").write_text(OBJ.format(top=0.3))
    path, out = spec_file(tmp_path, OBJ_SPEC), tmp_path / "out"
    assert run_batch(path, out, progress=False).done == 1
    (record,), _ = read_records(out / "manifest.jsonl")
    assert len(record["scene_sha256"]) == 64
    image = out / record["job"] / "image.png"
    before = image.read_bytes()
    (tmp_path / "box.obj").write_text(OBJ.format(top=0.6))
    code = main(["batch", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "1 job(s) rendered otherwise" in err and "scene file" in err, err
    result = run_batch(path, out, progress=False, update=True)
    assert (result.done, result.skipped) == (1, 0)
    assert image.read_bytes() != before


def test_a_scene_file_changed_mid_batch_fails_its_jobs(tmp_path):
    """The file changes after the batch drew its jobs and before a worker loads it: its jobs
    fail in one line each instead of rendering other content than their lines record."""
    from wgpu_il.batch import expand_jobs, parse_spec

    (tmp_path / "box.obj").write_text(OBJ.format(top=0.3))
    jobs = expand_jobs(parse_spec(OBJ_SPEC, tmp_path))
    (tmp_path / "box.obj").write_text(OBJ.format(top=0.6))
    records = []
    engines.run_inline(jobs, tmp_path / "out", tmp_path, records.append)
    assert [r["status"] for r in records] == ["failed"]
    assert "scene file box.obj changed since the batch began" in records[0]["error"]


# ----------------------------------------------------------------------------- outputs


def test_an_output_no_frame_has_is_refused_with_the_spec(tmp_path, capsys):
    """'gbuffer.normals' (a typo) rendered and failed every job of the batch, each with the
    frame's list of buffers; now the spec is refused at once, naming the near name. A name
    only some frames have (emissive.blocked_lowres, grid.occupancy, il.temporal) is still
    the jobs' to check (a job that lacks it fails alone)."""
    from wgpu_il.batch import SpecError, parse_spec

    code = main(["batch", str(spec_file(tmp_path, dict(TINY, outputs=["image", "gbuffer.normals"]))),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and "output 'gbuffer.normals' is no buffer of any frame (did you mean " \
        "'gbuffer.normal'?)" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SpecError, match="no buffer of any frame"):
        parse_spec(dict(TINY, outputs=[".."]), tmp_path)
    spec = parse_spec(dict(TINY, outputs=["emissive.blocked_lowres", "grid.occupancy",
                                          "il.temporal", "lightmap.occupancy", "rsm.flux"]),
                      tmp_path)
    assert len(spec.outputs) == 5


# ----------------------------------------------------------------------------- spec text


def test_a_key_given_twice_or_a_sweep_value_listed_twice_is_refused(tmp_path):
    """JSON and PyYAML keep the last of two equal keys without a word: a second "sweep" or
    "seed" further down replaced the first. A sweep value listed twice made jobs that render
    the same files again under other ids. A YAML merge key's values may still be overridden."""
    from wgpu_il.batch import SpecError, load_spec, parse_spec

    text = json.dumps(TINY)[:-1] + ', "seed": 4}'
    (tmp_path / "twice.json").write_text(text)
    with pytest.raises(SpecError, match=r"twice\.json: key 'seed' is given twice in one "
                                        r"mapping \(only the last would count\): keep one"):
        load_spec(tmp_path / "twice.json")
    with pytest.raises(SpecError, match=r"sweep 'exposure' lists 1 more than once"):
        parse_spec(dict(TINY, sweep={"exposure": [1, 2, 1]}), tmp_path)
    pytest.importorskip("yaml")
    (tmp_path / "twice.yaml").write_text(
        "scenes: [cornell]\noutputs: [image]\nsettings: {width: 32, height: 32}\n"
        "settings:\n  width: 16\n")
    with pytest.raises(SpecError, match=r"twice\.yaml: line 4: key 'settings' is given twice"):
        load_spec(tmp_path / "twice.yaml")
    (tmp_path / "merge.yaml").write_text(
        "name: &size {width: 32, height: 32}\nscenes: [cornell]\noutputs: [image]\n"
        "settings:\n  <<: *size\n  height: 16\n  rsm_size: 32\n  kernel: 5\n")
    assert load_spec(tmp_path / "merge.yaml").settings == {"width": 32, "height": 16,
                                                           "rsm_size": 32, "kernel": 5}


# ----------------------------------------------------------------------------- manifest


def test_an_installed_package_records_its_version_not_a_surrounding_repository(tmp_path):
    """wgpu_il installed in a project's .venv inside a git repository: `git describe` run in
    site-packages named that project's commit as the renderer's revision."""
    import subprocess

    from wgpu_il import __version__
    from wgpu_il.batch.manifest import revision

    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t",
                    "commit", "-q", "--allow-empty", "-m", "a project"], check=True)
    site = tmp_path / ".venv" / "lib" / "site-packages"
    (site / "wgpu_il").mkdir(parents=True)
    assert revision(site) == f"wgpu_il {__version__}"
    assert revision() not in ("", None)  # this source tree: its git describe


# ----------------------------------------------------------------------------- progress


class _ClosedPipe:
    """stderr whose reader has gone (`wgpu-il batch ... 2>&1 | head`)."""

    def isatty(self):
        return False

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")


def test_progress_into_a_closed_pipe_does_not_end_the_batch(monkeypatch, tmp_path):
    """The first progress or failure line into a pipe nobody reads raised BrokenPipeError,
    which ended the batch (the CLI then exited 0, as for `bench | head`) with jobs left
    unrendered: 387 of 400 in the run that found it. The batch now finishes without its log."""
    spec = dict(TINY, outputs=["image", "shadow.blocked"], sweep={"shadows": ["off", "grid"]})
    monkeypatch.setattr("sys.stderr", _ClosedPipe())
    result = run_batch(spec_file(tmp_path, spec), tmp_path / "out", progress=True)
    monkeypatch.undo()
    assert (result.done, result.failed) == (6, 6)  # the "off" jobs lack shadow.blocked
    records, _ = read_records(tmp_path / "out" / "manifest.jsonl")
    assert len(records) == 12


def test_a_spec_not_in_utf8_a_bom_or_a_folder_is_one_line(tmp_path):
    """Latin-1 bytes were 'internal error: UnicodeDecodeError'; a UTF-8 byte-order mark (as
    Windows editors write) was refused as invalid JSON; a folder given as the spec 'did not
    exist'."""
    from wgpu_il.batch import SpecError, load_spec

    (tmp_path / "latin1.json").write_bytes(json.dumps(dict(TINY, name="café"), ensure_ascii=False).encode("latin-1"))
    with pytest.raises(SpecError, match=r"latin1\.json: not UTF-8 text \(byte 0xe9 at offset "
                                        r"\d+\): save the spec as UTF-8"):
        load_spec(tmp_path / "latin1.json")
    (tmp_path / "bom.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(TINY).encode())
    assert load_spec(tmp_path / "bom.json").scenes == ["cornell"]
    with pytest.raises(SpecError, match=r"batch spec .* is not a file"):
        load_spec(tmp_path)


def test_resuming_with_another_revision_says_the_dataset_mixes_renderers(monkeypatch, tmp_path,
                                                                      capsys):
    """Half a batch rendered by one wgpu_il revision, the rest after an upgrade: the job keys
    match, so the batch resumed without a word and the folder mixed two renderers."""
    path, out = spec_file(tmp_path), tmp_path / "out"
    monkeypatch.setenv("WGPU_IL_REVISION", "v1")
    run_batch(path, out, progress=False, limit=2)
    monkeypatch.setenv("WGPU_IL_REVISION", "v2")
    assert main(["batch", str(path), "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert ("wgpu-il: warning: the dataset's done jobs were rendered by other wgpu_il "
            "revisions (2 by v1); the 4 job(s) left render with v2") in err, err
    # nothing left: no warning (through main: run_batch's warnings do not reach stderr)
    assert main(["batch", str(path), "--out", str(out), "--no-progress"]) == 0
    out_text, err = capsys.readouterr()
    assert "0 rendered, 6 already done" in out_text + err and "revisions" not in err, err


def test_done_jobs_that_render_again_are_no_other_revisions(monkeypatch, tmp_path, capsys):
    """A done job of another revision whose files are gone (or that --update renders again)
    is rendered by this one: the warning counted it as kept, saying the folder mixes two
    renderers when every file would be this revision's."""
    path, out = spec_file(tmp_path), tmp_path / "out"
    monkeypatch.setenv("WGPU_IL_REVISION", "v1")
    run_batch(path, out, progress=False, limit=2)
    for record in read_records(out / "manifest.jsonl")[0]:
        (out / record["job"] / "image.png").unlink()
    monkeypatch.setenv("WGPU_IL_REVISION", "v2")
    assert main(["batch", str(path), "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "revisions" not in err, err
    assert run_batch(path, out, progress=False).skipped == 6  # all six are v2's now


def test_a_scene_file_with_a_long_name_gets_ids_a_folder_can_have(tmp_path):
    """A scene file named with 245 characters (a valid file name): its jobs' ids, folder
    names, passed 255 bytes and the batch ended in 'internal error: OSError: [Errno 36] File
    name too long'. The label is cut to what the id leaves."""
    name = "r" * 245 + ".obj"
    (tmp_path / name).write_text(OBJ.format(top=0.3))
    path, out = spec_file(tmp_path, dict(OBJ_SPEC, scenes=[name])), tmp_path / "out"
    assert run_batch(path, out, progress=False).done == 1
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    assert len(folder.name) <= 255 and folder.name.startswith("00000_rrrr")
    assert (folder / "image.png").is_file()


def test_hand_edited_manifest_lines_are_no_internal_error(tmp_path):
    """A line whose job id is a list was 'internal error: TypeError: unhashable type': it is
    no line of ours, refused in one line with the file untouched. A line whose file entry is a
    number, matching a job's key, was 'AttributeError: 'int' object has no attribute 'get'':
    it is no proof that the job is done (it renders again), and --update copes with a line's
    odd fields."""
    path, out = spec_file(tmp_path), tmp_path / "out"
    run_batch(path, out, progress=False)
    manifest = out / "manifest.jsonl"
    good = manifest.read_text()
    manifest.write_text(good + json.dumps({"job": ["a"], "status": "done"}) + "\n")
    with pytest.raises(io.OutputError, match=r"has 1 line\(s\) that are no batch record "
                                             r"\(line 7 first\)"):
        run_batch(path, out, progress=False)
    first = json.loads(good.splitlines()[0])
    odd = [dict(first, files={name: 5 for name in first["files"]}),
           dict(first, job="zz", files=7, outputs=[[1]])]
    manifest.write_text(good + "".join(json.dumps(r) + "\n" for r in odd))
    with pytest.raises(WgpuIlError, match="zz") as raised:
        run_batch(path, out, progress=False)
    assert "holds the dataset of another spec" in str(raised.value)
    result = run_batch(path, out, progress=False, update=True)
    assert (result.done, result.skipped) == (1, 5)


def test_another_tools_manifest_in_the_folder_is_never_rewritten(tmp_path, capsys):
    """--out at a folder holding another tool's manifest.jsonl: its lines, no batch records,
    were dropped as "cut short" (the file rewritten without them, and the batch's own lines
    appended). Refused in one line; the file stays as it was. A last line cut short by a kill
    (no newline after it) is still dropped."""
    out = tmp_path / "photos"
    out.mkdir()
    theirs = '{"name": "a.jpg", "label": 3}\n{"name": "b.jpg", "label": 1}\n'
    (out / "manifest.jsonl").write_text(theirs)
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "has 2 line(s) that are no batch record (line 1 first)" in err, err
    assert (out / "manifest.jsonl").read_text() == theirs
    assert not [p for p in out.iterdir() if p.is_dir()]


def test_a_gltf_scene_digest_covers_the_buffers_it_names(tmp_path):
    """A .gltf's geometry is in the .bin its URI names (percent-encoded): editing the .bin
    alone changes the scene's digest, as editing the .gltf does."""
    from wgpu_il.batch.spec import scene_digest

    (tmp_path / "my buf.bin").write_bytes(b"\0" * 12)
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": "my%20buf.bin", "byteLength": 12}]}
    (tmp_path / "s.gltf").write_text(json.dumps(doc))
    before = scene_digest("s.gltf", tmp_path)
    (tmp_path / "my buf.bin").write_bytes(b"\0" * 11 + b"\1")
    assert scene_digest("s.gltf", tmp_path) != before
    assert scene_digest("cornell", tmp_path) is None


def test_a_glb_scene_digest_covers_the_files_its_uris_name(tmp_path):
    """A .glb may keep buffers past the first, and images, in files its URIs name (glTF 4.4):
    only a .gltf's were followed, so a .glb's external texture edited in place left its jobs
    "done". A .glb naming no file keeps the digest of its bytes alone."""
    import hashlib
    import struct

    from wgpu_il.batch.spec import scene_digest

    def glb(doc) -> bytes:
        text = json.dumps(doc).encode()
        text += b" " * (-len(text) % 4)
        body = struct.pack("<II", len(text), 0x4E4F534A) + text
        return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body

    (tmp_path / "plain.glb").write_bytes(glb({"asset": {"version": "2.0"}}))
    assert scene_digest("plain.glb", tmp_path) == hashlib.sha256(
        (tmp_path / "plain.glb").read_bytes()).hexdigest()
    (tmp_path / "wood.png").write_bytes(b"one")
    (tmp_path / "s.glb").write_bytes(glb({"asset": {"version": "2.0"},
                                          "images": [{"uri": "wood.png"}]}))
    before = scene_digest("s.glb", tmp_path)
    (tmp_path / "wood.png").write_bytes(b"two")
    assert scene_digest("s.glb", tmp_path) != before
    # a .gltf saved with a byte-order mark, read by the same reader: its files are followed
    (tmp_path / "bom.gltf").write_bytes(b"\xef\xbb\xbf" + json.dumps(
        {"asset": {"version": "2.0"}, "images": [{"uri": "wood.png"}]}).encode())
    before = scene_digest("bom.gltf", tmp_path)
    (tmp_path / "wood.png").write_bytes(b"three")
    assert scene_digest("bom.gltf", tmp_path) != before


def test_an_obj_scene_digest_covers_its_mtl_and_textures(tmp_path):
    """An .obj's colours and textures are in the .mtl and the images its map_* lines name:
    editing either in place left the digest (the .obj's bytes alone) as it was, so a rerun
    kept the old colours' images as "done". They are followed as the OBJ loader resolves
    them (a map_ line's last word, after its options; a name with a space); an .obj naming
    no .mtl keeps the digest of its bytes alone, as datasets recorded it."""
    import hashlib

    from PIL import Image

    from wgpu_il.batch.spec import scene_digest

    (tmp_path / "plain.obj").write_text(OBJ.format(top=0.3))
    assert scene_digest("plain.obj", tmp_path) == hashlib.sha256(
        (tmp_path / "plain.obj").read_bytes()).hexdigest()
    (tmp_path / "tex").mkdir()
    Image.new("RGB", (2, 2), (200, 10, 10)).save(tmp_path / "tex" / "wood 1.png")
    (tmp_path / "my box.mtl").write_text("newmtl m\nKd 0.8 0.8 0.8\n"
                                         "map_Kd -s 1 1 1 tex/wood%201.png\n")
    (tmp_path / "box.obj").write_text("mtllib my box.mtl\nusemtl m\n" + OBJ.format(top=0.3))
    digests = [scene_digest("box.obj", tmp_path)]
    (tmp_path / "my box.mtl").write_text("newmtl m\nKd 0.2 0.8 0.8\n"
                                         "map_Kd -s 1 1 1 tex/wood%201.png\n")
    digests.append(scene_digest("box.obj", tmp_path))
    Image.new("RGB", (2, 2), (10, 200, 10)).save(tmp_path / "tex" / "wood 1.png")
    digests.append(scene_digest("box.obj", tmp_path))
    assert len(set(digests)) == 3, digests
    # a texture gone or outside the folder: the digest is still made (the loader says why)
    (tmp_path / "my box.mtl").write_text("newmtl m\nmap_Kd ../outside.png\nmap_Ks gone.png\n")
    assert len(scene_digest("box.obj", tmp_path)) == 64


def test_an_mtl_edited_in_place_is_a_changed_job(tmp_path, capsys):
    """The batch end to end: the box's .mtl colour edited in place, a rerun said "1 already
    done" and kept the old colour's image; it is refused as rendered otherwise, and --update
    renders the new colour."""
    (tmp_path / "box.mtl").write_text("newmtl m\nKd 0.8 0.8 0.8\n")
    (tmp_path / "box.obj").write_text("mtllib box.mtl\nusemtl m\n" + OBJ.format(top=0.3))
    path, out = spec_file(tmp_path, OBJ_SPEC), tmp_path / "out"
    assert run_batch(path, out, progress=False).done == 1
    (tmp_path / "box.mtl").write_text("newmtl m\nKd 0.8 0.1 0.1\n")
    code = main(["batch", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "1 job(s) rendered otherwise" in err, err
    assert run_batch(path, out, progress=False, update=True).done == 1


# ----------------------------------------------------------------------------- Ray


def test_a_ray_address_nothing_listens_at_is_one_line_at_once(tmp_path):
    """--ray HOST:PORT with no cluster there: ray.init waited past 2 minutes, printing Ray's
    multi-line retry logs; now one line within seconds."""
    import socket

    pytest.importorskip("ray")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once closed: nothing listens there
    t0 = time.perf_counter()
    with pytest.raises(WgpuIlError, match=rf"cannot reach the Ray cluster at 127\.0\.0\.1:{port} "
                                          r"\(connection refused\): start it with `ray start"):
        run_batch(spec_file(tmp_path), tmp_path / "out", ray=True,
                  ray_address=f"127.0.0.1:{port}", progress=False)
    assert time.perf_counter() - t0 < 30


@pytest.mark.parametrize("address", ["127.0.0.1", "127.0.0.1:abc", ":6379"])
def test_a_ray_address_ray_cannot_parse_is_one_line(tmp_path, capsys, address):
    """--ray 127.0.0.1 (no port), a port that is no number, no host: Ray's ValueError
    ("Invalid address format: 127.0.0.1") was an internal error."""
    pytest.importorskip("ray")
    code = main(["batch", str(spec_file(tmp_path)), "--out", str(tmp_path / "out"), "--ray",
                 address, "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert f"--ray {address!r} is no Ray address (" in err, err
    assert "give HOST:PORT (e.g. 10.0.0.1:6379), ray://HOST:PORT or auto" in err, err


def test_yaml_reads_off_and_no_as_text_as_json_would(tmp_path):
    """(And 010 as ten.) The docs' sweep `shadows: ["off", "grid"]` written as YAML (`shadows: [off, grid]`):
    YAML 1.1 read `off` as false, refused as "shadows must be one of [...], got False".
    true/false stay booleans; PyYAML's own loader is left as it is."""
    yaml = pytest.importorskip("yaml")
    from wgpu_il.batch import load_spec

    (tmp_path / "s.yaml").write_text(
        "name: no\nscenes: [cornell]\noutputs: [image]\nsettings: {width: 32, height: 32,"
        " rsm_size: 32, kernel: 5, bvh_refit: true}\nsweep:\n  shadows: [off, grid]\n")
    spec = load_spec(tmp_path / "s.yaml")
    assert spec.sweep == {"shadows": ["off", "grid"]}
    assert spec.settings["bvh_refit"] is True
    assert yaml.safe_load("a: off") == {"a": False}
    # integers as written: YAML 1.1 made `seed: 010` octal 8 and `seed: 1:30` base-60 90
    (tmp_path / "seed.yaml").write_text("seed: 010\nscenes: [cornell]\noutputs: [image]\n")
    assert load_spec(tmp_path / "seed.yaml").seed == 10


@pytest.mark.parametrize("line, where, number", [
    ("seed: 1:30", "seed", "90"),
    ("settings: {exposure: 1:30.5}", "settings.exposure", "90.5"),
    ("lights: [{type: point, position: [0, 0.5, 0], intensity: 1:30.5}]",
     "lights[0].intensity", "90.5"),
    ("sweep: {kernel: [5, 1:05]}", "sweep.kernel[1]", "65")])
def test_yaml_base60_numbers_are_one_line_naming_them(tmp_path, capsys, line, where, number):
    """YAML 1.1's base-60 numbers: PyYAML's float resolver read `intensity: 1:30.5` as 90.5,
    silently another light than a YAML 1.2 reader sees, and `seed: 1:30` was text refused as
    "'seed' must be a non-negative integer, got '1:30'" without saying why it is text. One
    line names the key, the line, how it is read and what to write; quoted, or in the free
    text `name`, it stays text."""
    pytest.importorskip("yaml")
    from wgpu_il.batch import SpecError, load_spec

    spec = tmp_path / "s.yaml"
    spec.write_text(f"name: run at 12:30\nscenes: [cornell]\noutputs: [image]\n{line}\n")
    value = line.rsplit(" ", 1)[1].strip("]}")
    message = (f"line 4: {where}: {value} is read as YAML 1.2, where it is text, not YAML 1.1's "
               f"base-60 number {number}; write {number} for that number, or quote it "
               f"('{value}') where text is meant")
    with pytest.raises(SpecError) as raised:
        load_spec(spec)
    assert str(raised.value) == f"{spec}: {message}"
    assert main(["batch", str(spec), "--out", str(tmp_path / "out")]) == 1
    assert capsys.readouterr().err == f"wgpu-il: error: {spec}: {message}\n"
    spec.write_text("name: 12:30\nscenes: [cornell]\noutputs: [image]\n")
    assert load_spec(spec).seed == 0


def test_a_scene_cameras_other_aspect_names_the_specs_size(tmp_path, capsys):
    """A glTF camera of aspectRatio 2 in a 32×24 batch: the renderer's line named only
    Renderer.resize, which a batch user has no hand on; it names the spec's width and height."""
    from wgpu_il import load_scene
    from wgpu_il.scene import Camera
    from wgpu_il.scenes.export import export_gltf

    scene = load_scene("cornell")
    scene.cameras = [Camera(scene.camera.world_from_camera, scene.camera.yfov, aspect=2.0)]
    export_gltf(scene, tmp_path / "wide.gltf")
    spec = spec_file(tmp_path, {"scenes": ["wide.gltf"], "cameras": ["scene"],
                                "lights": ["scene"], "outputs": ["image"],
                                "settings": {"width": 32, "height": 24, "rsm_size": 32,
                                             "kernel": 3, "il": "off"}})
    assert main(["batch", str(spec), "--out", str(tmp_path / "ds")]) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "aspect" in line]
    assert said == ["wgpu-il: warning: the camera's aspect 2 is not the image's 32×24 (1.333): "
                    "the image keeps the camera's vertical field of view and shows less at the "
                    "sides than the camera frames; a 48×24 image frames it as the camera does "
                    "(Renderer.resize; in a batch spec, its width and height)"], said


# ----------------------------------------------------------------------------- output kinds


def test_the_display_buffer_never_becomes_an_exr_of_0_to_255(tmp_path, capsys, monkeypatch):
    """`display` is the 8-bit sRGB display image (rgba8unorm): as display:exr in a batch, or
    `wgpu-il render --buffer display -o d.exr`, it was written as floats 0–255, which every EXR
    reader takes as linear radiance (white 255 times too bright, sRGB-encoded). Refused in one
    line naming what to write: with the spec (before anything renders), before the render on
    the command line, and by io.save itself (no file left). What each kind becomes instead,
    read back: display:npy its own 8-bit values (image.png's pixels, with alpha), hdr:exr and
    color:exr linear float32 radiance (the same pixels)."""
    import imageio.v3 as iio
    import numpy as np
    import OpenEXR

    from wgpu_il.batch import SpecError, load_spec
    from wgpu_il.renderer import Renderer

    spec = dict(TINY, cameras=[TINY["cameras"][0] | {"count": 1}], lights=["scene"])
    with pytest.raises(SpecError, match=r"output 'display:exr': display is the 8-bit sRGB "
                                        r"display image .* write display:npy"):
        load_spec(spec_file(tmp_path, dict(spec, outputs=["image", "display:exr"])))

    def no_render(*args, **kw):
        raise AssertionError("rendered before the output was checked")

    with monkeypatch.context() as m:
        m.setattr(Renderer, "__init__", no_render)
        code = main(["render", "cornell", "--width", "32", "--height", "24", "--buffer",
                     "display", "-o", str(tmp_path / "d.exr")])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("wgpu-il: error: --buffer display is the 8-bit sRGB "
                                        "display image") and "--buffer hdr" in err, err
    assert err.count("\n") == 1 and not (tmp_path / "d.exr").exists()
    with pytest.raises(WgpuIlError, match=r"8-bit data such as the display image"):
        io.save(tmp_path / "d.exr", np.full((4, 5, 4), 255, np.uint8))
    assert list(tmp_path.glob("*d.exr*")) == []

    out = tmp_path / "out"
    outputs = ["image", "display:npy", "hdr:exr", "color:exr"]
    assert run_batch(spec_file(tmp_path, dict(spec, outputs=outputs)), out,
                     progress=False).done == 1
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    image = iio.imread(folder / "image.png")
    display = np.load(folder / "display.npy")
    assert display.dtype == np.uint8 and display.shape == (32, 32, 4)
    np.testing.assert_array_equal(display[..., :3], image)
    with OpenEXR.File(str(folder / "hdr.exr")) as f:
        hdr = f.channels()["RGBA"].pixels
    with OpenEXR.File(str(folder / "color.exr")) as f:
        color = f.channels()["RGB"].pixels
    assert hdr.dtype == color.dtype == np.float32
    np.testing.assert_array_equal(hdr[..., :3], color)
    assert 0 < color.max() < 50  # radiance, not 0–255 display values


def test_a_worker_process_warning_is_one_line_said_once(tmp_path, capfd):
    """A warning raised in a worker process (the scene's load warnings, an output replaced
    over a hard link) went to its stderr as Python's two lines with a source line, once per
    worker, the load warnings after the batch process had said them already. Now each worker
    sends it to the batch process, which says each distinct one once, as `wgpu-il: warning:`."""
    import os

    (tmp_path / "box.obj").write_text("mtllib gone.mtl\n" + OBJ.format(top=0.3))
    spec = dict(OBJ_SPEC, sweep={"shadows": ["off", "grid"]})
    path, out = spec_file(tmp_path, spec), tmp_path / "out"
    assert main(["batch", str(path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    err = capfd.readouterr().err
    said = [line for line in err.splitlines() if "gone.mtl" in line]
    assert said == [f"wgpu-il: warning: box.obj: mtllib refers to 'gone.mtl', which does not "
                    f"exist (looked for {tmp_path / 'gone.mtl'})"], err
    assert "UserWarning" not in err
    # rendered again over files that have another name too: the writer threads' warning,
    # once a run although each worker warns of its own first such file
    jobs = [r["job"] for r in read_records(out / "manifest.jsonl")[0]]
    for k, job in enumerate(jobs):
        os.link(out / job / "image.png", tmp_path / f"kept{k}.png")
    (out / "manifest.jsonl").unlink()
    assert main(["batch", str(path), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    err = capfd.readouterr().err
    said = [line for line in err.splitlines() if "hard link" in line]
    assert len(said) == 1 and said[0].endswith(
        "/image.png has 1 other hard link(s): it is replaced by a new file (written whole, "
        "then renamed into place), and the other names keep the old content; said once, for "
        "every file this run replaces"), err
    assert "UserWarning" not in err


def test_a_scene_path_written_from_the_current_folder_names_the_one_to_write(tmp_path,
                                                                             monkeypatch, capsys):
    """Scene paths are read from the spec's folder: `wgpu-il batch specs/s.json` naming
    `models/box.obj` (a path from the current folder) said "scene file 'specs/models/box.obj'
    does not exist", not why it looked there nor what to write."""
    (tmp_path / "models").mkdir()
    (tmp_path / "specs").mkdir()
    (tmp_path / "models" / "box.obj").write_text(OBJ.format(top=0.3))
    spec_file(tmp_path / "specs", dict(OBJ_SPEC, scenes=["models/box.obj"]), "s.json")
    spec_file(tmp_path / "specs", dict(OBJ_SPEC, scenes=["nowhere/box.obj"]), "t.json")
    monkeypatch.chdir(tmp_path)
    assert main(["batch", "specs/s.json", "--out", "out", "--no-progress"]) == 1
    assert capsys.readouterr().err == (
        "wgpu-il: error: scenes[0] 'models/box.obj': no such file in specs, the spec's folder, "
        "which relative scene paths are read from; models/box.obj from the current folder "
        "exists: write it as '../models/box.obj' (from the spec's folder) or as an absolute "
        "path\n")
    assert main(["batch", "specs/t.json", "--out", "out", "--no-progress"]) == 1
    assert capsys.readouterr().err == (
        "wgpu-il: error: scenes[0] 'nowhere/box.obj': no such file in specs, the spec's "
        "folder, which relative scene paths are read from\n")
    assert not (tmp_path / "out").exists()
    # `~` is a shell's: nothing expands it in a spec
    monkeypatch.setenv("HOME", str(tmp_path))
    spec_file(tmp_path / "specs", dict(OBJ_SPEC, scenes=["~/models/box.obj"]), "u.json")
    assert main(["batch", "specs/u.json", "--out", "out", "--no-progress"]) == 1
    assert capsys.readouterr().err.endswith(
        "which relative scene paths are read from; a spec's paths are not expanded as a "
        f"shell's (~ is no home folder here): write '{tmp_path / 'models' / 'box.obj'}'\n")
    spec_file(tmp_path / "specs", dict(OBJ_SPEC, scenes=["../models/box.obj"]), "s.json")
    assert main(["batch", "specs/s.json", "--out", "out", "--no-progress"]) == 0


def test_a_manifest_rewrite_killed_midway_leaves_no_temporary_behind(tmp_path):
    """A kill during the manifest's atomic rewrite (dropping a cut-off line, or --update's
    keep_only) left `.manifest.jsonl.XXXXXXXX.jsonl`, as big as the manifest, which no later
    run removed. The next run removes it (it holds the folder's lock: no live writer owns
    one); a file of the user's such as `.manifest.jsonl.bak` stays."""
    path, out = spec_file(tmp_path), tmp_path / "out"
    out.mkdir()
    stale, kept = out / ".manifest.jsonl.k2j4_x9q.jsonl", out / ".manifest.jsonl.bak"
    stale.write_text('{"job": "00000_cornell_c0_l0_s0"}\n' * 1000)
    kept.write_text("mine\n")
    assert run_batch(path, out, progress=False, limit=1).done == 1
    assert not stale.exists() and kept.read_text() == "mine\n"


@pytest.mark.parametrize("scenes, says", [
    (["cornell", "occluder", "cornell"], "scenes[2] 'cornell' is scenes[0] 'cornell' again"),
    (["box.obj", "./box.obj"], "scenes[1] './box.obj' is scenes[0] 'box.obj' again")])
def test_a_scene_listed_twice_is_refused_as_a_sweep_value_is(tmp_path, scenes, says):
    """`scenes: ["cornell", "cornell"]` (or one file written two ways) with the scene's own
    camera and light: every job of the copy rendered the first's images again under another
    id, as a sweep value listed twice did before it was refused."""
    from wgpu_il.batch import SpecError, load_spec

    (tmp_path / "box.obj").write_text(OBJ.format(top=0.3))
    with pytest.raises(SpecError, match=re.escape(says) + r": each of its jobs would render "
                                                          r"the same scene again"):
        load_spec(spec_file(tmp_path, {"scenes": scenes, "outputs": ["image"]}))
    assert load_spec(spec_file(tmp_path, {"scenes": ["atrium", "atrium:4"],
                                          "outputs": ["image"]})).scenes == ["atrium", "atrium:4"]


def test_yaml_aliases_that_make_a_spec_endless_are_one_line_at_once(tmp_path):
    """`kernel: &r [*r]` (a list inside itself) was "internal error: ValueError: Circular
    reference detected"; forty levels of `&b [*a, *a]` under `sweep` (2⁴⁰ values from a 1 KB
    file) were a batch that never started. Both are one line within a second or so; an alias
    used twice, as aliases are meant to be, is read as written."""
    pytest.importorskip("yaml")
    from wgpu_il.batch import SpecError, load_spec

    head = "scenes: [cornell]\noutputs: [image]\n"
    spec = tmp_path / "s.yaml"
    spec.write_text(head + "sweep:\n  kernel: &r [3, *r]\n")
    with pytest.raises(SpecError, match="a YAML alias .* puts a list or mapping inside itself"):
        load_spec(spec)
    levels = "".join(f"  a{i}: &a{i} [*a{i - 1}, *a{i - 1}]\n" for i in range(1, 40))
    spec.write_text(head + "name:\n  a0: &a0 [3, 5]\n" + levels + "sweep:\n  kernel: *a39\n")
    t0 = time.perf_counter()
    with pytest.raises(SpecError, match=r"stand for more than 10,000,000 values"):
        load_spec(spec)
    assert time.perf_counter() - t0 < 5
    spec.write_text("scenes: &s [cornell]\nname: *s\noutputs: [image]\n"
                    "settings: {width: 32, height: 32, rsm_size: 32, kernel: 5}\n"
                    "lights: [&l {type: point, position: [0, 0.5, 0]}, {group: [*l, *l]}]\n")
    loaded = load_spec(spec)
    assert loaded.scenes == ["cornell"] and len(loaded.lights) == 2


def test_batch_takes_minus_o_as_render_and_animate_do(tmp_path, capsys):
    """`wgpu-il batch spec.json -o set` (-o as every other command writes its output) was
    "the following arguments are required: --out", the -o given not named."""
    out = tmp_path / "set"
    assert main(["batch", str(spec_file(tmp_path)), "-o", str(out), "--limit", "1",
                 "--no-progress"]) == 0, capsys.readouterr().err
    assert len(read_records(out / "manifest.jsonl")[0]) == 1


@pytest.mark.parametrize("line, says", [
    ("sweep: {exposure: [!!binary aGVsbG8=]}",
     "sweep.exposure[0]: b'hello' is a YAML bytes, which no spec value is"),
    ("sweep: {exposure: [0, !!set {a}]}", "sweep.exposure[1]: {'a'} is a YAML set"),
    ("settings: {1: 2, width: 32}", "settings: the key 1 is not text"),
    ("settings: {exposure: !!timestamp 2001-12-14}",
     "settings.exposure: datetime.date(2001, 12, 14) is a YAML date")])
def test_yaml_values_no_json_spec_could_hold_are_one_line(tmp_path, line, says):
    """PyYAML's explicit tags and number keys: in a sweep they were "internal error:
    TypeError: Object of type bytes is not JSON serializable", a number key beside a text one
    "'<' not supported between instances of 'str' and 'int'". A plain `2001-12-14` is text,
    as YAML 1.2 reads it (a YAML 1.1 date in a sweep was that internal error too)."""
    pytest.importorskip("yaml")
    from wgpu_il.batch import SpecError, load_spec

    spec = tmp_path / "s.yaml"
    spec.write_text(f"scenes: [cornell]\noutputs: [image]\n{line}\n")
    with pytest.raises(SpecError, match=re.escape(f"{spec}: {says}")):
        load_spec(spec)
    spec.write_text("scenes: [cornell]\noutputs: [image]\nsweep: {exposure: [2001-12-14]}\n")
    with pytest.raises(SpecError, match="exposure must be a number, got '2001-12-14'"):
        load_spec(spec)


def test_watching_for_gpu_errors_leaves_the_callers_logging_alone():
    """The batch's GPU-error handler was on the root logger: a handler there ends logging's
    last resort for every logger, so after run_batch from Python (or in a worker process) an
    unconfigured `logging.getLogger(...).error(...)` of the caller's printed nothing. (In a
    subprocess: pytest's own handlers on the root logger would hide it here.)"""
    import subprocess
    import sys

    code = ("import logging\n"
            "from wgpu_il.batch import pipeline\n"
            "pipeline.watch_gpu_errors()\n"
            "logging.getLogger('users').error('still said')\n"
            "logging.getLogger('wgpu').error('a GPU error')\n"
            "assert pipeline.logged_gpu_errors == ['a GPU error'], pipeline.logged_gpu_errors\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1])))
    assert done.returncode == 0 and done.stderr.splitlines()[:1] == ["still said"], done.stderr


def test_a_gpu_error_wgpu_only_logs_fails_the_jobs_in_flight(tmp_path, monkeypatch, capsys):
    """wgpu logs (not raises) a GPU error it cannot pin on the call that caused it; `render`
    then refuses to write the frame (core.messages.check_gpu_errors), but the batch wrote the
    files of the frames in flight and recorded them done: images not to be trusted, kept by
    every rerun. They fail with the error (one line), the others are done, and a rerun
    renders the failed ones. Through run_batch from Python (no CLI session) and the CLI."""
    import logging

    from wgpu_il.frame.loop import FrameLoop

    real, logged = FrameLoop.collect, []

    def collect(self):
        frame = real(self)
        if not logged:
            logged.append(1)
            logging.getLogger("wgpu").error("Validation Error\nCaused by: buffer too large")
        return frame

    path, out = spec_file(tmp_path), tmp_path / "out"
    with monkeypatch.context() as m:
        m.setattr(FrameLoop, "collect", collect)
        result = run_batch(path, out, progress=False)
    records = read_records(out / "manifest.jsonl")[0]
    failed = [r for r in records if r["status"] == "failed"]
    assert 1 <= result.failed == len(failed) <= 2 and result.done == 6 - len(failed)
    assert {r["error"] for r in failed} == {
        "GpuError: the GPU reported an error while its frame was in flight, so its files are "
        "not written: Validation Error; Caused by: buffer too large"}
    assert all(not (out / r["job"] / "image.png").exists() for r in failed)
    assert run_batch(path, out, progress=False).done == len(failed)

    logged.clear()
    out2 = tmp_path / "out2"
    with monkeypatch.context() as m:
        m.setattr(FrameLoop, "collect", collect)
        assert main(["batch", str(path), "--out", str(out2), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "GPU reported an error while its frame was in flight" in err, err
