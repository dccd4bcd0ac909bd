"""Where the batch's workers run: in this process, in local worker processes (one per GPU by
default), or as Ray actors. Every engine calls `on_record(record)` in the main process for each
job as it ends; only the main process writes the manifest.

Each local worker or actor owns one Renderer on one adapter chosen by index
(WGPU_IL_ADAPTER_INDEX): Vulkan enumerates every physical device whatever CUDA_VISIBLE_DEVICES
says, so an environment that hides CUDA devices does not keep two Vulkan processes off one GPU.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import socket
import sys
import time
import warnings
from multiprocessing import connection
from pathlib import Path

from ..core.messages import warn
from ..errors import WgpuIlError
from ..output import files as io
from ..output.files import restore_signal_handlers
from .manifest import LOCK
from .schedule import JobQueue
from .worker import END, Worker, remove_stale_temporaries

#: replacement worker processes started after crashes (a segfault in a driver) before giving up
MAX_RESTARTS = 4
#: the error of a job that no local worker process was left to render
NO_WORKER_LEFT = "no worker process is left to render it (each died: see the warnings)"


def gpu_adapter_count() -> int:
    """Real GPU adapters among those WGPU_IL_BACKEND/WGPU_IL_ADAPTER allow (0 on lavapipe)."""
    from ..gpu.device import candidate_adapters

    return sum(a.info.get("adapter_type") != "CPU" for a in candidate_adapters())


def default_workers() -> int:
    return max(1, gpu_adapter_count())


def _failed(job, error: str) -> dict:
    return {"job": job.id, "index": job.index, "key": job.key, "status": "failed",
            "error": error, "files": {}, "timings": {}, "device": None}


# -- in this process ---------------------------------------------------------------------------


def run_inline(jobs, out_dir, base_dir, on_record, adapter_index=None):
    """One worker in this process: no start-up cost, the default on a single adapter."""
    worker = Worker(out_dir, base_dir, adapter_index)
    jobs = iter(jobs)
    events = worker.stream(lambda block: next(jobs, END))
    try:
        # This process renders: a Ctrl-C or SIGTERM raised wherever the main thread is landed
        # inside wgpu-py (a buffer being mapped, a frame half recorded) and left a GPU wait
        # that never ends: 2 of 14 signalled 400-job batches hung at 100 % CPU until a second
        # signal. Noted instead, it is raised between two events of the stream, where no
        # GPU call is under way (a second signal still acts at once).
        with io.deferred_interrupts():
            for event in events:
                if event[0] == "record":
                    on_record(event[2])
                io.raise_pending_interrupt()
    finally:
        events.close()  # an interrupt: the writes under way end before this returns


# -- local worker processes --------------------------------------------------------------------


def _die_with_parent():
    """Linux: SIGKILL this worker when the batch process dies, even by SIGKILL, so no orphan
    keeps writing into a folder that a resumed batch is filling."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def worker_process_main(out_dir, base_dir, adapter_index, jobs, results):
    """A local worker process: renders the jobs the pipe `jobs` brings as (job, alone) until
    None, sending ("start", job index) on `results` as it begins each and ("record", job
    index, record) once its files are written. It renders a job while the one before it is
    written (Worker.stream), so two jobs may be started at once, except a job sent `alone`,
    which it renders with no other in flight; it takes a job only when the pipe has one
    ready, else it finishes the oldest, whose record brings the next."""
    import threading

    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the batch process's to handle
    sending = threading.Lock()  # writer threads warn too (io.publish): one message at a time

    def send(message):
        with sending:
            results.send(message)

    def forward_warning(message, category, filename, lineno, file=None, line=None):
        # to the batch process, which says it as its own (one line, each distinct one once):
        # printed here, a warning was Python's two lines with a source line, once per worker
        # (a scene's load warnings, which the batch process had said already, N times more)
        with contextlib.suppress(OSError):
            # with what the batch process says once by (core.messages.warn's once_as): each
            # worker's first hard-linked file is another, and said once a run, it was once
            # a worker
            send(("warning", None, str(message), getattr(message, "once_as", None)))

    warnings.showwarning = forward_warning
    worker = Worker(out_dir, base_dir, adapter_index)

    def take(block: bool):
        if not block and not jobs.poll():
            return None
        try:
            job = jobs.recv()
        except EOFError:  # the batch process closed its end: it is gone
            return END
        return END if job is None else job  # (job, alone)

    try:
        for event in worker.stream(take):
            send((event[0], event[1].index, *event[2:]))
    except OSError:  # BrokenPipeError: the batch process is gone (PR_SET_PDEATHSIG kills us)
        return


class _WorkerProcess:
    """One local worker process and its own two pipes (jobs in, results out). Own pipes, not
    queues shared by every worker: a worker killed while writing would leave a shared queue's
    lock held (every other worker then blocks) or half a message in it, and jobs taken from a
    shared queue by a worker that dies before saying "start" would be lost to the batch."""

    def __init__(self, ctx, slot: int, adapter_index, out_dir, base_dir):
        job_reader, self.jobs = ctx.Pipe(duplex=False)
        self.results, result_writer = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=worker_process_main, daemon=True, args=(
            str(out_dir), str(base_dir), adapter_index, job_reader, result_writer))
        self.process.start()
        # the worker's ends, closed here: else its death would never read as EOF
        job_reader.close()
        result_writer.close()
        self.slot, self.adapter_index = slot, adapter_index
        #: job index → time.monotonic() of its "start", until its record (two at most: it
        #: renders one while the one before it is written)
        self.rendering: dict[int, float] = {}
        self.broken = False  # a pipe to it read EOF or refused a write: it died
        self.hung = None  # why it was killed for taking too long (job_timeout), if it was

    def send(self, job, alone: bool = False) -> None:
        """`job` (None: no more), `alone`: to be rendered with no other job in flight."""
        try:
            self.jobs.send(None if job is None else (job, alone))
        except OSError:  # BrokenPipeError: it died; the main loop sees its sentinel
            self.broken = True

    def receive(self) -> list:
        """The messages it has sent so far (all of them, once it is dead)."""
        messages = []
        try:
            while self.results.poll():
                messages.append(self.results.recv())
        except (EOFError, OSError):  # EOF, or a message cut short by its death
            self.broken = True
        return messages

    def kill_if_hung(self, job_timeout: float | None, now: float) -> None:
        """SIGKILL it if it has rendered one job for longer than `job_timeout` seconds (a
        driver that never returns): the main loop then loses it as a dead worker."""
        if (job_timeout is not None and self.hung is None
                and any(now - started > job_timeout for started in self.rendering.values())):
            self.hung = f"no result {job_timeout:g} s after it started the job: killed"
            self.process.kill()

    def how_it_ended(self) -> str:
        self.process.join(5)  # its pipe read EOF (or kill_if_hung killed it): it is exiting
        if self.hung is not None:
            return self.hung
        if self.process.exitcode is None:
            self.process.kill()
            self.process.join(5)
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"

    def close(self) -> None:
        self.jobs.close()
        self.results.close()


def run_processes(jobs, out_dir, base_dir, on_record, workers: int, adapter_indices=None,
                  job_timeout: float | None = None):
    """`workers` processes, worker i on adapter adapter_indices[i] (default: i modulo the GPU
    count, or no index on a machine without GPUs), IN_FLIGHT_PER_WORKER jobs handed to each
    at a time. A worker that dies (a driver segfault, an OOM kill) is replaced on the same
    adapter (MAX_RESTARTS times in all; after that its jobs go to the workers left) with one
    warning, and the jobs it held go back to the front of the line: the one it had started
    counts an attempt (started MAX_JOB_ATTEMPTS times, it fails), the ones queued behind it
    do not. Each record carries `attempts` (the workers that started the job). With no worker
    left, every job not done fails saying so. `job_timeout`: seconds one job may take before
    its worker counts as hung, is killed and is lost the same way (None: no limit)."""
    if adapter_indices is None:
        gpus = gpu_adapter_count()
        adapter_indices = [i % gpus for i in range(workers)] if gpus else [None] * workers
    ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold a device
    line = JobQueue(jobs, len(adapter_indices))
    by_index = {job.index: job for job in jobs}
    unfinished = set(by_index)  # jobs without a record yet
    #: jobs a worker had started together with another when it died: which of them killed
    #: it is not known, so each is rendered alone from then on (else a job started beside
    #: one that kills every worker would fail with it after MAX_JOB_ATTEMPTS)
    alone: set[int] = set()
    live: dict[int, _WorkerProcess] = {}  # slot → its worker process
    restarts = 0

    def start(slot):
        live[slot] = _WorkerProcess(ctx, slot, adapter_indices[slot], out_dir, base_dir)

    def end(index, record):
        record["attempts"] = line.attempts.get(index, 0)
        unfinished.discard(index)
        on_record(record)

    def take(worker, message):
        kind, index = message[0], message[1]
        if kind == "warning":  # the worker's (forward_warning): said here, once
            warn(message[2], once_as=message[3])
        elif kind == "start":
            worker.rendering[index] = time.monotonic()
            line.attempt(by_index[index])
        else:
            worker.rendering.pop(index, None)
            line.finish(worker.slot, by_index[index])
            end(index, message[2])

    def lose(worker):
        nonlocal restarts
        slot, how, pid = worker.slot, worker.how_it_ended(), worker.process.pid
        for message in worker.receive():  # what it sent before it died
            take(worker, message)
        worker.close()
        del live[slot]
        work_left = line.waiting or any(line.has_tries_left(j) for j in line.held[slot])
        if restarts < MAX_RESTARTS and work_left:
            restarts += 1
            start(slot)
            fate = f"a replacement starts: {len(live)} worker process(es) at work"
        else:
            line.close(slot)
            fate = (f"its jobs go to the {len(live)} worker process(es) left" if live
                    else "no worker process is left")
        rendering = [by_index[index] for index in worker.rendering]  # in the order started
        if len(rendering) > 1:
            alone.update(job.index for job in rendering)
        doing = (f"while rendering job {' and '.join(job.id for job in rendering)}"
                 if rendering else "before it started a job")
        adapter = "" if worker.adapter_index is None else f" (adapter {worker.adapter_index})"
        ended = "hung" if worker.hung else "died"
        warn(f"worker process {pid}{adapter} {ended} ({how}) {doing}; {fate}")
        for job in rendering:  # a write it cut short left a temporary file; it is dead
            remove_stale_temporaries(out_dir, job)
        for job in reversed(list(line.held[slot])):  # last first: they stay in their order
            if line.retry(slot, job):
                continue
            tries = line.attempts.get(job.index, 0)
            if job not in rendering:
                error = NO_WORKER_LEFT
            elif tries > 1:
                error = (f"worker process {pid} {ended} ({how}) while rendering it (after "
                         f"{tries} attempts: each worker process that started it died or hung)")
            else:
                error = f"worker process {pid} {ended} ({how}) while rendering it"
            end(job.index, {**_failed(job, error), "adapter_index": worker.adapter_index,
                            "worker": f"{socket.gethostname()}:{pid}"})

    try:
        for slot in range(len(adapter_indices)):
            start(slot)
        while unfinished and live:
            for slot, job in line.hand_out():
                live[slot].send(job, job.index in alone)
            workers_now = list(live.values())
            # a timeout only so that a Ctrl-C another thread (tqdm's monitor) took is raised
            # here within a second (Python runs signal handlers in the main thread), and a hung
            # worker is seen within a quarter of job_timeout
            ready = set(connection.wait([w.results for w in workers_now]
                                        + [w.process.sentinel for w in workers_now],
                                        timeout=min(1.0, (job_timeout or 4.0) / 4)))
            for worker in workers_now:
                if worker.results in ready:
                    for message in worker.receive():
                        take(worker, message)
                if worker.broken or worker.process.sentinel in ready:
                    lose(worker)
                else:
                    worker.kill_if_hung(job_timeout, time.monotonic())
        for index in sorted(unfinished):  # no worker is left
            end(index, _failed(by_index[index], NO_WORKER_LEFT))
        for worker in live.values():
            worker.send(None)  # done: it exits and lets its device go
        for worker in live.values():
            worker.process.join(5)
    finally:
        for worker in live.values():
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in live.values():
            worker.process.join(5)
            worker.close()


# -- Ray -------------------------------------------------------------------------------------


#: the driver's settings that a Ray actor's Renderer reads from its environment. An actor on
#: another machine inherits the environment of that machine's `ray start`, not the driver's, so
#: these are passed along (as a runtime_env, only when set: an empty one costs nothing)
FORWARDED_ENV = ("WGPU_IL_BACKEND", "WGPU_IL_ADAPTER", "WGPU_IL_MEMORY_BUDGET_MB",
                 "WGPU_IL_PASS_LABELS")


class RayWorker:
    """A Worker as a Ray actor. With num_gpus=1 Ray hands it one GPU id of its node (and sets
    CUDA_VISIBLE_DEVICES to it, which Vulkan ignores): that id is the adapter index. Its records
    carry the Ray node id, which tells apart two nodes of one host that share a hostname."""

    def __init__(self, out_dir, base_dir, use_gpu: bool, token: str | None = None):
        import ray

        self.node_id = ray.get_runtime_context().get_node_id()
        # the folder the driver writes, seen from this node? (DIR/manifest.lock holds the
        # batch's token); else its files would land on this machine's own disk, and every
        # rerun would render them again
        lock = Path(out_dir) / LOCK
        try:
            seen = lock.read_text() if token is not None else None
        except OSError:
            seen = ""
        self.unshared = None if seen == token else (
            f"{out_dir} on {socket.gethostname()} (Ray node {self.node_id[:12]}) is not the "
            f"folder this batch writes ({LOCK} there lacks its token): --out must be shared "
            "storage mounted at the same path on every node")
        index = None
        if use_gpu:
            ids = ray.get_gpu_ids()
            if ids and not str(ids[0]).isdigit():
                raise WgpuIlError(f"Ray gave this actor GPU id {ids[0]!r}, not an index: start "
                                  "Ray with CUDA_VISIBLE_DEVICES unset or set to indices")
            index = int(ids[0]) if ids else None
        self.worker = Worker(out_dir, base_dir, index)

    def run(self, job):
        if self.unshared:  # the driver sends this actor no more jobs
            return {**_failed(job, self.unshared), "node": self.node_id, "unusable": True,
                    "worker": f"{socket.gethostname()}:{os.getpid()}"}
        return {**self.worker.run(job), "node": self.node_id}


def _connect_ray(ray, address: str | None, workers: int | None) -> bool:
    """Join the cluster at `address` (RAY_ADDRESS when none is given), or start a Ray instance
    here; True when this call started the connection (and so must end it)."""
    if ray.is_initialized():
        return False
    given = "--ray" if address else "RAY_ADDRESS"
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        _check_reachable(address)
    # ray.init installs its own SIGTERM handler (sys.exit(15)) and never puts the previous one
    # back: the batch's SIGTERM-as-interrupt (exit 143, temporaries removed) would be lost
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        if address:
            # WARNING: no "Connecting to existing Ray cluster" INFO lines in the CLI's output
            try:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
            except ValueError as e:  # Ray's parse of it ("Invalid address format: 10.0.0.1"):
                # an internal error before
                raise WgpuIlError(f"{given} {address!r} is no Ray address ({e}): give HOST:PORT "
                                  "(e.g. 10.0.0.1:6379), ray://HOST:PORT or auto") from None
        else:
            # "local": a fresh instance even where `ray start` runs on this machine; plain
            # ray.init() would join that cluster and then refuse num_cpus (a ValueError)
            ray.init(address="local", include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING, num_cpus=max(os.cpu_count() or 1, workers or 1))
    except ConnectionError as e:
        raise WgpuIlError(f"cannot reach the Ray cluster at {address}: {e}; start it with "
                          "`ray start --head` or leave the address out") from None
    finally:
        restore_signal_handlers(handlers)
    return True


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """A HOST:PORT (or ray://HOST:PORT) that takes no TCP connection is one line at once:
    ray.init waited for it for minutes (past 2 here), printing Ray's own multi-line retry
    logs, before it gave up. "auto" and other forms are left to Ray."""
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        why = "no answer" if isinstance(e, TimeoutError) else (e.strerror or str(e)).lower()
        raise WgpuIlError(f"cannot reach the Ray cluster at {address} ({why}): start it with "
                          "`ray start --head --port=PORT` there, or leave the address out for "
                          "a Ray instance of this batch") from None


def ray_actor_count(ray, workers: int | None) -> tuple[int, bool]:
    """(actors, use GPUs): one per GPU of the cluster with GPUs, else one per node that has a
    CPU (lavapipe spreads a frame over its machine's cores already); `workers` asks for
    another count. Never more than can run at once: an actor holds its GPU and CPU for its
    life, so one beyond them would never start and the jobs queued on it would wait forever."""
    resources = ray.cluster_resources()
    gpus, cpus = int(resources.get("GPU", 0)), int(resources.get("CPU", 0))
    if cpus < 1:
        raise WgpuIlError("the Ray cluster has no CPU for an actor (each takes 1): start its "
                          "nodes with `ray start ... --num-cpus=N`, N ≥ 1")
    alive = [n.get("Resources", {}) for n in ray.nodes() if n.get("Alive")]
    if gpus:
        # per node: an actor takes one GPU and one CPU of the same machine, so a node of 4 GPUs
        # and 1 CPU holds one actor, whatever CPUs another node has
        possible = sum(min(int(r.get("GPU", 0)), int(r.get("CPU", 0))) for r in alive)
        default = gpus
        if possible < 1:
            raise WgpuIlError("no node of the Ray cluster has both a GPU and a CPU for an actor "
                              "(each takes 1 of each): start the GPU nodes with `ray start ... "
                              "--num-cpus=N`, N ≥ 1")
    else:
        nodes = [r for r in alive if r.get("CPU", 0) >= 1]
        possible, default = cpus, max(1, len(nodes))
    wanted = workers or default
    count = min(wanted, possible)
    if count < wanted:
        asked = f"--workers {workers}" if workers else f"one actor per GPU ({gpus})"
        warn(f"{asked}: the Ray cluster has {gpus} GPU(s) and {cpus} CPU(s), "
             f"room for {count} actor(s) (a GPU and a CPU of one node each with GPUs); "
             f"starting {count}")
    return count, gpus > 0


def run_ray(jobs, out_dir, base_dir, on_record, address: str | None = None,
            workers: int | None = None, job_timeout: float | None = None):
    """The jobs on Ray actors: on the cluster at `address`, or on a Ray instance started here.
    One actor per GPU of the cluster (num_gpus=1 each) or, without GPUs (lavapipe), one per
    node (num_gpus=0), spread over the nodes. Actors write the files themselves, so on several
    machines DIR must be shared storage mounted at the same path. An actor that dies (its node
    dropped out) or cannot see DIR gets no more jobs, and its jobs in flight go to the actors
    left (_schedule_on_actors), as do those of an actor killed for taking more than
    `job_timeout` seconds over one job."""
    try:
        import ray
    except ImportError:
        raise WgpuIlError("--ray needs Ray: pip install 'wgpu_il[distributed]'") from None
    started_here = _connect_ray(ray, address, workers)
    try:
        count, use_gpu = ray_actor_count(ray, workers)
        count = min(count, len(jobs))  # an actor without a job would only start up
        env = {name: os.environ[name] for name in FORWARDED_ENV if os.environ.get(name)}
        options = {"num_gpus": 1 if use_gpu else 0, "num_cpus": 1,
                   "scheduling_strategy": "SPREAD"}  # one per node before two on one
        if env:
            options["runtime_env"] = {"env_vars": env}
        actor_class = ray.remote(**options)(RayWorker)
        token = f"{socket.gethostname()}:{os.getpid()}:{time.time_ns()}"
        (Path(out_dir) / LOCK).write_text(token)  # the lock stays held: same file, same inode
        actors = [actor_class.remote(str(Path(out_dir).resolve()), str(Path(base_dir).resolve()),
                                     use_gpu, token) for _ in range(count)]
        _schedule_on_actors(ray, actors, jobs, on_record, job_timeout)
    finally:
        if started_here:
            ray.shutdown()


def _schedule_on_actors(ray, actors, jobs, on_record, job_timeout: float | None = None):
    """`jobs` over Ray `actors` (schedule.JobQueue: IN_FLIGHT_PER_WORKER on each, round robin);
    on_record gets each job's record with its `attempts` (the actors it was sent to). An actor
    that turns out unusable (its `unusable` record: it cannot see DIR) or gone (RayActorError,
    which ActorUnavailableError is) gets no more jobs, and the jobs it held go back to the
    front of the line for the actors left, each sent MAX_JOB_ATTEMPTS times at most; with no
    actor left, a job fails with its own error and the jobs never sent with one line saying
    so. A job that fails inside the renderer (a bad scene, a GPU limit) is a record like any
    other: its actor is fine, and rendering it again would fail again. An actor that takes
    more than `job_timeout` seconds over one job (its clock starts when the job before it on
    that actor ends: an actor runs its jobs in order) is killed and lost the same way."""
    line = JobQueue(jobs, len(actors))
    in_flight = {}  # object ref → (actor number, job)
    seen_on: dict[int, tuple] = {}  # actor number → (node id, worker) of its last record
    started: dict[int, float] = {}  # actor number → when the job it runs now began, about
    hung: dict[int, str] = {}  # actor number → why it was killed (job_timeout)

    def busy(slot) -> bool:
        return any(s == slot for s, _ in in_flight.values())

    def fill():
        for slot, job in line.hand_out():
            line.attempt(job)  # an actor cannot say when it starts a job: each send counts
            if not busy(slot):
                started[slot] = time.monotonic()
            in_flight[actors[slot].run.remote(job)] = (slot, job)

    def kill_the_hung():
        now = time.monotonic()
        for slot in {s for s, _ in in_flight.values()} - hung.keys():
            if now - started[slot] > job_timeout:
                head = next(j for s, j in in_flight.values() if s == slot)
                hung[slot] = (f"no result {job_timeout:g} s after it started job {head.id}: "
                              "killed")
                ray.kill(actors[slot], no_restart=True)  # its jobs then fail: RayActorError

    fill()
    while in_flight:
        tick = None if job_timeout is None else min(1.0, job_timeout / 4)
        done, _ = ray.wait(list(in_flight), num_returns=1, timeout=tick)
        if not done:
            kill_the_hung()
            continue
        slot, job = in_flight.pop(done[0])
        if busy(slot):
            started[slot] = time.monotonic()  # its next job begins
        lost = None  # why this actor can render nothing more
        try:
            record = ray.get(done[0])
            seen_on[slot] = (record.get("node"), record.get("worker"))
            if record.pop("unusable", False):
                lost = record["error"]
        except ray.exceptions.RayError as e:
            node, worker = seen_on.get(slot, (None, None))
            error = f"Ray: {type(e).__name__}: {str(e).splitlines()[0]}"
            record = {**_failed(job, error), "node": node, "worker": worker}
            if slot in hung:
                record["error"] = f"the Ray actor on node {(node or '?')[:12]} hung ({hung[slot]})"
                lost = record["error"]
            elif isinstance(e, ray.exceptions.RayActorError):
                # gone for good (actors are not restarted): a job sent to it would fail at
                # once, and the dead actor would drain the queue into failures
                lost = f"the Ray actor on node {(node or '?')[:12]} is gone ({error})"
        if lost is None:
            line.finish(slot, job)
        else:
            if slot not in line.closed:
                line.close(slot)
                left = line.open_slots
                warn(f"{lost}; its jobs go to the {left} Ray actor(s) left" if left
                     else f"{lost}; no Ray actor is left")
            if line.retry(slot, job):  # next in line, for an actor that is left
                fill()
                continue
            tries = line.attempts[job.index]
            if tries > 1:
                record["error"] += (f" (after {tries} attempts: each actor it was sent to died, "
                                    "hung or could not see DIR)")
        record["attempts"] = line.attempts[job.index]
        on_record(record)
        fill()
        if line.waiting and not in_flight:  # every actor died
            for job in line.take_waiting():
                on_record({**_failed(job, "no Ray actor is left to render it (each died, or "
                                          "cannot see DIR: see the first error)"),
                           "attempts": line.attempts.get(job.index, 0)})
