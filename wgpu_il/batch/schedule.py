"""The bookkeeping both multi-worker engines share (engines.run_processes for local worker
processes, engines.run_ray for Ray actors): the jobs waiting, in order; the jobs each worker
slot holds; how many times each job was tried; and what a lost worker's jobs become.

A worker that is lost (a driver segfault, an OOM kill, a node that drops out) hands its jobs
back to the front of the line for the workers left, so the batch finishes without them. Each
job is tried MAX_JOB_ATTEMPTS times at most: a job that takes down every worker it touches (a
driver crash only it provokes) then fails instead of taking the batch down one worker at a time.
"""

from __future__ import annotations

#: jobs handed to one worker at once: the one it renders and the next, queued behind it, so it
#: starts the next one as it sends a result instead of waiting a round trip for it
IN_FLIGHT_PER_WORKER = 2
#: times one job is tried at most: started by a local worker process, or sent to a Ray actor
MAX_JOB_ATTEMPTS = 3


class JobQueue:
    """The jobs of one batch over `slots` workers, numbered 0..slots-1. A slot is a place for a
    worker (a local slot's replacement process takes its place); a closed slot gets no more
    jobs. The engine calls attempt(job) for each try, finish() when a job's record comes back
    and retry() for each job a lost worker held."""

    def __init__(self, jobs, slots: int):
        self._waiting = list(reversed(jobs))  # popped from the end: a job handed back is appended
        self.held: list[list] = [[] for _ in range(slots)]  # per slot, in the order handed out
        self.closed: set[int] = set()
        self.attempts: dict[int, int] = {}  # job index → tries so far

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    @property
    def open_slots(self) -> int:
        return len(self.held) - len(self.closed)

    def hand_out(self) -> list[tuple[int, object]]:
        """(slot, job) for each job handed out now: round robin over the open slots, one job
        deep on each before two (2 jobs on 2 workers run on both, not queued on one), until
        each holds IN_FLIGHT_PER_WORKER."""
        handed = []
        for depth in range(1, IN_FLIGHT_PER_WORKER + 1):
            for slot, held in enumerate(self.held):
                if self._waiting and slot not in self.closed and len(held) < depth:
                    job = self._waiting.pop()
                    held.append(job)
                    handed.append((slot, job))
        return handed

    def attempt(self, job) -> None:
        self.attempts[job.index] = self.attempts.get(job.index, 0) + 1

    def finish(self, slot: int, job) -> None:
        """The job's record came back from the worker of `slot`."""
        self.held[slot].remove(job)

    def close(self, slot: int) -> None:
        self.closed.add(slot)

    def has_tries_left(self, job) -> bool:
        return self.attempts.get(job.index, 0) < MAX_JOB_ATTEMPTS

    def retry(self, slot: int, job) -> bool:
        """`job` leaves `slot`, whose worker was lost, and goes to the front of the line (next
        to be handed out) if it has tries left and an open slot is left to take it. False: it
        is to fail. Hand back a lost worker's jobs last first to keep them in their order."""
        self.held[slot].remove(job)
        if not self.has_tries_left(job) or not self.open_slots:
            return False
        self._waiting.append(job)
        return True

    def take_waiting(self) -> list:
        """The jobs never handed out (or handed back), in order, leaving none: no worker is
        left to take them."""
        waiting, self._waiting = list(reversed(self._waiting)), []
        return waiting
