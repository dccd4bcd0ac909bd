"""Local worker processes (`--workers N`) finish a batch when a worker dies: the job it was
rendering goes to the workers left (an attempt; MAX_JOB_ATTEMPTS at most), the jobs queued
behind it go back uncounted, a replacement starts, and one warning names the dead process.

The first test kills a real rendering worker from outside with SIGKILL. The others run the real
worker processes, pipes and scheduler around a worker that renders nothing and SIGKILLs itself
on chosen jobs (tests/batch_fake_worker.py), since no honest input makes the renderer crash."""

import os
import re
import signal
import threading
import time
from pathlib import Path

import pytest
from batch_fake_worker import crashing_worker_main, write_plan
from test_batch import ORBIT, SPOTS, tree_digest, write_spec

from wgpu_il.batch import engines, expand_jobs, parse_spec, schedule
from wgpu_il.batch.manifest import read_records
from wgpu_il.batch.run import run_batch
from wgpu_il.cli import main

#: 3 orbit cameras × (the scene's light + 1 spot) = 6 jobs at 32²: a worker's first job is
#: its start-up (~5 s on 2 shared cores), each later one ~40 ms
TINY = {"seed": 3, "scenes": ["cornell"], "cameras": [dict(ORBIT, count=3)],
        "lights": ["scene", dict(SPOTS, count=1)],
        "settings": {"width": 32, "height": 32, "rsm_size": 32, "kernel": 5},
        "outputs": ["image", "direct"]}


def worker_processes(parent: int) -> list[int]:
    """Pids of `parent`'s multiprocessing spawn children (its batch workers; not the resource
    tracker, whose command line differs), from /proc."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:  # gone meanwhile
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])  # field 4, after the command's "(name)"
        if ppid == parent and b"spawn_main" in cmdline:
            pids.append(int(entry.name))
    return pids


def has_opened_vulkan(pid: int) -> bool:
    """A worker maps the Vulkan loader when its Renderer asks for an adapter, inside its first
    job (after it said "start"), not before."""
    try:
        return b"libvulkan" in Path(f"/proc/{pid}/maps").read_bytes()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="finds workers in /proc")
def test_a_worker_killed_mid_batch_hands_its_jobs_to_the_others(tmp_path, capsys):
    """`wgpu-il batch --workers 2`, and the first worker process seen opening its device (so
    inside its first job: killed then, its replacement starts while the other worker is
    still starting up, which keeps the test short) is SIGKILLed: one warning line names it,
    the job it was rendering renders again elsewhere (attempts 2), every job ends done, the
    manifest is whole and the files equal an uninterrupted in-process run's byte for byte."""
    spec, out = write_spec(tmp_path, TINY), tmp_path / "out"
    run_batch(spec, tmp_path / "straight", workers=1, progress=False)
    killed = []

    def kill_a_worker_in_its_first_job():
        deadline = time.monotonic() + 120
        # until the first record: the manifest itself is made before any job renders
        manifest = out / "manifest.jsonl"
        while time.monotonic() < deadline and not (manifest.is_file() and manifest.stat().st_size):
            for pid in worker_processes(os.getpid()):
                if has_opened_vulkan(pid):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.002)

    killer = threading.Thread(target=kill_a_worker_in_its_first_job)
    killer.start()
    try:
        code = main(["batch", str(spec), "--out", str(out), "--workers", "2", "--no-progress"])
    finally:
        killer.join()
    err = capsys.readouterr().err
    assert code == 0 and killed, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    warning = re.fullmatch(rf"wgpu-il: warning: worker process {killed[0]} died \(killed by "
                           r"SIGKILL\) (while rendering job (\S+)|before it started a job); a "
                           r"replacement starts: 2 worker process\(es\) at work", lines[0])
    assert warning, lines[0]
    records, bad = read_records(out / "manifest.jsonl")
    assert bad == 0 and len(records) == 6 and len({r["job"] for r in records}) == 6
    assert all(r["status"] == "done" and r["error"] is None for r in records)
    retried = {r["job"]: r for r in records if r["attempts"] != 1}
    if warning.group(2):  # killed mid-job (as meant, but a slow poll could miss): rendered again
        assert list(retried) == [warning.group(2)] and retried[warning.group(2)]["attempts"] == 2
        assert not retried[warning.group(2)]["worker"].endswith(f":{killed[0]}")
    else:
        assert not retried
    assert tree_digest(out) == tree_digest(tmp_path / "straight")  # no temporary left either


def six_jobs(tmp_path):
    return expand_jobs(parse_spec(TINY, tmp_path))


def run_crashing_workers(monkeypatch, tmp_path, workers=2, **plan) -> list[dict]:
    monkeypatch.setattr(engines, "worker_process_main", crashing_worker_main)
    write_plan(tmp_path, **plan)
    records = []
    engines.run_processes(six_jobs(tmp_path), tmp_path, tmp_path, records.append, workers,
                          [None] * workers)
    assert sorted(r["job"] for r in records) == sorted(j.id for j in six_jobs(tmp_path))
    return records


def test_a_job_that_kills_every_worker_fails_after_its_attempts(monkeypatch, tmp_path):
    """Job 0 kills each worker process that starts it: it fails after MAX_JOB_ATTEMPTS (3)
    with the count in its error, three replacements start (one warning each), and the other
    jobs, some queued behind job 0 on a dying worker, are done at their first attempt."""
    assert schedule.MAX_JOB_ATTEMPTS == 3
    with pytest.warns(UserWarning, match=r"worker process \d+ died \(killed by SIGKILL\) while "
                                         r"rendering job 00000_cornell") as caught:
        records = run_crashing_workers(monkeypatch, tmp_path, crash_on={0})
    assert len(caught) == 3
    by_index = {r["index"]: r for r in records}
    poisoned = by_index.pop(0)
    assert poisoned["status"] == "failed" and poisoned["attempts"] == 3
    assert re.fullmatch(r"worker process \d+ died \(killed by SIGKILL\) while rendering it "
                        r"\(after 3 attempts: each worker process that started it died or hung\)",
                        poisoned["error"]), poisoned["error"]
    assert all(r["status"] == "done" and r["attempts"] == 1 for r in by_index.values())
    pids = {str(w.message).split()[2] for w in caught}
    assert len(pids) == 3 and not pids & {r["worker"].split(":")[1] for r in by_index.values()}


def test_jobs_started_together_on_a_worker_that_dies_are_rendered_alone_after(monkeypatch,
                                                                              tmp_path):
    """A worker renders a job while the one before it is written, so it can die with two
    started: here job 0 kills every worker that starts it, and the one worker had started job
    1 beside it. Both count an attempt (one warning names both), then each is rendered alone:
    job 0 fails after its attempts (2 here, for a shorter test) and job 1, innocent, is done
    at its second (before that rule it was started beside job 0 again and failed with it);
    the others are done at their first."""
    monkeypatch.setattr(schedule, "MAX_JOB_ATTEMPTS", 2)
    with pytest.warns(UserWarning, match="died") as caught:
        records = run_crashing_workers(monkeypatch, tmp_path, workers=1, crash_on={0},
                                       overlap=True)
    assert len(caught) == 2
    assert re.search(r"while rendering job 00000_\S+ and 00001_\S+; a replacement",
                     str(caught[0].message)), caught[0].message
    assert all(re.search(r"while rendering job 00000_\S+; a replacement", str(w.message))
               for w in caught[1:]), [str(w.message) for w in caught]
    by_index = {r["index"]: r for r in records}
    assert by_index[0]["status"] == "failed" and by_index[0]["attempts"] == 2
    assert by_index[1]["status"] == "done" and by_index[1]["attempts"] == 2
    assert all(by_index[i]["status"] == "done" and by_index[i]["attempts"] == 1
               for i in range(2, 6))


def test_jobs_sent_to_a_worker_that_dies_before_starting_them_are_not_lost(monkeypatch,
                                                                           tmp_path):
    """A worker killed before it reads its first job (before: the jobs it had taken from the
    shared queue were lost, and the batch ended saying every worker process died): its jobs go
    back without counting an attempt and every job is done once."""
    with pytest.warns(UserWarning, match=r"died \(killed by SIGKILL\) before it started a job; "
                                         r"a replacement starts") as caught:
        records = run_crashing_workers(monkeypatch, tmp_path, die_before_first_job=True)
    assert len(caught) == 1
    assert all(r["status"] == "done" and r["attempts"] == 1 for r in records)


def test_with_every_worker_dead_the_jobs_left_fail_saying_so(monkeypatch, tmp_path):
    """Every job kills its worker and one replacement is allowed: after three deaths no worker
    is left; the last one's job fails with its death, the others with one line saying no
    worker is left, each job recorded once."""
    monkeypatch.setattr(engines, "MAX_RESTARTS", 1)
    with pytest.warns(UserWarning, match="died") as caught:
        records = run_crashing_workers(monkeypatch, tmp_path, crash_on=range(6))
    assert len(caught) == 3 and str(caught[-1].message).endswith("; no worker process is left")
    assert all(r["status"] == "failed" for r in records)
    assert sum(r["attempts"] for r in records) == 3  # each start killed a worker
    own = [r for r in records if r["error"] != engines.NO_WORKER_LEFT]
    assert len(own) == 1 and re.fullmatch(r"worker process \d+ died \(killed by SIGKILL\) while "
                                          r"rendering it( \(after 2 attempts: .*\))?",
                                          own[0]["error"]), own


def test_sigterm_ends_a_batch_of_worker_processes_at_once_and_leaves_none(monkeypatch, tmp_path):
    """SIGTERM (run_batch reads it as Ctrl-C) while both workers are inside a job: run_batch
    raises KeyboardInterrupt within seconds (the CLI then exits 130), and no worker process
    outlives it."""
    out = tmp_path / "out"
    monkeypatch.setattr(engines, "worker_process_main", crashing_worker_main)
    write_plan(out, hang_on=range(6))

    def terminate_once_both_hang():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(list(out.glob("hanging-*"))) < 2:
            time.sleep(0.01)
        sent.append(time.monotonic())
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)

    sent = []
    signaller = threading.Thread(target=terminate_once_both_hang)
    signaller.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_batch(write_spec(tmp_path, TINY), out, workers=2, progress=False)
    finally:
        signaller.join()
    assert len(list(out.glob("hanging-*"))) == 2
    assert time.monotonic() - sent[0] < 10  # not waiting for the jobs (an hour each)
    assert worker_processes(os.getpid()) == []
    assert read_records(out / "manifest.jsonl") == ([], 0)


def test_a_hung_worker_is_killed_after_the_job_timeout_and_its_job_fails_after_its_attempts(
        monkeypatch, tmp_path):
    """Job 0 hangs every worker that starts it (a driver that never returns): with
    job_timeout each such worker is killed as hung (one warning each naming the job) and
    replaced, job 0 fails after its attempts saying so, and the other jobs are done (before:
    the batch waited forever)."""
    monkeypatch.setattr(schedule, "MAX_JOB_ATTEMPTS", 2)  # two hangs of 0.5 s, not three
    monkeypatch.setattr(engines, "worker_process_main", crashing_worker_main)
    write_plan(tmp_path, hang_on={0})
    records = []
    t0 = time.monotonic()
    with pytest.warns(UserWarning, match=r"worker process \d+ hung \(no result 0.5 s after it "
                                         r"started the job: killed\) while rendering job "
                                         r"00000_cornell") as caught:
        engines.run_processes(six_jobs(tmp_path), tmp_path, tmp_path, records.append, 2,
                              [None] * 2, job_timeout=0.5)
    assert time.monotonic() - t0 < 30  # not waiting for the hour the fake job sleeps
    assert len(caught) == 2 and len(list(tmp_path.glob("hanging-*"))) == 2
    by_index = {r["index"]: r for r in records}
    assert sorted(by_index) == list(range(6))
    hung = by_index.pop(0)
    assert hung["status"] == "failed" and hung["attempts"] == 2
    assert re.fullmatch(r"worker process \d+ hung \(no result 0.5 s after it started the job: "
                        r"killed\) while rendering it \(after 2 attempts: each worker process "
                        r"that started it died or hung\)", hung["error"]), hung["error"]
    assert all(r["status"] == "done" for r in by_index.values())
    assert worker_processes(os.getpid()) == []


def test_job_timeout_out_of_range_is_one_line(tmp_path, capsys):
    for bad in ("0", "-3", "nan"):
        assert main(["batch", str(write_spec(tmp_path, TINY)), "--out", str(tmp_path / "o"),
                     "--job-timeout", bad]) == 1
        err = capsys.readouterr().err
        assert err.startswith("wgpu-il: error: --job-timeout must be a number of seconds above "
                              "0") and err.count("\n") == 1, err
