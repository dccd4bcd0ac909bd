"""What tests/test_batch_local_requeue.py runs in its local worker processes: the real
engines.worker_process_main (its pipes and messages, PR_SET_PDEATHSIG, SIGINT ignored) around a
Worker that renders nothing and SIGKILLs its own process on the jobs DIR/fake_worker.json lists,
as a driver crash that only those jobs provoke would. Without a GPU device and its pipelines a
process starts in about a second instead of several."""

import json
import os
import signal
import socket
import time
from pathlib import Path

PLAN = "fake_worker.json"


def write_plan(out_dir: Path, crash_on=(), hang_on=(), die_before_first_job=False,
               overlap=False):
    """crash_on: job indices whose worker dies while rendering them; hang_on: job indices whose
    worker never finishes them (it writes DIR/hanging-PID first); die_before_first_job: the
    first worker process to start dies before it reads a job (holding the jobs sent to it);
    overlap: a worker starts the next job before the record of the one it renders."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    (Path(out_dir) / PLAN).write_text(json.dumps({
        "crash_on": sorted(crash_on), "hang_on": sorted(hang_on),
        "die_before_first_job": die_before_first_job, "overlap": overlap}))


class CrashingWorker:
    def __init__(self, out_dir, base_dir=".", adapter_index=None):
        plan = json.loads((Path(out_dir) / PLAN).read_text())
        self.crash_on, self.hang_on = set(plan["crash_on"]), set(plan["hang_on"])
        self.overlap, self.ended = plan.get("overlap", False), False
        self.out_dir, self.adapter_index = Path(out_dir), adapter_index

    def run(self, job) -> dict:
        if job.index in self.crash_on:
            os.kill(os.getpid(), signal.SIGKILL)
        if job.index in self.hang_on:
            (self.out_dir / f"hanging-{os.getpid()}").touch()
            time.sleep(3600)
        return {"job": job.id, "index": job.index, "key": job.key, "status": "done",
                "error": None, "files": {}, "timings": {}, "device": "fake",
                "adapter_index": self.adapter_index,
                "worker": f"{socket.gethostname()}:{os.getpid()}"}


    def stream(self, take):
        """Worker.stream's events: one job at a time ("start", then its record), or with the
        plan's `overlap` as the real worker does, the next job started (when the pipe has one
        and neither is to be rendered alone) before the first one's record."""
        from wgpu_il.batch.worker import END

        while (first := take(block=True)) is not END:
            first, alone = first
            yield ("start", first)
            held = [first]
            if self.overlap and not alone:
                second = take(block=False)
                if second is END:
                    self.ended = True
                elif second is not None and not second[1]:
                    yield ("start", second[0])
                    held.append(second[0])
                elif second is not None:  # to be rendered alone: after the first
                    yield ("record", first, self.run(first))
                    yield ("start", second[0])
                    held = [second[0]]
            for job in held:
                yield ("record", job, self.run(job))
            if self.ended:
                return


def crashing_worker_main(out_dir, base_dir, adapter_index, jobs, results):
    from wgpu_il.batch import engines

    if json.loads((Path(out_dir) / PLAN).read_text())["die_before_first_job"]:
        try:
            os.close(os.open(Path(out_dir) / "died-before-first-job", os.O_CREAT | os.O_EXCL))
            os.kill(os.getpid(), signal.SIGKILL)
        except FileExistsError:  # another worker was first
            pass
    engines.Worker = CrashingWorker  # this process's own engines module: the batch's is untouched
    engines.worker_process_main(out_dir, base_dir, adapter_index, jobs, results)
