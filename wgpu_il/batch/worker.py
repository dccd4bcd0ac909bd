"""One batch worker: a Renderer on one adapter, rendering jobs and writing their files.

Local worker processes and Ray actors both wrap this class, so the engines render and write
the same bytes. The adapter is chosen by index (WGPU_IL_ADAPTER_INDEX, gpu/device.py) before the
first Renderer is made; docs/BATCH.md says why CUDA_VISIBLE_DEVICES cannot do that for Vulkan.
`run(job)` renders one job and returns its record (Ray actors); `stream(take)` keeps several
jobs in flight, the GPU rendering the next while threads write the files of the last
(pipeline.py; the in-process engine and local worker processes).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from ..errors import SceneError
from ..gpu.device import ADAPTER_INDEX_ENV
from ..output import files as io
from .pipeline import JOBS_IN_FLIGHT, JobPipeline
from .spec import Job, load_job_scene, scene_digest
from .writing import job_folder

#: what a stream's `take` returns once no job will come
END = object()


def remove_stale_temporaries(out_dir: Path, job: Job) -> int:
    """Temporary files a killed writer left in the job's folder (io.atomic_path names them
    `.FILENAME.XXXXXXXX.EXT`, FILENAME cut short in a long name: io.temporary_prefix); the
    visible files are always whole."""
    folder, removed = job_folder(out_dir, job), 0
    if not folder.is_dir():
        return 0
    for output in job.outputs:
        for stale in folder.glob(io.temporary_glob(output.filename)):
            with contextlib.suppress(OSError):  # (a read-only folder: the job's write says so)
                stale.unlink(missing_ok=True)
                removed += 1
    return removed


class Worker:
    """Holds one Renderer (made on the first job, reconfigured for each job's settings) and the
    scenes it has loaded; `run(job)` returns the job's manifest record and never raises."""

    def __init__(self, out_dir, base_dir=".", adapter_index: int | None = None):
        if adapter_index is not None:
            os.environ[ADAPTER_INDEX_ENV] = str(adapter_index)
        from ..lights.kinds import load_light_kind_plugins

        load_light_kind_plugins()  # a spawned process or actor has only the installed kinds
        self.out_dir = Path(out_dir)
        self.base_dir = Path(base_dir)
        self.adapter_index = adapter_index
        self.renderer = None
        self.scenes: dict[str, object] = {}
        self.digests: dict[str, str | None] = {}  # scene_digest of each file as it was loaded
        self.pipeline = JobPipeline(self)

    def renderer_for(self, settings: dict):
        if self.renderer is None:
            from ..renderer import Renderer

            self.renderer = Renderer(**settings)
        else:
            self.renderer.configure(**settings)
        # a job must not depend on the one before it (reproducible whatever the order)
        self.renderer.reset_history()
        return self.renderer

    def scene(self, ref: str, digest: str | None = None):
        """The scene `ref`, loaded once; `digest`: its file's scene_digest when the batch
        began, which the file loaded must still have (else the job would render other content
        than its manifest line says, and a rerun would take it as done)."""
        if ref not in self.scenes:
            # loaded, then hashed: a file gone says so (the loader's line), and one that
            # changes between the two fails its jobs rather than passing with the old digest
            scene = load_job_scene(ref, self.base_dir)
            self.digests[ref] = scene_digest(ref, self.base_dir) if digest else None
            self.scenes[ref] = scene
        if digest and self.digests[ref] != digest:
            raise SceneError(f"scene file {ref} changed since the batch began (its sha256 is "
                             f"not the one its jobs were drawn for): run the batch again "
                             "(with --update) once the file is as it should be")
        return self.scenes[ref]

    @property
    def device_name(self) -> str | None:
        return self.renderer.gpu.name if self.renderer is not None else None

    def run(self, job: Job) -> dict:
        """Render `job` and write its files: its record (status done or failed)."""
        self.pipeline.start(job)
        return self.pipeline.finish_oldest()[1]

    def stream(self, take, in_flight: int = JOBS_IN_FLIGHT):
        """Render the jobs `take(block)` gives, up to `in_flight` at once, yielding
        ("start", job) as each begins and ("record", job, record) as each ends, in job order.
        `take(block=False)` returns None when no job is there yet (the stream then finishes
        its oldest job rather than wait), END when none will come; `take(block=True)` (with
        nothing in flight) waits for one. A job may come as (job, alone): alone=True renders
        it with no other job in flight (engines.run_processes: a job whose worker died while
        it had several started). Closed early (an interrupt), the writes under way end and
        the jobs not recorded are dropped."""
        pipeline, ended = self.pipeline, False
        try:
            while True:
                if not ended and len(pipeline) < in_flight:
                    job = take(block=len(pipeline) == 0)
                    alone = False
                    if isinstance(job, tuple):
                        job, alone = job
                    if job is END:
                        ended = True
                    elif job is not None:
                        while alone and len(pipeline):  # the jobs before it end first
                            yield ("record", *pipeline.finish_oldest())
                        yield ("start", job)
                        pipeline.start(job)
                        if alone:
                            yield ("record", *pipeline.finish_oldest())
                        for done in pipeline.ready():
                            yield ("record", *done)
                        continue
                if len(pipeline):
                    yield ("record", *pipeline.finish_oldest())
                elif ended:
                    return
        finally:
            if len(pipeline):
                pipeline.close()
