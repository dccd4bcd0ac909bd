"""Benchmarks: `wgpu-il bench` (per-pass GPU timings) and `wgpu-il compare-shadows`."""
