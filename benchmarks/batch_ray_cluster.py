"""`wgpu-il batch --ray ADDRESS` on a two-node Ray cluster of ONE host: throughput, start-up
and a node dropping out (issue 17's measured multi-machine example, as close as one machine
gets).

    python benchmarks/batch_ray_cluster.py [--spec benchmarks/batch_100.json] [--port 6391]
        [--out benchmarks/results/batch-ray-cluster-lavapipe.json]

The cluster is real Ray: node A is `ray start --head --port=PORT --num-cpus=1`, node B a second
`ray start --address=127.0.0.1:PORT --num-cpus=1` (its own raylet, object store and worker
processes), each a separate process tree that this script starts with `--block` and ends by
killing that tree (never `ray stop`, which stops every Ray instance of the host). Every batch
is the command docs/BATCH.md gives a user, run as a subprocess:

    wgpu-il batch SPEC --out DIR --ray 127.0.0.1:PORT --no-progress

1. in-process baseline: `wgpu-il batch SPEC --out DIR` (no Ray), at the same machine load;
2. one node (A): jobs/s, seconds to the first manifest line (start-up), later jobs/s;
3. two nodes (A + B): the same, jobs per Ray node from the manifest's `node` field, files
   equal to step 2's byte for byte;
4. drop-out: the same command; once a third of the jobs are in the manifest, node B's process
   tree is SIGKILLed (as a machine losing power). The jobs in flight on B's actor must go to A
   (manifest `attempts` 2) and the run render everything there and exit 0, with step 2's
   files; after node B is started again, rerunning the same command must render exactly the
   jobs that failed (none, unless a job ran out of attempts) and skip the rest.

What one host cannot show: the two nodes share 2 cores, one file system and the loopback
network, so nothing here measures network or shared-storage throughput. Results go to a JSON
file and a Markdown summary beside it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wgpu_il.batch import expand_jobs, load_spec  # noqa: E402
from wgpu_il.batch.manifest import read_records, revision  # noqa: E402

BIN = Path(sys.executable).parent
#: each node's object store (the batch passes only small job records through it); Ray's
#: default, 30 % of the RAM per node, is more than a shared machine should lend
OBJECT_STORE_BYTES = 200 * 1024 * 1024


def digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name not in ("manifest.jsonl", "manifest.lock")}


def descendants(pid: int) -> list[int]:
    """pid and every process below it (from /proc), parents first."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry.name))
    order, todo = [], [pid]
    while todo:
        p = todo.pop()
        order.append(p)
        todo.extend(children.get(p, []))
    return order


class RayNode:
    """One `ray start ... --block` process tree: a Ray node of the cluster."""

    def __init__(self, name: str, args: list[str], temp_dir: Path, env: dict):
        self.name = name
        self.log = open(temp_dir.parent / f"{name}.log", "w")  # noqa: SIM115
        t0 = time.perf_counter()
        self.proc = subprocess.Popen([str(BIN / "ray"), "start", *args, "--num-cpus=1",
                                      "--num-gpus=0", f"--object-store-memory={OBJECT_STORE_BYTES}",
                                      "--disable-usage-stats", "--block"],
                                     stdout=self.log, stderr=subprocess.STDOUT, env=env)
        self.start_args = args
        self.started_after = None
        self._t0 = t0

    def wait_joined(self, address: str, nodes: int, env: dict, timeout: float = 120.0):
        """Until the cluster at `address` counts `nodes` live nodes (ray.nodes in a helper)."""
        probe = ("import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False); "
                 "print(sum(n['Alive'] for n in ray.nodes()))")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"ray start ({self.name}) exited {self.proc.returncode}; "
                                   f"see {self.log.name}")
            out = subprocess.run([sys.executable, "-c", probe, address], env=env, check=False,
                                 capture_output=True, text=True)
            if out.returncode == 0 and out.stdout.strip().isdigit() and int(out.stdout) >= nodes:
                self.started_after = time.perf_counter() - self._t0
                return
            time.sleep(0.5)
        raise RuntimeError(f"the cluster did not reach {nodes} node(s) in {timeout:.0f} s")

    def kill(self, sig=signal.SIGKILL) -> int:
        """Signal the whole tree at once (raylet, its workers and actors, the node's other
        processes); returns how many processes there were."""
        pids = descendants(self.proc.pid)
        for pid in pids:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        return len(pids)

    def stop(self):
        """SIGTERM the tree (Ray's own graceful stop), SIGKILL what is left after 10 s: the
        head's `ray start --block` was seen to take over 30 s draining on SIGTERM."""
        pids = descendants(self.proc.pid) if self.proc.poll() is None else []
        self.kill(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            pass
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()
        self.log.close()


def wait_nodes(address: str, nodes: int, env: dict, timeout: float = 120.0):
    """Until the cluster counts exactly `nodes` live nodes (a stopped node is noticed late)."""
    probe = ("import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False); "
             "print(sum(n['Alive'] for n in ray.nodes()))")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = subprocess.run([sys.executable, "-c", probe, address], env=env, check=False,
                             capture_output=True, text=True)
        if out.stdout.strip() == str(nodes):
            return
        time.sleep(1)
    raise RuntimeError(f"the cluster did not come down to {nodes} node(s) in {timeout:.0f} s")


def run_cli(args: list[str], folder: Path, env: dict, kill_at: int | None = None,
            on_kill=None) -> dict:
    """`wgpu-il batch ...` as a subprocess, watching its manifest: when each line appeared,
    the exit status and the last line it printed. `kill_at`: call on_kill() once that many
    lines are in."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(BIN / "wgpu-il"), "batch", *args, "--out", str(folder),
                             "--no-progress"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    manifest, lines_at, killed = folder / "manifest.jsonl", [], None
    while proc.poll() is None:
        if manifest.is_file():
            count = manifest.read_bytes().count(b"\n")
            now = time.perf_counter() - t0
            lines_at.extend([now] * (count - len(lines_at)))
            if kill_at is not None and killed is None and count >= kill_at:
                killed = {"after_seconds": now, "lines_at_kill": count, **on_kill()}
        time.sleep(0.01)
    wall = time.perf_counter() - t0
    out, err = proc.communicate()
    count = manifest.read_bytes().count(b"\n") if manifest.is_file() else 0
    lines_at.extend([wall] * (count - len(lines_at)))
    records, _ = read_records(manifest)
    shown = [str(Path(a).relative_to(ROOT)) if a.startswith(str(ROOT)) else a for a in args]
    return {"command": "wgpu-il batch " + " ".join(shown) + f" --out {folder.name} --no-progress",
            "exit_status": proc.returncode, "wall_seconds": wall, "lines_at": lines_at,
            "stdout": [line.replace(str(folder.parent), "WORK") for line in out.strip().splitlines()[-1:]],
            "stderr": [line.replace(str(folder.parent), "WORK") for line in err.strip().splitlines()[-2:]],
            "records": records, "killed": killed}


def summary(run: dict, jobs_before: int = 0) -> dict:
    """jobs/s of the whole command; start-up (to its first manifest line); the later rate."""
    records = run["records"][jobs_before:]
    lines = run["lines_at"][jobs_before:]
    done = sum(r["status"] == "done" for r in records)
    per_node = Counter((r.get("node") or "(no Ray)")[:12] for r in records if r["status"] == "done")
    first_job = {}
    for r in records:  # each actor's first job includes its Renderer (device, pipelines)
        first_job.setdefault(r.get("worker"), r["timings"].get("job_ms", 0) / 1e3)
    later = (len(lines) - 1) / (lines[-1] - lines[0]) if len(lines) > 1 and lines[-1] > lines[0] else None
    steady = sorted(r["timings"]["render_ms"] for r in records
                    if r["status"] == "done" and r["timings"].get("job_ms", 0) / 1e3
                    not in first_job.values())
    return {"command": run["command"], "exit_status": run["exit_status"], "done": done,
            "render_ms_median": steady[len(steady) // 2] if steady else None,
            "failed": sum(r["status"] == "failed" for r in records),
            "wall_seconds": run["wall_seconds"], "jobs_per_second": done / run["wall_seconds"],
            "first_line_seconds": lines[0] if lines else None,
            "later_jobs_per_second": later, "done_per_node": dict(per_node),
            "workers": sorted({r.get("worker") or "?" for r in records}),
            "first_job_seconds_per_worker": first_job,
            "cli_output": run["stdout"] + run["stderr"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "benchmarks" / "batch_100.json"))
    parser.add_argument("--port", type=int, default=6391, help="the head node's GCS port")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                             "batch-ray-cluster-lavapipe.json"))
    parser.add_argument("--repeats", type=int, default=2,
                        help="rounds of (in process, one node, two nodes), interleaved: on a "
                             "shared machine the load changes between runs")
    args = parser.parse_args(argv)
    spec = Path(args.spec).resolve()
    jobs = expand_jobs(load_spec(spec))
    address = f"127.0.0.1:{args.port}"
    # a private Ray temp dir: `ray start` records its address in TEMP/ray_current_cluster, and
    # with the default /tmp/ray every plain ray.init() on this host would join this cluster
    work = Path(tempfile.mkdtemp(prefix="rc-", dir="/tmp"))  # short: Ray's socket paths
    temp_dir = work / "ray"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("RAY_ADDRESS", None)  # every command names the cluster itself
    result = {"schema": "wgpu_il.batch-ray-cluster/1",
              "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "revision": revision(), "spec": str(spec.relative_to(ROOT)), "jobs": len(jobs),
              "settings": jobs[0].settings, "outputs": [o.filename for o in jobs[0].outputs],
              "cpu_count": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0],
              "ray_version": __import__("ray").__version__,
              "cluster": f"2 Ray nodes on one host, --num-cpus=1 --num-gpus=0 each, "
                         f"head at {address}, object store {OBJECT_STORE_BYTES >> 20} MiB each"}
    nodes = []
    try:
        head = RayNode("node-a", ["--head", f"--port={args.port}", f"--temp-dir={temp_dir}",
                                  "--include-dashboard=false"], temp_dir, env)
        nodes.append(head)
        head.wait_joined(address, 1, env)
        result["node_a_start_seconds"] = head.started_after
        result.update(in_process=[], one_node=[], two_nodes=[], node_b_start_seconds=[])
        reference = None
        for round_ in range(args.repeats):
            base = run_cli([str(spec)], work / f"inline{round_}", env)
            result["in_process"].append(summary(base))
            result["device"] = base["records"][0]["device"]
            print("in process:", json.dumps(result["in_process"][-1]), flush=True)

            one = run_cli([str(spec), "--ray", address], work / f"one{round_}", env)
            result["one_node"].append(summary(one))
            reference = reference or digest(work / f"one{round_}")
            result["one_node"][-1]["files_equal_in_process"] = digest(work / f"inline{round_}") == reference
            print("one node:", json.dumps(result["one_node"][-1]), flush=True)

            second = RayNode(f"node-b{round_}", [f"--address={address}", f"--temp-dir={temp_dir}"],
                             temp_dir, env)
            nodes.append(second)
            second.wait_joined(address, 2, env)
            result["node_b_start_seconds"].append(second.started_after)
            two = run_cli([str(spec), "--ray", address], work / f"two{round_}", env)
            result["two_nodes"].append(summary(two))
            result["two_nodes"][-1]["files_equal_one_node"] = digest(work / f"two{round_}") == reference
            print("two nodes:", json.dumps(result["two_nodes"][-1]), flush=True)
            if round_ + 1 < args.repeats:
                second.stop()
                nodes.remove(second)
                wait_nodes(address, 1, env)

        def drop_node_b():
            killed = second.kill(signal.SIGKILL)
            second.proc.wait(30)
            return {"processes_killed": killed}

        dropped = run_cli([str(spec), "--ray", address], work / "drop", env,
                          kill_at=len(jobs) // 3, on_kill=drop_node_b)
        nodes.remove(second)
        second.log.close()
        drop = summary(dropped)
        drop["killed"] = dropped["killed"]
        failed = [r for r in dropped["records"] if r["status"] == "failed"]
        drop["failed_jobs"] = [{"job": r["job"], "node": (r.get("node") or "?")[:12],
                                "error": r["error"]} for r in failed]
        # the jobs in flight on B's actor when it died, rendered again on A
        drop["requeued_jobs"] = [{"job": r["job"], "node": (r.get("node") or "?")[:12],
                                  "attempts": r.get("attempts")} for r in dropped["records"]
                                 if (r.get("attempts") or 1) > 1]
        drop["files_equal_one_node"] = digest(work / "drop") == reference
        result["drop_out"] = drop
        print("node B dropped:", json.dumps(drop), flush=True)

        again = RayNode("node-b-again", [f"--address={address}", f"--temp-dir={temp_dir}"],
                        temp_dir, env)
        nodes.append(again)
        again.wait_joined(address, 2, env)
        rerun = run_cli([str(spec), "--ray", address], work / "drop", env)
        resumed = summary(rerun, jobs_before=len(dropped["records"]))
        resumed["rendered_jobs"] = sorted(r["job"] for r in rerun["records"][len(dropped["records"]):])
        resumed["rendered_exactly_the_failed_jobs"] = (
            resumed["rendered_jobs"] == sorted(r["job"] for r in failed))
        resumed["files_equal_one_node"] = digest(work / "drop") == reference
        result["rerun_after_drop_out"] = resumed
        print("rerun:", json.dumps(resumed), flush=True)
    finally:
        for node in reversed(nodes):
            try:
                node.stop()
            except Exception as e:  # noqa: BLE001 — the results still get written
                print(f"stopping {node.name}: {e}", file=sys.stderr)
        result["load_average_1min_at_end"] = os.getloadavg()[0]
        shutil.rmtree(work, ignore_errors=True)
    out = Path(args.out)
    out.write_text(json.dumps(result, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(result))
    print(f"wrote {out} and {out.with_suffix('.md')}")


def markdown(r: dict) -> str:
    s = r["settings"]
    rows = [("in process, no Ray", "in_process"), ("Ray, node A only", "one_node"),
            ("Ray, nodes A + B", "two_nodes")]
    lines = [f"# `wgpu-il batch --ray` on a two-node Ray cluster of ONE host ({r['device']})", "",
             f"{r['created']}, revision `{r['revision']}`, Ray {r['ray_version']}, "
             f"{r['cpu_count']} CPU cores shared with other work (1-minute load "
             f"{r['load_average_1min_at_start']:.2f} at the start, "
             f"{r['load_average_1min_at_end']:.2f} at the end); {r['cluster']}. Spec `{r['spec']}`: "
             f"{r['jobs']} jobs of {s['width']}×{s['height']} (RSM {s['rsm_size']}², "
             f"K = {s['kernel']}), outputs {', '.join(r['outputs'])}. Reproduce with "
             "`python benchmarks/batch_ray_cluster.py`. Rounds interleaved (in process, one node, "
             "two nodes; again) because the machine's load changes from minute to minute.", "",
             "| run | round | jobs done | seconds | jobs/s | first manifest line (s) | later jobs/s | "
             "first job per actor (s) | later jobs' render, median ms | jobs per Ray node |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for name, key in rows:
        for i, b in enumerate(r[key]):
            per_node = ", ".join(f"`{k}`: {v}" for k, v in b["done_per_node"].items())
            first = ", ".join(f"{v:.1f}" for v in b["first_job_seconds_per_worker"].values())
            later = b["later_jobs_per_second"]
            lines.append(f"| {name} | {i + 1} | {b['done']} | {b['wall_seconds']:.1f} | "
                         f"{b['jobs_per_second']:.2f} | {b['first_line_seconds']:.1f} | {later:.1f} | "
                         f"{first} | {b['render_ms_median']:.0f} | {per_node} |")
    node_a = next(iter(r["one_node"][0]["done_per_node"]))
    lines += ["", f"Commands: `{r['in_process'][0]['command']}` and `{r['one_node'][0]['command']}` "
              f"(the same for two nodes: Ray places one actor per node). Node A (the head) is "
              f"`{node_a}`; node B gets a new id each time it starts. Starting the nodes "
              f"(until `ray.nodes()` listed them): A {r['node_a_start_seconds']:.1f} s, B "
              f"{', '.join(f'{x:.1f}' for x in r['node_b_start_seconds'])} s. Files byte for byte "
              f"equal: in process = one node {[b['files_equal_in_process'] for b in r['one_node']]}, "
              f"two nodes = one node {[b['files_equal_one_node'] for b in r['two_nodes']]}."]
    d, a = r["drop_out"], r["rerun_after_drop_out"]
    k = d["killed"] or {}
    lines += ["", "## A node dropping out, and the rerun", "",
              f"`{d['command']}` on both nodes; node B's process tree ({k.get('processes_killed')} "
              f"processes) SIGKILLed {k.get('after_seconds', 0):.1f} s in, with "
              f"{k.get('lines_at_kill')} of {r['jobs']} jobs in the manifest. The command went on "
              f"on node A and ended with exit status {d['exit_status']} after {d['wall_seconds']:.1f} s: "
              f"{d['done']} done, {d['failed']} failed; files equal to the uninterrupted "
              f"one-node run: {d.get('files_equal_one_node')}. It printed:", "", "```"]
    lines += d["cli_output"] + ["```", "", "The jobs in flight on node B's actor, sent again "
                                "(manifest `attempts`):", ""]
    lines += [f"* `{q['job']}`: rendered on node `{q['node']}`, attempt {q['attempts']}"
              for q in d.get("requeued_jobs", [])] or ["* none"]
    lines += ["", "The failed jobs:", ""]
    lines += [f"* `{f['job']}` on node `{f['node']}`: {f['error']}" for f in d["failed_jobs"]] or ["* none"]
    lines += ["", f"After node B was started again, the same command rendered {a['done']} job(s) "
              f"({a['failed']} failed) in {a['wall_seconds']:.1f} s, exit status {a['exit_status']}; "
              f"exactly the failed jobs: {a['rendered_exactly_the_failed_jobs']}; files equal to the "
              f"uninterrupted one-node run: {a['files_equal_one_node']}. It printed:", "", "```"]
    lines += a["cli_output"] + ["```"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
