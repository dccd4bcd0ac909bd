"""Benchmarks: `wgpu-il bench` (run.py: per-pass GPU timings over swept configurations;
report.py: REPORT.md and plots) and `wgpu-il compare-shadows` (compare.py), sharing one frame
loop (measure.py), the option parsing (options.py), memory counts (memory.py) and provenance
(provenance.py)."""
