# Issue 13 on a GPU: the new default frame (il hybrid, shadows auto = grid in these scenes,
# far_shadow_stride 4) against the kernel + grid frame at 1280×1024, in one call, on one warm
# machine (the baseline is rerun here: compare only timings of the same device). Rows:
#   hybrid/auto S=4: the default; hybrid/auto S=1: every far VPL traced (the work before the
#   thinning); kernel/grid: the speed target's baseline (target: default ≤ 1.5 × it, and the
#   issue's 1.5 × 1.97 ms = 2.96 ms); hybrid/off: IL + upsampling without shadows (≤ 0.6 ms).
# Run from the repository root: OUT=/some/dir bash benchmarks/session_issue13.sh
set -uo pipefail
B="python3 -m wgpu_il.bench"
timeout 120 $B cornell occluder --sizes 1280x1024 --il hybrid --shadows auto,off --set far_shadow_stride=4,1 --frames 40 --warmup 5 --pipelined 0 --out $OUT/issue13-default.json 2>&1 | grep -v '^\s*$' | cut -c1-220
timeout 60 $B cornell occluder --sizes 1280x1024 --il kernel --shadows grid,off --frames 40 --warmup 5 --pipelined 0 --out $OUT/issue13-kernel.json 2>&1 | grep -v '^\s*$' | cut -c1-220
