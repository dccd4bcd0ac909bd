"""One batch worker: a Renderer on one adapter, rendering jobs and writing their files.

Local worker processes and Ray actors both wrap this class, so the two engines render and write
the same bytes. The adapter is chosen by index (WGPU_IL_ADAPTER_INDEX, device.py) before the
first Renderer is made; docs/BATCH.md says why CUDA_VISIBLE_DEVICES cannot do that for Vulkan.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
import traceback
from pathlib import Path

from ..device import ADAPTER_INDEX_ENV
from ..errors import WgpuIlError
from .samplers import make_camera, make_light
from .spec import Job, load_job_scene


class JobError(WgpuIlError):
    """A job cannot be rendered as specified (e.g. an AOV its settings do not produce)."""


def file_digest(path: Path) -> dict:
    data = Path(path).read_bytes()
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def job_folder(out_dir: Path, job: Job) -> Path:
    return Path(out_dir) / job.id


def remove_stale_temporaries(out_dir: Path, job: Job) -> int:
    """Temporary files a killed writer left in the job's folder (io.atomic_path names them
    `.FILENAME.XXXXXXXX.EXT`); the visible files are always whole."""
    folder, removed = job_folder(out_dir, job), 0
    if not folder.is_dir():
        return 0
    for output in job.outputs:
        for stale in folder.glob(f".{output.filename}.*"):
            stale.unlink(missing_ok=True)
            removed += 1
    return removed


class Worker:
    """Holds one Renderer (made on the first job, reconfigured for each job's settings) and the
    scenes it has loaded; `run(job)` returns the job's manifest record and never raises."""

    def __init__(self, out_dir, base_dir=".", adapter_index: int | None = None):
        if adapter_index is not None:
            os.environ[ADAPTER_INDEX_ENV] = str(adapter_index)
        self.out_dir = Path(out_dir)
        self.base_dir = Path(base_dir)
        self.adapter_index = adapter_index
        self.renderer = None
        self.scenes: dict[str, object] = {}

    def _renderer_for(self, settings: dict):
        if self.renderer is None:
            from ..renderer import Renderer

            self.renderer = Renderer(**settings)
        else:
            self.renderer.configure(**settings)
        # a job must not depend on the one before it (reproducible whatever the order)
        self.renderer.reset_history()
        return self.renderer

    def _scene(self, ref: str):
        if ref not in self.scenes:
            self.scenes[ref] = load_job_scene(ref, self.base_dir)
        return self.scenes[ref]

    @property
    def device_name(self) -> str | None:
        return self.renderer.gpu.name if self.renderer is not None else None

    def run(self, job: Job) -> dict:
        record = {"job": job.id, "index": job.index, "key": job.key, "status": "failed",
                  "error": None, "files": {}, "timings": {}, "device": None,
                  "adapter_index": self.adapter_index,
                  "worker": f"{socket.gethostname()}:{os.getpid()}"}
        t0 = time.perf_counter()
        try:
            record["files"], record["timings"] = self._render_and_write(job)
            record["status"] = "done"
        except WgpuIlError as e:
            record["error"] = f"{type(e).__name__}: {e}"
        except Exception as e:  # noqa: BLE001 — a failed job is recorded and the batch goes on
            where = traceback.extract_tb(e.__traceback__)[-1]
            record["error"] = (f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
                               f"(at {Path(where.filename).name}:{where.lineno})")
        record["device"] = self.device_name
        record["timings"]["job_ms"] = (time.perf_counter() - t0) * 1e3
        return record

    def _render_and_write(self, job: Job):
        from .. import io

        t0 = time.perf_counter()
        renderer = self._renderer_for(job.settings)
        scene = self._scene(job.scene)
        camera, light = make_camera(job.camera), make_light(job.light)
        wanted = [o.name for o in job.outputs if o.is_buffer]
        available = renderer.buffer_names(scene, light=light)  # as render() below
        missing = [n for n in wanted if n not in available]
        if missing:
            raise JobError(f"output(s) {missing} are not produced with these settings; this "
                           f"frame has {available}")
        t1 = time.perf_counter()
        frame = renderer.render(scene, camera=camera, light=light, buffers=wanted)
        t2 = time.perf_counter()
        folder = job_folder(self.out_dir, job)
        folder.mkdir(parents=True, exist_ok=True)
        files = {}
        for output in job.outputs:
            if output.name == "image":
                data = frame.image
            elif output.name == "color":
                data = frame.color
            else:
                data = frame.buffers[output.name]
            path = io.save(folder / output.filename, data)  # whole or not at all
            files[output.filename] = file_digest(path)
        t3 = time.perf_counter()
        timings = {"setup_ms": (t1 - t0) * 1e3, "render_ms": (t2 - t1) * 1e3,
                   "write_ms": (t3 - t2) * 1e3}
        if frame.timings.get("frame") is not None:
            timings["gpu_frame_ms"] = frame.timings["frame"]
        return files, timings
