"""`run_batch`: a spec's jobs into a dataset folder, resumably.

    DIR/<job id>/<output>.<ext>   one file per output, written whole or not at all
    DIR/manifest.jsonl            one line per job: what was rendered, its files, timings,
                                  device, revision, status and error

A rerun skips the jobs whose last record is "done" for the same job key with every file present
at its recorded size; failed and unfinished jobs are rendered again.
"""

from __future__ import annotations

import numbers
import os
import platform
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..core.messages import warn
from ..errors import WgpuIlError
from ..lights.kinds import load_light_kind_plugins
from ..output.files import OutputError, Terminated, make_folder, os_error_text
from . import engines
from .manifest import LOCK, Manifest, is_complete, recorded_names, remove_job_files, revision, scene_changed
from .spec import expand_jobs, load_spec
from .worker import remove_stale_temporaries


@dataclass
class BatchResult:
    total: int
    skipped: int  # already complete before this run
    done: int = 0
    failed: int = 0
    errors: list[str] = field(default_factory=list)  # "job id: error", in the order they ended
    seconds: float = 0.0
    removed: int = 0  # jobs of another spec that --update took out of the folder

    @property
    def jobs_per_second(self) -> float:
        return (self.done + self.failed) / self.seconds if self.seconds > 0 else 0.0


def _sigterm_as_interrupt(signum, frame):
    # output.files.Terminated (a KeyboardInterrupt carrying the signal): the CLI then exits 143 as the
    # README says of SIGTERM; a plain KeyboardInterrupt made it 130, a Ctrl-C's status
    raise Terminated(signum)


def run_batch(spec_path, out_dir, workers: int | None = None, ray: bool = False,
              ray_address: str | None = None, progress: bool = True, limit: int | None = None,
              adapter_indices: list[int] | None = None,
              job_timeout: float | None = None, update: bool = False) -> BatchResult:
    """Render the spec's jobs that are not complete in `out_dir`. `workers`: local worker
    processes (default one per GPU, 1 on lavapipe; 1 renders in this process). `ray`: Ray
    actors instead, on `ray_address` or a Ray instance started here. `limit`: render at most
    this many of the pending jobs (benchmarks, tests). `job_timeout`: seconds one job may take
    before its worker counts as hung, is killed and its jobs go to the others (a hang never
    ends a batch otherwise); one worker then runs in a process of its own, since this process
    cannot kill a render of its own that never returns. `update`: `out_dir` holds the dataset
    of another spec (jobs this one does not have, or rendered otherwise), to be made this
    spec's: the first are removed, the others render again (without it, that is refused)."""
    _check_counts(workers, limit, job_timeout)
    if not isinstance(update, bool):  # it removes files: "no" or 0.0 must not read as yes
        raise WgpuIlError(f"run_batch(update=...) takes True or False, got {update!r}")
    load_light_kind_plugins()  # the spec's lights may be of an installed kind
    for what, path in (("the spec's path", spec_path), ("the dataset folder", out_dir)):
        if not isinstance(path, (str, os.PathLike)):
            raise WgpuIlError(f"run_batch() takes {what} (a str or Path), got "
                              f"{type(path).__name__}")
    spec_path = Path(spec_path)
    spec = load_spec(spec_path)
    jobs = expand_jobs(spec)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise WgpuIlError(f"--out {out_dir} is a file; give a folder for the dataset")
    make_folder(out_dir, f"--out {out_dir}")
    lock = _lock(out_dir)
    try:
        return _run_locked(spec, jobs, out_dir, workers, ray, ray_address, progress, limit,
                           adapter_indices, job_timeout, update)
    finally:
        lock.close()


def _check_counts(workers, limit, job_timeout) -> None:
    """The counts before anything is read or locked: --limit -1 rendered all jobs but the last
    (pending[:-1]) with status 0, and workers="2" or job_timeout="5" from Python met `<` in a
    TypeError."""
    for flag, value in (("--workers", workers), ("--limit", limit)):
        if value is not None and (not isinstance(value, numbers.Integral)
                                  or isinstance(value, bool) or value < 1):
            raise WgpuIlError(f"{flag} must be an integer of at least 1, got {value!r}"
                              + (" (leave it out for every pending job)" if flag == "--limit" else ""))
    if job_timeout is not None and not (isinstance(job_timeout, numbers.Real)
                                        and not isinstance(job_timeout, bool)
                                        and job_timeout > 0):  # also NaN
        raise WgpuIlError(f"--job-timeout must be a number of seconds above 0, got {job_timeout!r}")


def _run_locked(spec, jobs, out_dir, workers, ray, ray_address, progress, limit,
                adapter_indices, job_timeout, update) -> BatchResult:
    manifest = Manifest(out_dir)
    removed = _same_dataset(jobs, manifest, out_dir, update)
    pending = [j for j in jobs if not is_complete(j, manifest.records.get(j.id), out_dir)]
    result = BatchResult(total=len(jobs), skipped=len(jobs) - len(pending), removed=removed)
    if pending:
        manifest.open()  # before any job's files replace those there
    for job in pending:
        remove_stale_temporaries(out_dir, job)
    # only the done jobs kept count as another renderer's: one whose files are gone or that
    # --update renders again is this revision's once the batch is over
    redone = {job.id for job in pending}
    kept = [job for job in jobs if job.id not in redone]
    if limit is not None:
        pending = pending[:limit]

    rev, host = revision(), platform.node()
    if pending:
        _warn_of_other_revisions(kept, manifest, rev, len(pending))
    by_id = {job.id: job for job in pending}
    bar = _progress_bar(result.total, result.skipped, progress)

    def on_record(record: dict):
        job = by_id[record["job"]]
        full = {**job.describe(), "key": job.key, "scene_sha256": job.scene_sha256,
                "status": record["status"],
                "error": record.get("error"), "files": record.get("files", {}),
                "timings": record.get("timings", {}), "device": record.get("device"),
                "adapter_index": record.get("adapter_index"),
                "worker": record.get("worker", host), "node": record.get("node"),
                # the workers that tried it (local: started it; Ray: it was sent to): more
                # than 1 where a worker died under it
                "attempts": record.get("attempts", 1), "revision": rev,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        manifest.append(full)
        if record["status"] == "done":
            result.done += 1
        else:
            result.failed += 1
            result.errors.append(f"{job.id}: {record.get('error')}")
            bar.write(f"wgpu-il batch: job {job.id} failed: {record.get('error')}")
        bar.set_postfix(failed=result.failed, refresh=False)
        bar.update(1)

    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    t0 = time.perf_counter()
    try:
        if not pending:
            pass
        elif ray:
            engines.run_ray(pending, out_dir, spec.base_dir, on_record, ray_address, workers,
                            job_timeout)
        else:
            count = workers if workers is not None else engines.default_workers()
            count = min(count, len(pending))
            if count == 1 and adapter_indices is None and job_timeout is None:
                engines.run_inline(pending, out_dir, spec.base_dir, on_record)
            else:
                engines.run_processes(pending, out_dir, spec.base_dir, on_record, count,
                                      adapter_indices, job_timeout)
    finally:
        result.seconds = time.perf_counter() - t0
        signal.signal(signal.SIGTERM, previous)
        bar.close()
        manifest.close()
    return result


def _same_dataset(jobs, manifest: Manifest, out_dir: Path, update: bool) -> int:
    """DIR holds this spec's dataset (or part of it), or, with `update`, is made to. A rerun
    with a changed spec (another seed, fewer cameras, other outputs) kept the jobs the spec no
    longer has, their folders and manifest lines, beside the new ones, and the files of
    outputs it no longer lists: a dataset mixed of two specs, without a word. Returns the
    number of jobs removed."""
    by_id = {job.id: job for job in jobs}
    gone = [r for job_id, r in manifest.records.items() if job_id not in by_id]
    changed = [r for job_id, r in manifest.records.items()
               if job_id in by_id and r.get("status") == "done"
               and (r.get("key") != by_id[job_id].key or scene_changed(by_id[job_id], r))]
    if not gone and not changed:
        return 0
    if not update:
        parts = []
        if gone:
            parts.append(f"{len(gone)} job(s) this spec does not have (e.g. {gone[0]['job']})")
        if changed:
            parts.append(f"{len(changed)} job(s) rendered otherwise (e.g. {changed[0]['job']}: "
                         "its seed, scene or scene file, camera, light, settings or outputs "
                         "differ)")
        fate = " and ".join(f"the {len(x)} {what}" for x, what in
                            ((changed, "rendered otherwise render again"),
                             (gone, "it does not have are removed")) if x)
        raise WgpuIlError(f"{out_dir} holds the dataset of another spec: {' and '.join(parts)}; "
                          f"give another --out, or --update to make it this spec's ({fate})")
    for record in gone:
        remove_job_files(out_dir, record)
    for record in changed:  # the files of outputs the job no longer has
        job = by_id[record["job"]]
        remove_job_files(out_dir, record,
                         recorded_names(record.get("files")) - {o.filename for o in job.outputs})
    manifest.keep_only(by_id)
    return len(gone)


def _warn_of_other_revisions(jobs, manifest: Manifest, rev: str, pending: int) -> None:
    """One line when the jobs kept were rendered by another wgpu_il revision than the one about
    to render the rest: the job key names what is rendered, not the renderer, so a batch
    resumed after an upgrade mixed two renderers' images without a word. They are kept (a
    resume after each commit of a checkout is the common case); the manifest says which is
    which."""
    others = {}
    for job in jobs:
        record = manifest.records.get(job.id)
        if record and record.get("status") == "done" and record.get("revision") != rev:
            others[record.get("revision")] = others.get(record.get("revision"), 0) + 1
    if others:
        kept = ", ".join(f"{n} by {name}" for name, n in sorted(others.items(), key=str))
        warn(f"the dataset's done jobs were rendered by other wgpu_il revisions "
             f"({kept}); the {pending} job(s) left render with {rev}, so it mixes "
             "renderers (each manifest line names its revision): render into a new "
             "--out for one")


def _progress_bar(total: int, initial: int, enabled: bool):
    """tqdm's bar on a terminal. Into a log (a pipe, a file, CI) tqdm's carriage-return redraws
    pile up on one line, its last state twice; there a line every few seconds says the same."""
    import sys

    if enabled and not sys.stderr.isatty():
        return _LogProgress(total, initial, sys.stderr)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="job", disable=not enabled,
                dynamic_ncols=True, desc="batch")


class _LogProgress:
    """The part of tqdm's interface `_run_locked` uses, as whole lines: one when a job ends at
    most every `interval` seconds, and the last when the batch ends."""

    def __init__(self, total: int, initial: int, stream, interval: float = 10.0):
        self.total, self.n, self.initial = total, initial, initial
        self.stream, self.interval = stream, interval
        self.failed = 0
        self.t0 = self.last = time.perf_counter()

    def write(self, text: str):
        if self.stream is None:
            return
        try:
            print(text, file=self.stream, flush=True)
        except OSError:
            # nobody reads the log any more (`wgpu-il batch ... 2>&1 | head`): the batch goes
            # on without it; the BrokenPipeError ended it with status 0, jobs left unrendered
            self.stream = None

    def set_postfix(self, failed: int = 0, refresh: bool = False):
        self.failed = failed

    def update(self, count: int = 1):
        self.n += count
        now = time.perf_counter()
        if now - self.last >= self.interval or self.n == self.total:
            self.last = now
            self._line(now)

    def close(self):
        if self.last == self.t0 or self.n != self.total:  # nothing said yet, or stopped early
            self._line(time.perf_counter(), ended=True)

    def _line(self, now: float, ended: bool = False):
        run = self.n - self.initial
        seconds = now - self.t0
        rate = run / seconds if seconds > 0 else 0.0
        left = (self.total - self.n) / rate if rate > 0 else None
        # no time left once it has ended (Ctrl-C, --limit): nothing more is coming
        eta = f", {left:.0f} s left" if left is not None and self.n < self.total \
            and not ended else ""
        self.write(f"batch: {self.n}/{self.total} jobs ({self.initial} already done, "
                   f"{self.failed} failed), {rate:.2f} jobs/s{eta}")
        self.last = now


def _lock(out_dir: Path):
    """An exclusive lock on DIR/manifest.lock for the batch's lifetime (the kernel drops it when
    the process dies): two batches filling one folder would redo and overwrite each other."""
    import fcntl

    try:
        handle = open(out_dir / LOCK, "a")  # noqa: SIM115 — held open until the batch ends
    except OSError as e:  # a read-only folder was "internal error: OSError: [Errno 30]"
        raise OutputError(f"--out {out_dir}: cannot write {out_dir / LOCK}: "
                          f"{os_error_text(e)}; give a folder this batch can write") from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise WgpuIlError(f"another wgpu-il batch is writing {out_dir} (it holds "
                          f"{out_dir / LOCK}); wait for it or use another --out") from None
    return handle
