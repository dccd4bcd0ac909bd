"""A worker's jobs in flight: the GPU renders the next jobs while writer threads write the
files of the ones before.

Before, a worker rendered a job with the synchronous Renderer.render (waiting for the frame
and its read-backs), then wrote and hashed its files, then began the next: on an H100 one
worker did 9.18 jobs/s of 512² (image + 4 AOVs) against 27.5 frames/s of a single renderer
reading the same buffers back and writing nothing. Here:

* frames go through the renderer's pipelined loop (frame.loop.FrameLoop, FRAMES_IN_FLIGHT deep):
  job N+1 is recorded and submitted while job N is on the GPU, each frame bit for bit what
  render() gives (the loop's contract, checked by tests/test_batch.py against render());
  every frame starts from a fresh temporal history (FrameRequest.prepare resets it, also
  when the loop renders an overflowed frame again);
* a collected frame goes to a pool of WRITER_THREADS threads (batch/writing.py), and the
  worker goes on rendering;
* at most JOBS_IN_FLIGHT jobs are held at once (rendering or writing), so memory stays bounded
  (about 16 MB of read-backs a job at 512² with 4 float AOVs);
* records come out in job order, each once its files are whole on disk; a job that fails
  (its setup, its frame, or a write) fails alone, with a one-line error, and the rest go on.

The loop is kept while jobs share their settings and scene; a job with other ones first
collects every frame in flight (those go to the writers), then reconfigures the renderer and
starts a new loop. A job reading back the shadow structure's debug buffer (grid.occupancy),
which the pipelined loop cannot give, renders with render() after the frames in flight.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
import traceback
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from ..core.messages import one_line
from ..errors import WgpuIlError
from .samplers import make_camera, make_light
from .spec import Job
from .writing import write_job_files

#: frames on the GPU at once: the one being rendered and the next, recorded meanwhile
FRAMES_IN_FLIGHT = 2
#: threads encoding, hashing and writing files (zlib, hashlib and file writes release the GIL)
WRITER_THREADS = 3
#: jobs a worker holds at once (on the GPU or being written): the bound on its memory
JOBS_IN_FLIGHT = 5


#: GPU errors wgpu logged (instead of raising them) in this process, one line each, from the
#: first JobPipeline on. The batch's own list, not core.messages.gpu_errors: that one is a CLI
#: session's, and fed outside one it made every later frame written from Python refuse
logged_gpu_errors: list[str] = []


class _GpuErrorLog(logging.Handler):
    def emit(self, record):
        with contextlib.suppress(Exception):
            if record.name.split(".")[0] == "wgpu":
                logged_gpu_errors.append(one_line(record.getMessage())[:300])


_gpu_error_log: _GpuErrorLog | None = None


def watch_gpu_errors() -> None:
    """Collect the GPU errors wgpu logs into logged_gpu_errors, once a process, on wgpu's own
    logger (made by `import wgpu` first: wgpu insists on its own logger class). Outside a CLI
    session (a worker process, run_batch from Python) they went to logging's last-resort
    stderr line or nowhere, and inside one nobody asked: the batch wrote the frames' files as
    good jobs'. Not on the root logger: a handler there ends logging's last resort for every
    logger, so after a batch run from Python the caller's own `logging.error(...)` (and any
    library's, unconfigured) printed nothing."""
    global _gpu_error_log
    if _gpu_error_log is None:
        import wgpu  # noqa: F401 - its logger, of its class, before we ask for it

        _gpu_error_log = _GpuErrorLog(logging.ERROR)
        logging.getLogger("wgpu").addHandler(_gpu_error_log)


class JobError(WgpuIlError):
    """A job cannot be rendered as specified (e.g. an AOV its settings do not produce)."""


def error_text(e: BaseException) -> str:
    """A failed job's one-line error: the message of one of ours, else the exception's first
    line and where it was raised."""
    if isinstance(e, WgpuIlError):
        return f"{type(e).__name__}: {e}"
    where = traceback.extract_tb(e.__traceback__)
    at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
    return f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}{at}"


@dataclass(eq=False)  # compared by identity
class _Entry:
    """One job in flight, from its start to its record."""

    job: Job
    started: float = field(default_factory=time.perf_counter)
    timings: dict = field(default_factory=dict)
    error: str | None = None
    submitted: float = 0.0  # perf_counter when its frame was submitted
    writing: object = None  # the writer's Future: (files, write ms)


class JobPipeline:
    """The jobs one Worker has in flight. `start(job)` sets it up and submits its frame;
    `ready()` returns the records of the oldest jobs that are finished, without waiting;
    `finish_oldest()` waits for the oldest job and returns its record; `close()` waits for
    the writes under way and drops the rest (an interrupt)."""

    def __init__(self, worker):
        self.worker = worker
        self.entries: deque[_Entry] = deque()  # in job order
        self.on_gpu: deque[_Entry] = deque()  # those whose frame is in self.loop, in order
        self.loop = None  # frame.loop.FrameLoop of the current (settings, scene)
        self.loop_key = None
        self.writers = None  # ThreadPoolExecutor, made for the first write
        watch_gpu_errors()
        #: logged_gpu_errors already held against a job, and the jobs whose frames were in
        #: flight when a new one came, which fail with it (a logged error names no frame)
        self.gpu_errors_seen = len(logged_gpu_errors)
        self.gpu_error_for: dict[_Entry, str] = {}

    def __len__(self) -> int:
        return len(self.entries)

    # -- a job's start -----------------------------------------------------------------------

    def start(self, job: Job) -> None:
        entry = _Entry(job)
        self.entries.append(entry)
        try:
            self._submit(entry)
        except Exception as e:  # noqa: BLE001 — a failed job is recorded and the batch goes on
            entry.error = error_text(e)

    def _submit(self, entry: _Entry) -> None:
        from ..frame.loop import FrameLoop, FrameRequest

        job, worker = entry.job, self.worker
        t0 = time.perf_counter()
        key = (job.settings, job.scene)
        if self.loop is not None and key == self.loop_key and len(self.on_gpu) >= FRAMES_IN_FLIGHT:
            self._collect_oldest()  # its slot of the ring is this job's
        if self.loop is None or key != self.loop_key:  # (a failed collect drops the loop)
            self._collect_all()  # the frames in flight were recorded with the old settings
            self.loop = self.loop_key = None
            renderer = worker.renderer_for(job.settings)
            self.loop = FrameLoop(renderer, depth=FRAMES_IN_FLIGHT)
            self.loop_key = key
        renderer, scene = worker.renderer, worker.scene(job.scene, job.scene_sha256)
        camera, light = make_camera(job.camera, scene), make_light(job.light, scene)
        wanted = [o.name for o in job.outputs if o.is_buffer]
        available = renderer.buffer_names(scene, light=light)  # as render() below
        missing = [n for n in wanted if n not in available]
        if missing:
            from ..frame.readback import missing_buffer_text  # names the settings that produce each

            raise JobError(f"{'; '.join(missing_buffer_text(n) for n in missing)}; this frame "
                           f"has {available}")
        structure = renderer.structure
        if structure is not None and structure.debug_buffer in wanted:
            # read from the structure's buffers after the frame: render() only
            self._collect_all()
            renderer.reset_history()
            t1 = time.perf_counter()
            entry.timings["setup_ms"] = (t1 - t0) * 1e3
            entry.submitted = t1
            self._write(entry, renderer.render(scene, camera=camera, light=light,
                                               buffers=wanted))
            return
        t1 = time.perf_counter()
        entry.timings["setup_ms"] = (t1 - t0) * 1e3
        entry.submitted = t1
        request = FrameRequest(camera=camera, light=light, prepare=self._fresh_history)
        try:
            self.loop.submit(scene, request, buffers=wanted)
        except Exception:
            self._abandon_loop()  # a frame recorded half way: the next starts a fresh loop
            raise
        self.on_gpu.append(entry)

    def _fresh_history(self, scene):
        # a job must not depend on the one before it (reproducible whatever the order): run
        # before the frame is recorded, and again should the loop render it once more
        self.worker.renderer.reset_history()

    # -- its frame, then its files -------------------------------------------------------------

    def _collect_oldest(self) -> None:
        entry = self.on_gpu.popleft()
        try:
            frame = self.loop.collect()
        except Exception as e:  # noqa: BLE001 — its late checks (traced shadows), a map
            entry.error = error_text(e)
            self._abandon_loop()
            return
        self._write(entry, frame)

    def _collect_all(self) -> None:
        while self.on_gpu:
            self._collect_oldest()

    def _abandon_loop(self) -> None:
        """After a failure in the loop: the frames still in flight are collected (each fails
        or not on its own) and the next job starts a new loop."""
        loop, self.loop, self.loop_key = self.loop, None, None
        while self.on_gpu:
            entry = self.on_gpu.popleft()
            try:
                frame = loop.collect()
            except Exception as e:  # noqa: BLE001
                entry.error = error_text(e)
                continue
            self._write(entry, frame)

    def _gpu_error(self, entry: _Entry) -> str | None:
        """The GPU error wgpu logged (instead of raising it) while `entry`'s frame was in
        flight, if one was: the batch wrote such a frame's files and recorded it done (the
        CLI's render refuses to write one, core.messages.check_gpu_errors). Which frame it
        belongs to is not known, so every job then in flight fails with it; a rerun renders
        them again."""
        if len(logged_gpu_errors) > self.gpu_errors_seen:
            said = logged_gpu_errors[self.gpu_errors_seen]
            self.gpu_errors_seen = len(logged_gpu_errors)
            for other in self.on_gpu:
                self.gpu_error_for[other] = said
            return said
        return self.gpu_error_for.pop(entry, None)

    def _write(self, entry: _Entry, frame) -> None:
        said = self._gpu_error(entry)
        if said is not None:
            entry.error = (f"GpuError: the GPU reported an error while its frame was in flight, "
                           f"so its files are not written: {said}")
            return
        entry.timings["render_ms"] = (time.perf_counter() - entry.submitted) * 1e3
        if frame.timings.get("frame") is not None:
            entry.timings["gpu_frame_ms"] = frame.timings["frame"]
        if self.writers is None:
            self.writers = ThreadPoolExecutor(WRITER_THREADS, thread_name_prefix="batch-writer")
        entry.writing = self.writers.submit(write_job_files, self.worker.out_dir, entry.job,
                                            frame)

    # -- records ---------------------------------------------------------------------------

    def _finished(self, entry: _Entry) -> bool:
        return entry.error is not None or (entry.writing is not None and entry.writing.done())

    def ready(self) -> list[tuple[Job, dict]]:
        """(job, record) of each job at the front that is finished, in order; never waits."""
        out = []
        while self.entries and self._finished(self.entries[0]):
            out.append(self.finish_oldest())
        return out

    def finish_oldest(self) -> tuple[Job, dict]:
        """(job, record) of the oldest job, once its files are written (or it failed)."""
        entry = self.entries[0]
        while entry.error is None and entry.writing is None:
            self._collect_oldest()  # the frames before it, then its own
        files = {}
        if entry.error is None:
            try:
                files, write_ms = entry.writing.result()
                entry.timings["write_ms"] = write_ms
            except Exception as e:  # noqa: BLE001 — a write that fails fails its job only
                entry.error = error_text(e)
                files = {}
        self.entries.popleft()
        return entry.job, self._record(entry, files)

    def _record(self, entry: _Entry, files: dict) -> dict:
        job, worker = entry.job, self.worker
        timings = dict(entry.timings, job_ms=(time.perf_counter() - entry.started) * 1e3)
        return {"job": job.id, "index": job.index, "key": job.key,
                "status": "failed" if entry.error else "done", "error": entry.error,
                "files": files, "timings": timings, "device": worker.device_name,
                "adapter_index": worker.adapter_index,
                "worker": f"{socket.gethostname()}:{os.getpid()}"}

    def close(self) -> None:
        """Stop: writes not begun are dropped, those under way end (each file whole or not
        there), and the frames in flight are forgotten; their jobs get no record, so a rerun
        renders them."""
        if self.writers is not None:
            self.writers.shutdown(wait=True, cancel_futures=True)
            self.writers = None
        self.entries.clear()
        self.on_gpu.clear()
        self.gpu_error_for.clear()
        self.loop = self.loop_key = None
