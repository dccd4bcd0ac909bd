"""A batch worker's jobs in flight (wgpu_il/batch/pipeline.py, writing.py): the files it
writes from memory are the bytes numpy.save and a PNG decoder agree on, its manifest digests
are of those bytes, a write that fails fails its job alone with records still in job order,
and an interrupt leaves whole files and no temporaries. (That the pipelined frames equal
Renderer.render's byte for byte, in process and in worker processes, is
tests/test_batch.py's.)"""

import hashlib
import io as stdio
import re

import imageio.v3 as iio
import numpy as np
import pytest
from test_batch_local_requeue import TINY

from wgpu_il.batch import engines, expand_jobs, parse_spec
from wgpu_il.output import files as io


def test_png_and_npy_bytes_decode_to_the_arrays_written():
    """Fresh random arrays: io.png_bytes decodes (Pillow) to the same pixels, RGB and RGBA,
    and at every level; io.npy_parts is numpy.save's file byte for byte for the dtypes the
    renderer reads back."""
    from PIL import Image

    rng = np.random.default_rng()
    for channels in (3, 4):
        image = rng.integers(0, 256, (rng.integers(1, 40), rng.integers(1, 40), channels),
                             dtype=np.uint8)
        for level in (0, 1, 9):
            decoded = np.asarray(Image.open(stdio.BytesIO(io.png_bytes(image, level))))
            np.testing.assert_array_equal(decoded, image)
    for dtype, shape in ((np.float32, (7, 5, 4)), (np.uint32, (3, 3, 3)), (np.float32, (6, 2, 1))):
        array = (rng.random(shape) * 1000).astype(dtype)
        expected = stdio.BytesIO()
        np.save(expected, array)
        assert b"".join(bytes(p) for p in io.npy_parts(array)) == expected.getvalue()
        padded = np.asarray(rng.random((5, 9, 4)), np.float32)[:, 2:7]  # not contiguous
        expected = stdio.BytesIO()
        np.save(expected, padded)
        assert b"".join(bytes(p) for p in io.npy_parts(padded)) == expected.getvalue()
    with pytest.raises(io.SettingsError, match="8-bit"):
        io.png_bytes(np.zeros((2, 2, 3), np.float32))


def test_a_failed_write_fails_its_job_alone_and_an_interrupt_leaves_whole_files(tmp_path):
    """5 jobs of 32² through the in-process engine, job 1's second file unwritable (a folder
    stands where it goes): records come in job order, job 1 is failed with the writer's
    one-line error (its first file, written before, is whole) and the other jobs are done,
    their manifest digests those of the files on disk. A KeyboardInterrupt raised by the 4th
    record (Ctrl-C) ends the batch with the writes under way finished: every file there is
    whole and no temporary file is left."""
    jobs = expand_jobs(parse_spec(dict(TINY, outputs=["image", "direct", "gbuffer.normal"]),
                                  tmp_path))[:5]
    (tmp_path / jobs[1].id / "direct.npy").mkdir(parents=True)
    records = []

    def on_record(record):
        records.append(record)
        if len(records) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        engines.run_inline(jobs, tmp_path, tmp_path, on_record)
    assert [r["index"] for r in records] == [0, 1, 2, 3]
    assert [r["status"] for r in records] == ["done", "failed", "done", "done"]
    assert re.fullmatch(r"WgpuIlError: cannot write \S+direct.npy: it is a directory",
                        records[1]["error"]), records[1]["error"]
    assert records[1]["files"] == {} and (tmp_path / jobs[1].id / "image.png").is_file()
    for record in (records[0], records[2], records[3]):
        assert sorted(record["files"]) == ["direct.npy", "gbuffer.normal.npy", "image.png"]
        for name, info in record["files"].items():
            data = (tmp_path / record["job"] / name).read_bytes()
            assert info == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    for path in tmp_path.rglob("*.npy"):
        if path.is_file():
            assert np.load(path).shape[:2] == (32, 32)
    for path in tmp_path.rglob("*.png"):
        assert iio.imread(path).shape == (32, 32, 3)
    assert not [p for p in tmp_path.rglob(".*")] and io.live_temporaries() == []
