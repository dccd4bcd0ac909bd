"""Ray batches finish on the actors that are left: the jobs of an actor that cannot see DIR or
dies go to the others (each sent MAX_JOB_ATTEMPTS times at most), a job that fails inside the
renderer is not sent again, and the manifest records each job's `attempts`. Ray's scheduling is
faked (test_batch.FakeRay: actors in this process), so these take a second or two."""

import sys

import pytest
from test_batch import ORBIT, FakeRay, six_jobs, write_spec

from wgpu_il.batch import expand_jobs, parse_spec
from wgpu_il.batch.manifest import read_records
from wgpu_il.batch.run import run_batch


def twelve_jobs(tmp_path):
    return expand_jobs(parse_spec(six_jobs(cameras=[{**ORBIT, "count": 4}]), tmp_path))


def test_jobs_of_an_actor_that_cannot_see_dir_go_to_the_others(monkeypatch, tmp_path):
    """Node 1 lacks the shared DIR: its two jobs come back `unusable`, go to node 0 (attempt
    2), and every job is done; the one-line reason is warned once."""
    from wgpu_il.batch import engines

    jobs = twelve_jobs(tmp_path)
    fake = FakeRay(nodes=2, lives=[99, 99], unshared={1})
    monkeypatch.setitem(sys.modules, "ray", fake)
    records = []
    with pytest.warns(UserWarning, match="must be shared storage; its jobs go to the 1 Ray "
                                         r"actor\(s\) left") as caught:
        engines.run_ray(jobs, tmp_path, tmp_path, records.append)
    assert len(caught) == 1
    assert len(records) == len(jobs) and all(r["status"] == "done" for r in records)
    assert {r["job"] for r in records if r["attempts"] == 2} == {jobs[1].id, jobs[3].id}
    assert all(r["node"] == "n0" and "unusable" not in r for r in records)
    assert sum(r["attempts"] for r in records) == len(fake.sent) == len(jobs) + 2


def test_a_job_that_kills_every_actor_fails_after_its_attempts(monkeypatch, tmp_path):
    """Job 0 takes down each of the four actors it is sent to: after MAX_JOB_ATTEMPTS (3) it
    fails with its Ray error and the count, three actors are lost, the fourth renders the rest
    (the jobs in flight on the lost ones sent again); job 5 fails inside the renderer and is
    not sent again."""
    from wgpu_il.batch import engines, schedule

    assert schedule.MAX_JOB_ATTEMPTS == 3
    jobs = twelve_jobs(tmp_path)
    fake = FakeRay(nodes=4, lives=[99] * 4, poison={0}, broken={5})
    monkeypatch.setitem(sys.modules, "ray", fake)
    records = []
    with pytest.warns(UserWarning, match="is gone") as caught:
        engines.run_ray(jobs, tmp_path, tmp_path, records.append)
    assert len(caught) == 3  # one warning per lost actor
    by_job = {r["job"]: r for r in records}
    assert len(records) == len(jobs) == len(by_job)
    poisoned = by_job[jobs[0].id]
    assert poisoned["status"] == "failed" and poisoned["attempts"] == 3
    assert poisoned["error"].startswith("Ray: RayActorError: The actor died unexpectedly")
    assert poisoned["error"].endswith("(after 3 attempts: each actor it was sent to died, "
                                      "hung or could not see DIR)")
    assert [n for n, j in fake.sent if j.index == 0] == [0, 1, 2]  # three actors, one each
    broken = by_job[jobs[5].id]
    assert broken["status"] == "failed" and broken["attempts"] == 1
    assert broken["error"] == "scene: the renderer refused it"
    assert sum(j.index == 5 for _, j in fake.sent) == 1
    done = [r for r in records if r["status"] == "done"]
    assert len(done) == len(jobs) - 2 and all(r["node"] == "n3" for r in done if r["attempts"] > 1)
    # job 4 was in flight on actor 0 and then on actor 1 when job 0 took each down: done on
    # its third, the last actor
    assert by_job[jobs[4].id]["attempts"] == 3 and by_job[jobs[4].id]["status"] == "done"


def test_manifest_records_attempts_of_real_workers_behind_an_actor_without_dir(
        monkeypatch, tmp_path):
    """run_batch --ray with real RayWorkers (in this process): actor 1's DIR is another
    folder (the node's own disk at that path), so its token check fails; its two jobs render on
    actor 0, nothing lands on the other disk, and the manifest says `attempts` 2 for them and 1
    for the others."""
    from wgpu_il.batch import engines

    local_disk = tmp_path / "local-disk"

    class Context:
        def __init__(self, number):
            self.number = number

        def get_node_id(self):
            return f"{self.number:02d}" * 28

    class RealActors(FakeRay):
        """FakeRay's scheduling, each actor a real RayWorker rendering when ray.get asks."""

        def remote(self, **options):
            fake = self

            class ActorClass:
                @staticmethod
                def remote(out_dir, base_dir, use_gpu, token):
                    number = fake.actors
                    fake.actors += 1
                    fake.context = Context(number)  # what RayWorker.__init__ asks for
                    worker = engines.RayWorker(str(local_disk) if number == 1 else out_dir,
                                               base_dir, use_gpu, token)

                    class Run:
                        @staticmethod
                        def remote(job):
                            fake.sent.append((number, job))
                            return FakeRay.Ref(number, job, worker)

                    return type("Actor", (), {"run": Run})()

            return lambda cls: ActorClass

        def get_runtime_context(self):
            return self.context

        def get(self, ref):
            return ref.alive.run(ref.job)  # the Ref's third field holds the actor's worker

    fake = RealActors(nodes=2, lives=[])
    monkeypatch.setitem(sys.modules, "ray", fake)
    spec = write_spec(tmp_path, six_jobs(outputs=["image"], lights=["scene"]))  # 2 jobs
    with pytest.warns(UserWarning, match="local-disk on .* is not the folder this batch writes"):
        result = run_batch(spec, tmp_path / "out", ray=True, progress=False)
    assert result.done == 2 and result.failed == 0
    records, bad = read_records(tmp_path / "out" / "manifest.jsonl")
    assert bad == 0 and [r["attempts"] for r in records] == [1, 2]
    assert {r["node"] for r in records} == {"00" * 28}
    assert all((tmp_path / "out" / r["job"] / "image.png").is_file() for r in records)
    assert not local_disk.exists()


def test_an_actor_that_hangs_is_killed_after_the_job_timeout(monkeypatch, tmp_path):
    """Job 2 never finishes on any actor (a driver that never returns): with job_timeout the
    actor running it is killed (ray.kill) as hung, with one warning naming the job, and its
    jobs (2 and job 4, queued behind it) go to the other actor, which renders everything else
    and then hangs on job 2 too: jobs 2 and 4 fail saying so (before: the batch waited
    forever)."""
    from wgpu_il.batch import engines

    jobs = twelve_jobs(tmp_path)
    fake = FakeRay(nodes=2, lives=[99, 99], hang={2})
    monkeypatch.setitem(sys.modules, "ray", fake)
    records = []
    with pytest.warns(UserWarning) as caught:
        engines.run_ray(jobs, tmp_path, tmp_path, records.append, job_timeout=0.2)
    hung = f"hung (no result 0.2 s after it started job {jobs[2].id}: killed)"
    assert [str(w.message) for w in caught] == [
        f"the Ray actor on node n0 {hung}; its jobs go to the 1 Ray actor(s) left",
        f"the Ray actor on node n1 {hung}; no Ray actor is left"]
    assert fake.killed == {0, 1}
    by_job = {r["job"]: r for r in records}
    assert len(records) == len(jobs) == len(by_job)
    failed = {r["job"]: r for r in records if r["status"] != "done"}
    assert sorted(failed) == [jobs[2].id, jobs[4].id]
    for r in failed.values():
        assert r["attempts"] == 2 and r["error"] == (
            f"the Ray actor on node n1 {hung} (after 2 attempts: each actor it was sent to "
            "died, hung or could not see DIR)")
    assert [j.index for n, j in fake.sent if n == 0] == [0, 2, 4]  # none after it was killed
