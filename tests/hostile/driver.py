"""Run a slice of the hostile cases through the CLI's main() in this one process (wgpu starts
once: ~1 s per process on lavapipe), recording per case the exit status, stdout, stderr, time,
leftover temporary files and what happened to the pre-existing output.

    python -m hostile.driver START END WORKDIR RESULTS.json [SOURCE]   (from tests/)

SOURCE: the hostile cases (default), `fuzz:SEED:COUNT` (hostile/fuzz.py's mutated files) or
`options[:K]` (its option values, every K-th), or several joined by `+`.

The parent (test_hostile.py) runs it under RLIMIT_AS and a timeout.
"""

from __future__ import annotations

import contextlib
import gc
import io as stdio
import json
import signal
import sys
import time
import traceback
from pathlib import Path

CASE_SECONDS = 60


class CaseTimeout(BaseException):
    pass


def _alarm(signum, frame):
    raise CaseTimeout


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def _output_state(path: Path | None, sentinel: bytes) -> str:
    """'absent', 'untouched', or 'image:<mean>' / 'replaced' for what is there now."""
    if path is None:
        return "n/a"
    if not path.exists():
        return "absent"
    data = path.read_bytes()
    if data == sentinel:
        return "untouched"
    if path.suffix == ".npy":  # a NaN or inf pixel is a silently wrong image
        import numpy as np

        try:
            array = np.load(path, allow_pickle=False)
        except Exception as e:
            return f"unreadable:{type(e).__name__}"
        if not np.all(np.isfinite(array)):
            return "nonfinite"
        return f"array:{float(np.asarray(array, np.float64).mean()):.4f}"
    if path.suffix == ".png":
        import imageio.v3 as iio
        import numpy as np

        try:
            image = iio.imread(path)
        except Exception as e:
            return f"unreadable:{type(e).__name__}"
        return f"image:{float(np.asarray(image, np.float64).mean()):.2f}"
    try:
        if path.suffix == ".gif":
            from PIL import Image

            with Image.open(path) as im:
                return f"video:{getattr(im, 'n_frames', 1)}"
        if path.suffix == ".mp4":
            import imageio_ffmpeg

            return f"video:{imageio_ffmpeg.count_frames_and_secs(str(path))[0]}"
    except Exception as e:
        return f"unreadable:{type(e).__name__}"
    return "replaced"


def run_case(case, folder: Path) -> dict:
    from hostile.cases import SENTINEL
    from wgpu_il.cli import main
    from wgpu_il.output import files as wio

    folder.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    output = folder / case.output if case.output else None
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_bytes(SENTINEL)
    argv = [a.replace("{d}", str(folder)) for a in case.argv]
    out, err = stdio.StringIO(), stdio.StringIO()
    t0 = time.perf_counter()
    escaped = None
    signal.alarm(CASE_SECONDS)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except CaseTimeout:
        code, escaped = -1, "timeout"
    except BaseException:  # anything that escapes main() is a failure to report
        code, escaped = -2, traceback.format_exc()
    finally:
        signal.alarm(0)
    return dict(cls=case.cls, name=case.name, code=code, stdout=out.getvalue(),
                stderr=err.getvalue(), seconds=time.perf_counter() - t0, escaped=escaped,
                leftovers=_leftovers(folder), registered=[str(p) for p in wio.live_temporaries()],
                output=_output_state(output, SENTINEL))


def source_cases(source: str) -> list:
    if "+" in source:  # several sources, one wgpu start
        return [case for part in source.split("+") for case in source_cases(part)]
    if source == "hostile":
        from hostile.cases import all_cases

        return all_cases()
    from hostile import fuzz

    if source.startswith("options"):  # options:K: every K-th of them
        return fuzz.option_fuzz_cases()[::int(source.partition(":")[2] or 1)]
    _, seed, count = source.split(":")
    return fuzz.loader_fuzz_cases(int(seed), int(count))


def main(argv):
    start, end, workdir, results = int(argv[0]), int(argv[1]), Path(argv[2]), Path(argv[3])
    signal.signal(signal.SIGALRM, _alarm)
    cases = source_cases(argv[4] if len(argv) > 4 else "hostile")[start:end]
    records = []
    for k, case in enumerate(cases, start):
        records.append(run_case(case, workdir / f"{k:04d}"))
        # main() ends with a full gc.collect() (cli/safety.py), which walks every object of
        # this long-lived process (wgpu's, the earlier cases' caches): 40-80 ms a case on
        # lavapipe, half the batch's time, where a real `wgpu-il` run starts from an empty
        # heap. What survives that collection is live; freezing it leaves the next case's
        # collection the objects that case makes, as a fresh process's would be.
        gc.freeze()
        results.write_text(json.dumps(records))  # what finished survives a crash of the batch
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
