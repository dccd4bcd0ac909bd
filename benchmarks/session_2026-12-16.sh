#!/usr/bin/env bash
# The lent-GPU measurements of the 2026-12-16 session, one capped step each (device time is
# scarce: one call runs them all). Usage: bash benchmarks/session_2026-12-16.sh OUTDIR
# Results: OUTDIR/*.json and OUTDIR/log.txt; copied into benchmarks/results/ afterwards.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: session_2026-12-16.sh OUTDIR}
PY=${PYTHON:-python3}
B="$PY -m wgpu_il.bench"
LOG="$OUT/log.txt"
mkdir -p "$OUT"
step() {  # step SECONDS COMMAND...: run with a cap, log how it went
  local cap=$1; shift
  local t0=$SECONDS
  echo "=== $* (cap ${cap}s)" | tee -a "$LOG"
  timeout "$cap" "$@" 2>&1 | grep -v '^\s*$' | tee -a "$LOG"
  echo "=== exit ${PIPESTATUS[0]} after $((SECONDS - t0)) s" | tee -a "$LOG"
}
$PY -m wgpu_il info 2>&1 | head -3 | tee -a "$LOG"
# issue 13: the hybrid default's cost, and the two defaults it rests on (far field C, shadow map S)
step 90 $B cornell --sizes 1280x1024 --il hybrid,kernel --shadows off,grid \
  --set far_vpls=16,32 --set shadow_map_size=1024,2048 --frames 30 --warmup 3 --out "$OUT/fidelity-cost.json"
# issue 16: grid vs BVH against triangle count (il=kernel as in the issue's table)
step 120 $B cornell atrium@100k atrium@1M --sizes 1280x1024 --il kernel --shadows grid,bvh \
  --frames 15 --warmup 2 --out "$OUT/bvh-scaling.json"
step 90 $B atrium@5M --sizes 1280x1024 --il kernel --shadows bvh,grid --frames 4 --warmup 1 \
  --out "$OUT/bvh-5m.json"
step 60 $B atrium@1M --sizes 1280x1024 --il kernel --shadows bvh --set bvh_refit=false,true \
  --frames 15 --warmup 2 --out "$OUT/bvh-refit.json"
step 60 $B cornell atrium@1M --sizes 1280x1024 --il kernel --shadows bvh \
  --set direct_shadows=map,traced --frames 15 --warmup 2 --out "$OUT/direct-traced.json"
step 60 $B cornell atrium@100k --sizes 1280x1024 --shadows auto,proxies --frames 15 --warmup 2 \
  --out "$OUT/auto-proxies.json"
# issue 14: frames in flight (commands from the frame-loop work)
if [ -n "${FRAMELOOP_CMDS:-}" ]; then step 150 bash -c "$FRAMELOOP_CMDS"; fi
exit 0
