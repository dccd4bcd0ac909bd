"""A job's files from its rendered Frame: encoded once in memory, hashed from those bytes and
written whole or not at all (io.save_bytes: a temporary file, its size checked, renamed).

Before, each file was written by io.save (PNG through imageio and Pillow at zlib level 6, then
decoded again to check it) and read back from disk to be hashed: cProfile of 300 jobs of 512²
(image + 4 AOVs) in one worker on an H100 gave 43 ms a job to the PNG encode, 5 ms to its
check decode and 20 ms to reading and hashing the files, of 133 ms a job. Here the manifest's
sha256 is of the very bytes written (the same digest a read-back gives), an .npy is numpy.save's
bytes written from the array's own memory, and the PNG is io.png_bytes at BATCH_PNG_LEVEL.
EXR is written by OpenEXR to a file (it has no in-memory writer here), so it is still read
back to be hashed. Writer threads (pipeline.py) run this: zlib, hashlib, numpy and file writes
release the GIL.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from ..output import files as io
from .spec import Job

#: zlib level of the batch's PNGs. 1 rather than zlib's default 6: a 512² Cornell box render
#: (lavapipe machine, loaded) encodes in 40 ms to 171 KB, against 167 ms and 111 KB at level 6
#: and 240 ms and 114 KB through imageio/Pillow (before): 1.5× the PNG's bytes, 0.3 % of a job
#: of 512² with 4 float AOVs (16.9 MB), for a sixth of the time
#: (benchmarks/results/batch-pipelined-lavapipe.md). PNG is lossless at every level: the
#: pixels are the same.
BATCH_PNG_LEVEL = 1


def file_digest(path: Path) -> dict:
    """bytes and sha256 of a file on disk (what the manifest records of each file)."""
    data = Path(path).read_bytes()
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def parts_digest(parts) -> dict:
    """What file_digest gives for the file holding `parts`, from memory."""
    sha, size = hashlib.sha256(), 0
    for part in parts:
        sha.update(part)
        size += len(memoryview(part).cast("B"))
    return {"bytes": size, "sha256": sha.hexdigest()}


def job_folder(out_dir: Path, job: Job) -> Path:
    return Path(out_dir) / job.id


def output_data(frame, output) -> np.ndarray:
    if output.name == "image":
        return frame.image
    if output.name == "color":
        return frame.color
    return frame.buffers[output.name]


def encoded(path: Path, data: np.ndarray):
    """The file's bytes as parts, or None where io.save must write it (EXR; anything
    png_bytes does not take, for io.save's own message)."""
    suffix = path.suffix.lower()
    if suffix == ".npy" and not np.asarray(data).dtype.hasobject:
        return io.npy_parts(data)
    if (suffix == ".png" and data.dtype == np.uint8 and data.ndim == 3
            and data.shape[2] in (3, 4)):
        return [io.png_bytes(data, BATCH_PNG_LEVEL)]
    return None


def write_job_files(out_dir: Path, job: Job, frame) -> tuple[dict, float]:
    """Every output of `job` from `frame` into its folder, in the spec's order; (filename →
    {bytes, sha256}, write ms). The first file that cannot be written raises (OutputError),
    and the files before it stay whole: the job is recorded failed and renders again."""
    t0 = time.perf_counter()
    folder = job_folder(out_dir, job)
    # a file in the way is one line naming it (it was "FileExistsError: [Errno 17] File
    # exists: ... (at pathlib.py:1116)" in the record and the summary)
    io.make_folder(folder, f"job {job.id}")
    files = {}
    for output in job.outputs:
        path = io.check_output_path(folder / output.filename)
        data = output_data(frame, output)
        parts = encoded(path, data)
        if parts is None:
            files[output.filename] = file_digest(io.save(path, data, sync=False))
        else:
            io.save_bytes(path, parts, sync=False)
            files[output.filename] = parts_digest(parts)
    # each file's bytes were fsync'd before its rename (io.publish); the folder's entries once
    # here, for all of them, before the manifest line says the job is done: a power cut then
    # never leaves a "done" line over a rename that did not reach the disk (an .npy of the
    # same size rendered again by --update would pass as the new one). Once a job, not once a
    # file: each folder fsync was ~3 ms on this machine (measured in io.publish)
    io.sync_folder(folder)
    return files, (time.perf_counter() - t0) * 1e3
