"""Batch throughput against a single renderer, and issue 17's kill-and-resume target.

    python benchmarks/batch_throughput.py [--spec benchmarks/batch_100.json] [--workers 1,2]
        [--out benchmarks/results/batch-lavapipe.json]

1. single renderer: one Renderer renders every job's camera and light in a loop, reading back
   the same image + AOVs as the batch but writing nothing: frames/s, with the synchronous
   render() and with the pipelined frames() (3 frames in flight, each from a fresh temporal
   history as a batch job is): the rate issue 17's target names ("throughput per worker
   within 10 % of a single renderer's pipelined frame rate").
2. batch: `run_batch` of the same spec into a fresh folder, per worker count: jobs/s (with
   the spec parsing, scene loading, worker start-up, file writing and manifest).
3. kill and resume: `wgpu-il batch` in a subprocess, SIGKILLed once half the jobs are in the
   manifest; the visible files must be whole; the rerun must render only the other half, leave
   the finished jobs' files untouched and no temporary files, and end with the same files as
   the uninterrupted batch of step 2.

Results (device, revision, settings, numbers) go to a JSON file and a Markdown table beside it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wgpu_il.batch import expand_jobs, load_spec  # noqa: E402
from wgpu_il.batch.manifest import read_records, revision  # noqa: E402
from wgpu_il.batch.run import run_batch  # noqa: E402


def digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in ("manifest.jsonl", "manifest.lock")}


def single_renderer(spec_path: Path, repeats: int = 1, depth: int = 3) -> dict:
    from wgpu_il.batch.samplers import make_camera, make_light
    from wgpu_il.batch.spec import load_job_scene
    from wgpu_il.frame.loop import FrameRequest
    from wgpu_il.renderer import Renderer

    spec = load_spec(spec_path)
    jobs = expand_jobs(spec)
    buffers = [o.name for o in jobs[0].outputs if o.is_buffer]
    t0 = time.perf_counter()
    renderer = Renderer(**jobs[0].settings)
    scene = load_job_scene(jobs[0].scene, spec.base_dir)
    renderer.render(scene, buffers=buffers)  # pipelines compiled, scene uploaded
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    for _ in range(repeats):
        for job in jobs:
            renderer.render(scene, camera=make_camera(job.camera), light=make_light(job.light),
                            buffers=buffers)
    seconds = time.perf_counter() - t1
    frames = repeats * len(jobs)

    def fresh_history(scene):
        renderer.reset_history()

    def requests(jobs):  # each camera and light made as its frame is recorded, as above
        for job in jobs:
            yield FrameRequest(camera=make_camera(job.camera), light=make_light(job.light),
                               prepare=fresh_history)

    for _ in renderer.frames(scene, requests(jobs[:depth]), depth=depth, buffers=buffers):
        pass  # the ring's read-back buffers made
    t2 = time.perf_counter()
    for _ in range(repeats):
        for _ in renderer.frames(scene, requests(jobs), depth=depth, buffers=buffers):
            pass
    pipelined = time.perf_counter() - t2
    return {"frames": frames, "seconds": seconds, "frames_per_second": frames / seconds,
            "pipelined_depth": depth, "pipelined_seconds": pipelined,
            "pipelined_frames_per_second": frames / pipelined,
            # the same figures as one record (benchmarks/targets_report.py reads this)
            "pipelined": {"frames": frames, "depth": depth, "seconds": pipelined,
                          "frames_per_second": frames / pipelined, "buffers": buffers},
            "setup_seconds": setup, "buffers": buffers, "device": renderer.gpu.name}


def kill_and_resume(spec_path: Path, folder: Path, reference: dict) -> dict:
    total = len(expand_jobs(load_spec(spec_path)))
    half = total // 2
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "wgpu_il", "batch", str(spec_path), "--out",
                             str(folder), "--no-progress"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    manifest = folder / "manifest.jsonl"
    while proc.poll() is None:
        if manifest.is_file() and len(manifest.read_text().splitlines()) >= half:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_after = time.perf_counter() - t0
    finished, cut_lines = read_records(manifest)
    visible = [p for p in folder.rglob("*") if p.is_file() and not p.name.startswith(".")
               and p.name not in ("manifest.jsonl", "manifest.lock")]
    temporaries = [p for p in folder.rglob(".*")]
    broken = []
    import imageio.v3 as iio

    for p in visible:
        try:
            iio.imread(p) if p.suffix == ".png" else np.load(p)
        except Exception as e:  # noqa: BLE001 — a partial file is what we look for
            broken.append(f"{p.name}: {e}")
    before = {r["job"]: (folder / r["job"] / "image.png").stat().st_mtime_ns for r in finished}
    t1 = time.perf_counter()
    resumed = run_batch(spec_path, folder, progress=False)
    resume_seconds = time.perf_counter() - t1
    after = {j: (folder / j / "image.png").stat().st_mtime_ns for j in before}
    records, _ = read_records(manifest)
    return {
        "jobs": total, "killed_after_seconds": killed_after,
        "jobs_in_manifest_at_kill": len(finished), "cut_manifest_lines_at_kill": cut_lines,
        "visible_files_at_kill": len(visible), "partial_visible_files_at_kill": broken,
        "temporary_files_at_kill": len(temporaries),
        "resume_skipped": resumed.skipped, "resume_rendered": resumed.done,
        "resume_failed": resumed.failed, "resume_seconds": resume_seconds,
        "finished_jobs_redone": sum(before[j] != after[j] for j in before),
        "temporary_files_after_resume": len([p for p in folder.rglob(".*")]),
        "manifest_records_after_resume": len(records),
        "files_equal_uninterrupted_batch": digest(folder) == reference,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "benchmarks" / "batch_100.json"))
    parser.add_argument("--workers", default="1", help="comma-separated worker counts")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "batch-lavapipe.json"))
    parser.add_argument("--no-kill", action="store_true", help="skip the kill-and-resume run")
    args = parser.parse_args(argv)
    spec_path = Path(args.spec).resolve()
    jobs = expand_jobs(load_spec(spec_path))
    result = {"schema": "wgpu_il.batch-benchmark/1",
              "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "revision": revision(), "spec": str(spec_path.relative_to(ROOT)),
              "jobs": len(jobs), "settings": jobs[0].settings,
              "outputs": [o.filename for o in jobs[0].outputs], "cpu_count": os.cpu_count(),
              "load_average_1min": os.getloadavg()[0]}
    result["single_renderer"] = single_renderer(spec_path)
    result["device"] = result["single_renderer"]["device"]
    print(f"single renderer: {result['single_renderer']['frames_per_second']:.2f} frames/s "
          f"render(), {result['single_renderer']['pipelined_frames_per_second']:.2f} frames/s "
          f"pipelined frames() ({result['single_renderer']['frames']} frames) on "
          f"{result['device']}", flush=True)
    result["batch"] = []
    with tempfile.TemporaryDirectory(prefix="batch-bench-") as tmp:
        reference = None
        for workers in [int(w) for w in args.workers.split(",")]:
            folder = Path(tmp) / f"w{workers}"
            t0, cpu0 = time.perf_counter(), os.times()
            r = run_batch(spec_path, folder, workers=workers, progress=False)
            wall, cpu1 = time.perf_counter() - t0, os.times()
            files = digest(folder)
            reference = reference or files
            records, _ = read_records(folder / "manifest.jsonl")
            first = {}  # each worker's first job: its Renderer's creation (device, pipelines)
            for rec in records:
                first.setdefault(rec["worker"], rec["timings"]["job_ms"] / 1e3)
            steady = [rec["timings"]["job_ms"] / 1e3 for rec in records
                      if first.get(rec["worker"]) != rec["timings"]["job_ms"] / 1e3]
            row = {"workers": workers, "done": r.done, "failed": r.failed,
                   "render_loop_seconds": r.seconds, "wall_seconds": wall,
                   "jobs_per_second": r.done / wall,
                   # this process's CPU time (every thread: lavapipe's too), less sensitive
                   # than the wall time to the load of a shared machine; no worker processes
                   "cpu_ms_per_job": 1e3 * (cpu1.user + cpu1.system - cpu0.user - cpu0.system)
                   / max(r.done, 1),
                   "vs_pipelined_single_renderer": r.done / wall
                   / result["single_renderer"]["pipelined_frames_per_second"],
                   # issue 17's figure under the name targets_report.py reads
                   "over_pipelined_single": r.done / wall
                   / result["single_renderer"]["pipelined_frames_per_second"],
                   "files": len(files),
                   "bytes": sum((folder / f).stat().st_size for f in files),
                   "files_equal_first_run": files == reference,
                   "worker_first_job_seconds": sorted(first.values()),
                   "steady_job_ms_median": 1e3 * float(np.median(steady)) if steady else None}
            for part in ("setup_ms", "render_ms", "write_ms"):  # each job's own, median
                values = [rec["timings"][part] for rec in records if part in rec["timings"]]
                row[f"{part[:-3]}_ms_median"] = float(np.median(values)) if values else None
            result["batch"].append(row)
            print(f"batch, {workers} worker(s): {row['jobs_per_second']:.2f} jobs/s "
                  f"({r.done} jobs in {wall:.1f} s; "
                  f"{row['vs_pipelined_single_renderer']:.2f}× the pipelined single renderer)",
                  flush=True)
        if not args.no_kill:
            result["kill_and_resume"] = kill_and_resume(spec_path, Path(tmp) / "killed", reference)
            print(json.dumps(result["kill_and_resume"], indent=1), flush=True)
    out = Path(args.out)
    out.write_text(json.dumps(result, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(result))
    print(f"wrote {out} and {out.with_suffix('.md')}")


def markdown(r: dict) -> str:
    s = r["single_renderer"]
    lines = [f"# Batch throughput on {r['device']}", "",
             f"{r['created']}, revision `{r['revision']}`, {r['cpu_count']} CPU cores; spec "
             f"`{r['spec']}`: {r['jobs']} jobs of {r['settings']['width']}×{r['settings']['height']} "
             f"(RSM {r['settings']['rsm_size']}², K = {r['settings']['kernel']}, IL {r['settings']['il']}, "
             f"shadows {r['settings']['shadows']}), outputs {', '.join(r['outputs'])}.", "",
             "| engine | jobs (frames) | seconds | jobs/s (frames/s) | vs pipelined single "
             "renderer | first job per worker (s) | later jobs, median ms (start to record) | "
             "render / write ms, median |",
             "|---|---:|---:|---:|---:|---:|---:|---:|",
             f"| single Renderer, render(), read-back only, no files | {s['frames']} | "
             f"{s['seconds']:.1f} | {s['frames_per_second']:.2f} | "
             f"{s['frames_per_second'] / s['pipelined_frames_per_second']:.2f} | "
             f"{s['setup_seconds']:.1f} | {1e3 / s['frames_per_second']:.0f} (mean) | |",
             f"| single Renderer, frames() {s['pipelined_depth']} in flight, read-back only, "
             f"no files | {s['frames']} | {s['pipelined_seconds']:.1f} | "
             f"{s['pipelined_frames_per_second']:.2f} | 1.00 | | "
             f"{1e3 / s['pipelined_frames_per_second']:.0f} (mean) | |"]
    for b in r["batch"]:
        lines.append(f"| `wgpu-il batch --workers {b['workers']}` (whole run) | {b['done']} | "
                     f"{b['wall_seconds']:.1f} | {b['jobs_per_second']:.2f} | "
                     f"{b['jobs_per_second'] / s['pipelined_frames_per_second']:.2f} | "
                     f"{', '.join(f'{x:.1f}' for x in b['worker_first_job_seconds'])} | "
                     f"{b['steady_job_ms_median']:.0f} | "
                     f"{b.get('render_ms_median') or 0:.0f} / {b.get('write_ms_median') or 0:.0f} |")
    lines += ["", f"The machine's 1-minute load average at the start: {r.get('load_average_1min', '?')} "
              f"on {r['cpu_count']} cores (shared). A batch worker keeps several jobs in flight "
              "(rendering the next while writer threads write the last), so a job's time from "
              "its start to its record is longer than the time between records; jobs/s is the "
              "whole run's. The single renderer's first frame includes "
              "opening the device; the in-process batch then reuses that device, so its first "
              "job is short. A worker process opens its own device and compiles its own "
              "pipelines: on lavapipe that start-up costs more than the whole batch."]
    k = r.get("kill_and_resume")
    if k:
        lines += ["", "## Kill and resume (the issue's lavapipe target)", "",
                  f"`wgpu-il batch` SIGKILLed after {k['killed_after_seconds']:.1f} s with "
                  f"{k['jobs_in_manifest_at_kill']} of {k['jobs']} jobs in the manifest "
                  f"({k['visible_files_at_kill']} visible files, {len(k['partial_visible_files_at_kill'])} "
                  f"of them partial, {k['temporary_files_at_kill']} temporary files). The rerun "
                  f"skipped {k['resume_skipped']}, rendered {k['resume_rendered']} "
                  f"({k['resume_failed']} failed) in {k['resume_seconds']:.1f} s; finished jobs "
                  f"redone: {k['finished_jobs_redone']}; temporary files left: "
                  f"{k['temporary_files_after_resume']}; manifest records: "
                  f"{k['manifest_records_after_resume']}; files equal to the uninterrupted "
                  f"batch: {k['files_equal_uninterrupted_batch']}."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
