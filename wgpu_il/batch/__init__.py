"""Batch rendering of datasets: a job spec (scenes × cameras × lights × setting sweeps, with
seeded samplers) rendered by local worker processes or Ray actors into a folder with one file
per output and a manifest (`wgpu-il batch SPEC --out DIR`; docs/BATCH.md)."""

from .spec import BatchSpec, Job, Output, SpecError, expand_jobs, load_spec, parse_spec

__all__ = ["BatchSpec", "Job", "Output", "SpecError", "expand_jobs", "load_spec", "parse_spec",
           "run_batch"]


def run_batch(*args, **kw):
    from .run import run_batch as _run

    return _run(*args, **kw)
