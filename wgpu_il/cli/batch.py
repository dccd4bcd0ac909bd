"""`wgpu-il batch SPEC --out DIR`: the batch renderer's subcommand."""

from __future__ import annotations

import argparse

from ..core.messages import report
from ..errors import WgpuIlError
from .options import output_path


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "batch", help="render a job spec (scenes × cameras × lights × setting sweeps) into a "
        "dataset folder with a manifest; resumable", description=(
            "Render every job of SPEC (JSON, or YAML with PyYAML) into DIR: one file per output "
            "per job and DIR/manifest.jsonl. A rerun skips finished jobs. docs/BATCH.md "
            "describes the spec."))
    p.add_argument("spec", help="job spec file (.json, .yaml); see examples/batch_cornell.json")
    # -o as render, animate and reference have it: `wgpu-il batch spec.json -o set` was
    # "the following arguments are required: --out", the -o given not named
    p.add_argument("-o", "--out", required=True, metavar="DIR", type=output_path,
                   help="dataset folder (made if missing)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (with --ray: actors), each with its own Renderer "
                        "and adapter (default: one per GPU; without GPUs 1 process, or with "
                        "--ray one actor per node; --ray never starts more than the cluster "
                        "can run)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run the workers as Ray actors (num_gpus=1 each on GPUs) on the cluster "
                        "at ADDRESS (e.g. 10.0.0.1:6379 or auto), or on a Ray instance started "
                        "here when no address is given (needs wgpu_il[distributed])")
    p.add_argument("--limit", type=int, metavar="K", help="render at most K of the pending jobs")
    p.add_argument("--job-timeout", type=float, metavar="SECONDS",
                   help="kill a worker (process or Ray actor) that takes longer than this over "
                        "one job, as hung, and give its jobs to the others (a job that hangs "
                        "every worker fails after 3 attempts); default: no limit")
    p.add_argument("--update", action="store_true",
                   help="DIR holds the dataset of another spec (other jobs, or the same jobs "
                        "rendered otherwise): make it this spec's, removing the jobs the spec "
                        "no longer has and rendering the changed ones again (without it, that "
                        "is refused, so two specs never mix in one folder)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_batch)
    return p


def cmd_batch(args):
    from ..batch.run import run_batch

    result = run_batch(args.spec, args.out, workers=args.workers, ray=args.ray is not None,
                       ray_address=args.ray or None, progress=not args.no_progress,
                       limit=args.limit, job_timeout=args.job_timeout,
                       update=args.update)
    removed = f", {result.removed} of another spec removed" if result.removed else ""
    report(f"batch: {result.done} rendered, {result.skipped} already done, {result.failed} failed "
           f"of {result.total} jobs{removed} in {result.seconds:.1f} s "
           f"({result.jobs_per_second:.2f} jobs/s) → {args.out}")
    if result.failed:
        raise WgpuIlError(f"{result.failed} job(s) failed, first: {result.errors[0]} "
                          f"(all errors in {args.out}/manifest.jsonl; a rerun retries them)")
