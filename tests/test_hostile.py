"""Hostile input and failing environments (issue 18).

The bulk: ~350 generated cases (tests/hostile/cases.py: broken and malicious glTF, GLB and OBJ
files, numbers beyond float32, resource bombs, options at their extremes) run through the CLI's
main() in a few subprocesses under an address-space limit (RLIMIT_AS) and a time limit
(tests/hostile/driver.py); each must end cleanly (tests/hostile/check.py): one error line and
exit 1 (usage errors too), or exit 0 with a finite, not-black image; no traceback, no
temporary file left, the existing output untouched.

Per-case subprocesses cover what one process cannot: signals, a closed or full stdout, the
environment (backend, XDG_RUNTIME_DIR), a real memory limit. A full disk (tmpfs when we may
mount one) goes through main() in this process, its file descriptors captured. In-process
tests pin the individual mechanisms (zero-scale nodes, normal repair,
the NaN check, verified writers) against references.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).parent
sys.path.insert(0, str(TESTS))

from hostile.cases import SENTINEL, SIZE, all_cases  # noqa: E402
from hostile.check import ERROR_LINE, problems  # noqa: E402

CLI = [sys.executable, "-m", "wgpu_il"]
#: Address space of a batch process: lavapipe's LLVM and the Vulkan loader reserve ~1.5 GB of
#: it; a declared 6 GB allocation must be refused long before this.
BATCH_ADDRESS_SPACE = 6 << 30
BATCHES = 2
BATCH_SECONDS = 400


def _env(**extra):
    env = dict(os.environ)
    env.pop("XDG_RUNTIME_DIR", None)  # the CLI must set its own (no Mesa noise)
    env.pop("WGPU_IL_TRACEBACK", None)
    env.update(extra)
    return env


def _limit_address_space(nbytes):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (nbytes, nbytes))
    return apply


@pytest.fixture(scope="module")
def hostile_results(tmp_path_factory):
    """(case, record) for every hostile case, from BATCHES driver subprocesses."""
    cases = all_cases()
    work = tmp_path_factory.mktemp("hostile")
    bounds = np.linspace(0, len(cases), BATCHES + 1).astype(int)
    records, raw_stderr, running = [], [], []
    # the batches at once: most cases are parsing and refusing, one core each (CI has two)
    for b, (start, end) in enumerate(zip(bounds[:-1], bounds[1:])):
        results = work / f"results{b}.json"
        proc = subprocess.Popen(
            [sys.executable, "-m", "hostile.driver", str(start), str(end), str(work / f"b{b}"),
             str(results)], cwd=TESTS, env=_env(), stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
            preexec_fn=_limit_address_space(BATCH_ADDRESS_SPACE))
        running.append((b, start, end, results, proc))
    for b, start, end, results, proc in running:
        try:
            _, stderr = proc.communicate(timeout=BATCH_SECONDS)
        except subprocess.TimeoutExpired:
            for *_, other in running:
                other.kill()
            raise
        got = json.loads(results.read_text()) if results.exists() else []
        assert proc.returncode == 0 and len(got) == end - start, (
            f"batch {b} died after {len(got)} of {end - start} cases: {stderr[-2000:]}")
        records += got
        raw_stderr.append(stderr)
    return list(zip(cases, records)), "".join(raw_stderr)


def test_hostile_cases_are_clean(hostile_results):
    pairs, _ = hostile_results
    per_class = collections.Counter(c.cls for c, _ in pairs)
    failures = {f"{c.cls}/{c.name}": (problems(c, r), r["stderr"][:300]) for c, r in pairs
                if problems(c, r)}
    clean = collections.Counter(c.cls for c, r in pairs if not problems(c, r))
    table = ", ".join(f"{k} {clean[k]}/{n}" for k, n in sorted(per_class.items()))
    print(f"\nhostile cases clean: {sum(clean.values())}/{len(pairs)} ({table})")
    assert not failures, json.dumps(failures, indent=1)[:6000]
    assert len(pairs) >= 250


def test_hostile_cases_cover_each_outcome(hostile_results):
    """The suite must be able to fail: it holds cases of every expected outcome, and the
    outcomes happened (usage errors and errors exit 1, valid oddities render)."""
    pairs, _ = hostile_results
    codes = collections.Counter(r["code"] for _, r in pairs)
    usage = sum(c.expect == "usage" for c, _ in pairs)
    assert codes[0] >= 15 and codes[1] >= 215 and usage >= 15, (codes, usage)
    ok_images = [float(r["output"][6:]) for c, r in pairs
                 if c.expect == "ok" and r["output"].startswith("image:")]
    assert len(ok_images) >= 10 and min(ok_images) > 2.0


def test_no_library_noise_on_the_process_stderr(hostile_results):
    """What bypasses Python's sys.stderr (Mesa's XDG_RUNTIME_DIR complaint, ffmpeg's log,
    driver messages) would reach the user unformatted: the batches must have printed none."""
    _, raw = hostile_results
    assert raw.strip() == "", raw[:2000]


# ----------------------------------------------------------------------------- per-process cases


def _one_line_error(proc, code=1):
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and ERROR_LINE.match(lines[0]), proc.stderr
    return lines[0]


def test_declared_huge_accessor_under_a_real_memory_limit(tmp_path):
    """A 10 kB glTF declaring 10^9 vec3 positions (no data) under a 3 GB address space: a
    one-line refusal naming the accessor, quickly — not MemoryError, not swapping."""
    case = next(c for c in all_cases() if c.name == "accessor-count-1000000000-no-view")
    (tmp_path / "s.gltf").write_bytes(case.files["s.gltf"])
    t0 = time.perf_counter()
    proc = subprocess.run([*CLI, "render", str(tmp_path / "s.gltf"), "-o", str(tmp_path / "o.png"),
                           *SIZE], env=_env(), capture_output=True, text=True, timeout=120,
                          preexec_fn=_limit_address_space(3 << 30))
    line = _one_line_error(proc)
    assert "accessors[" in line and "declares" in line
    assert time.perf_counter() - t0 < 60
    assert not (tmp_path / "o.png").exists()


#: seconds an interrupted `animate` has to exit: it finalises the partial video (ffmpeg and a
#: read-back, ~1 s idle) at most; far more means it hangs, and the test fails rather than wait
EXIT_SECONDS = 90


def _start_animate(tmp_path, output, frames=3000):
    # Enough frames that no run ends before the signal comes (~2.5 s after the writer opens):
    # 400 took 2.8 s on an idle lavapipe machine, and a run that finished exited 0.
    # Its own session: a run that hangs is killed with everything it started (_exit_status).
    return subprocess.Popen(
        [*CLI, "animate", "cornell", "-o", str(tmp_path / output), "--frames", str(frames),
         "--width", "48", "--height", "32", "--rsm-size", "32", "--kernel", "3", "--il", "off",
         "--orbit"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)


def _exit_status(proc, timeout=EXIT_SECONDS) -> str:
    """The run's stderr once it has exited; a run still going after `timeout` seconds is killed
    (its whole session: a child that holds our pipes would keep communicate() waiting) and the
    test fails, never hangs."""
    try:
        return proc.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        try:
            err = proc.communicate(timeout=10)[1]
        except subprocess.TimeoutExpired:
            err = "(its pipes stayed open after the kill)"
        pytest.fail(f"animate did not exit within {timeout} s of the signal: {err[-2000:]}")


def _wait_for_frames(tmp_path, proc, pattern, count=3, timeout=60):
    """Wait until the run has staged `count` temporary files matching `pattern` (it renders)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len(list(tmp_path.rglob(pattern))) >= count or proc.poll() is not None:
            return
        time.sleep(0.05)


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_signal_during_a_video_keeps_the_old_file_and_the_frames(tmp_path, signame):
    (tmp_path / "out.mp4").write_bytes(SENTINEL)
    proc = _start_animate(tmp_path, "out.mp4")
    time.sleep(0.5)
    _wait_for_frames(tmp_path, proc, ".out.mp4.*", 1)
    time.sleep(2.0)  # a few frames into ffmpeg
    proc.send_signal(getattr(signal, signame))
    err = _exit_status(proc)
    sig = getattr(signal, signame)
    assert proc.returncode == (130 if signame == "SIGINT" else 128 + sig), err
    assert (tmp_path / "out.mp4").read_bytes() == SENTINEL  # never replaced by a shorter video
    hidden = [p.name for p in tmp_path.rglob(".*")]
    assert not hidden, hidden
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    partial = tmp_path / "out.partial.mp4"
    if "holds the" in err:
        import imageio_ffmpeg

        n = int(err.split("holds the ")[1].split()[0])
        assert imageio_ffmpeg.count_frames_and_secs(str(partial))[0] == n >= 1
    else:
        assert "was not written" in err and not partial.exists()


def test_sigterm_during_frames_keeps_them_under_partial_names(tmp_path):
    folder = tmp_path / "f"
    folder.mkdir()
    (folder / "0000.png").write_bytes(SENTINEL)
    proc = _start_animate(tmp_path, "f/%04d.png")
    _wait_for_frames(tmp_path, proc, ".0*.png.*", 3)
    proc.send_signal(signal.SIGTERM)
    err = _exit_status(proc)
    assert proc.returncode == 143, err
    assert (folder / "0000.png").read_bytes() == SENTINEL
    assert not [p.name for p in folder.glob(".*")]
    n = int(err.split("the ")[1].split()[0])
    kept = sorted(p.name for p in folder.glob("*.partial.png"))
    assert kept == [f"{i:04d}.partial.png" for i in range(n)] and n >= 1, err


@pytest.mark.parametrize("stdout", ["full", "closed"])
def test_a_closed_or_full_stdout_is_not_an_error(tmp_path, stdout):
    out = tmp_path / "o.png"
    kw = dict(stdout=open("/dev/full", "w")) if stdout == "full" else dict(
        stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    proc = subprocess.run([*CLI, "render", "cornell", "-o", str(out), *SIZE], env=_env(),
                          stderr=subprocess.PIPE, text=True, timeout=120, **kw)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    import imageio.v3 as iio

    assert iio.imread(out).shape == (64, 64, 3)


def test_environment_failures_are_one_line(tmp_path):
    # (WGPU_IL_BACKEND=opengl renders now, or refuses in one line: tests/test_backend_gl.py)
    for extra in ({"WGPU_IL_ADAPTER": "no-such-gpu-anywhere"}, {"WGPU_IL_BACKEND": "metal"}):
        proc = subprocess.run([*CLI, "render", "cornell", "-o", str(tmp_path / "o.png"), *SIZE],
                              env=_env(**extra), capture_output=True, text=True, timeout=120)
        _one_line_error(proc)
        assert not (tmp_path / "o.png").exists()


def test_a_successful_run_prints_nothing_on_stderr_without_xdg_runtime_dir(tmp_path):
    proc = subprocess.run([*CLI, "render", "cornell", "-o", str(tmp_path / "o.png"), *SIZE],
                          env=_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith("wrote ")


@pytest.fixture
def tiny_disk(tmp_path):
    """A 256 kB tmpfs (needs root and mount); skipped where it cannot be made."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs",
                                            str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (the in-process ENOSPC tests cover it)")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_disk_full_for_every_writer(tiny_disk, capfd):
    """On a nearly full disk every writer fails with one line, leaves the existing output as
    it was and no temporary file. Through the CLI's main() in this process (five subprocesses
    paid wgpu's start and the pipelines' compilation each: 31 s of this test); capfd reads the
    file descriptors, so what bypasses sys.stderr (ffmpeg, Mesa) still counts as a line."""
    from wgpu_il.cli import main

    # each output is more than the 8 kB left (measured: png 128² 14 kB, exr and npy 64²
    # 47-49 kB, mp4 24 frames of 128² 26 kB, gif 8 frames of 96² 26 kB)
    small = ["--rsm-size", "32", "--kernel", "3"]
    runs = {"out.png": ["render", "cornell", "--width", "128", "--height", "128", *small],
            "out.exr": ["render", "cornell", "--width", "64", "--height", "64", *small],
            "out.npy": ["render", "cornell", "--width", "64", "--height", "64", *small],
            "out.mp4": ["animate", "cornell", "--frames", "24", "--width", "128", "--height",
                        "128", "--orbit", "--il", "off", *small],
            "out.gif": ["animate", "cornell", "--frames", "8", "--width", "96", "--height",
                        "96", "--orbit", "--il", "off", *small]}
    for name, argv in runs.items():
        for old in tiny_disk.glob("fill-*"):
            old.unlink()
        target = tiny_disk / name
        target.write_bytes(SENTINEL)
        st = os.statvfs(tiny_disk)  # leave 8 kB: less than any of these outputs needs
        try:
            with open(tiny_disk / f"fill-{name}", "wb") as f:
                f.write(b"\0" * max(st.f_bavail * st.f_frsize - (8 << 10), 0))
        except OSError:  # already (nearly) full: all the better
            pass
        capfd.readouterr()
        code = main([*argv[:2], "-o", str(target), *argv[2:]])
        out, err = capfd.readouterr()
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 1, (name, err)
        assert len(lines) == 1 and ERROR_LINE.match(lines[0]), (name, err)
        assert "no space left" in lines[0].lower(), lines[0]
        assert target.read_bytes() == SENTINEL
        assert not [p.name for p in tiny_disk.rglob(".*")], name


# ----------------------------------------------------------------------------- seeded fuzzing


def test_seeded_fuzz_cases_are_clean(tmp_path):
    """A few of hostile/fuzz.py's cases (fixed seed): mutated glTF/GLB/Draco/OBJ+MTL files and
    odd `render` option values through the CLI's main() in one driver subprocess, each
    clean by hostile/check.py (renders go to .npy: a NaN pixel fails). The full runs
    (`python -m hostile.fuzz` from tests/, thousands of cases) are written down in
    benchmarks/REPORT.md; this keeps the harness working and able to fail: both outcomes
    must occur."""
    from hostile import fuzz

    cases = fuzz.loader_fuzz_cases(6, 24) + fuzz.option_fuzz_cases()[::25]
    records = fuzz.run_cases("fuzz:6:24+options:25", len(cases), 1, tmp_path, env=_env(),
                             batch_seconds=300)
    pairs = list(zip(cases, records))
    assert len(records) == len(pairs) and [c.name for c, _ in pairs] == [r["name"] for r in records]
    failures = {c.name: (problems(c, r), r["stderr"][:300]) for c, r in pairs if problems(c, r)}
    assert not failures, json.dumps(failures, indent=1)[:6000]
    codes = collections.Counter(r["code"] for r in records)
    assert codes[0] >= 5 and codes[1] >= 10, codes
    assert all(r["output"].startswith("array:") for r in records if r["code"] == 0)
