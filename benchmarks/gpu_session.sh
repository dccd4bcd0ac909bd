#!/usr/bin/env bash
# One lent-GPU session's measurements, in one command (device time is scarce: every figure in
# benchmarks/results/h100-*.json came from a run of this script).
#
#   bash benchmarks/gpu_session.sh OUTDIR [PREFIX]
#
# PREFIX defaults to the GPU's model: h100, h200, or the adapter's name in lower case.
# Each step has its own time cap, so one slow step cannot cost the others; a step that fails
# or runs out of time is logged and the next one runs. Results (JSON) go to OUTDIR/PREFIX-*.json,
# the log to OUTDIR/PREFIX-log.txt. Copy them into benchmarks/results/ and rebuild the report:
#   wgpu-il bench --report benchmarks/results/*.json --report-dir benchmarks
set -uo pipefail
cd "$(dirname "$0")/.."
OUTDIR=${1:?usage: gpu_session.sh OUTDIR [PREFIX]}
PY=${PYTHON:-python3}
P=${2:-$($PY -c 'import re; from wgpu_il.gpu.device import get_gpu
name = get_gpu().info.get("device", "gpu").lower()
model = re.search(r"\b(h100|h200|a100|l40s?)\b", name)
print(model.group(1) if model else re.sub(r"[^a-z0-9]+", "-", name).strip("-"))' 2>/dev/null)}
B="$PY -m wgpu_il.bench"
LOG="$OUTDIR/$P-log.txt"
mkdir -p "$OUTDIR"

step() {  # step SECONDS COMMAND...: run with a cap, log how it went
  local cap=$1; shift
  local t0=$SECONDS
  echo "=== $* (cap ${cap}s)" | tee -a "$LOG"
  timeout "$cap" "$@" 2>&1 | tee -a "$LOG"
  echo "=== exit ${PIPESTATUS[0]} after $((SECONDS - t0)) s" | tee -a "$LOG"
}

$PY -m wgpu_il info 2>&1 | tee -a "$LOG"
# what a full-screen raster costs by render-target format, against compute writes
step 60 bash -c "$PY benchmarks/raster_probe.py > $OUTDIR/$P-raster.json"
# cost vs resolution and vs triangle count (K = 15), shadows off and with the default grid
step 200 $B cornell occluder atrium@10k atrium@100k atrium@1M --sizes 640x512,1280x1024,1920x1080 \
  --kernel 15 --shadows off,grid --frames 20 --warmup 3 --out "$OUTDIR/$P-scenes.json"
# cost vs kernel size
step 90 $B cornell atrium@100k --sizes 1280x1024 --kernel 5,9,21 --shadows off,grid \
  --frames 20 --warmup 3 --out "$OUTDIR/$P-kernels.json"
# indirect shadows: grid resolution N
step 90 $B cornell occluder atrium@100k --sizes 1280x1024 --kernel 15 --shadows grid \
  --set grid=4,8,16,32,64,128 --frames 20 --warmup 3 --out "$OUTDIR/$P-grid-n.json"
# issue 6: the structures side by side (brute force on 120k triangles is slow: fewer frames)
step 100 $PY -m wgpu_il compare-shadows cornell occluder --size 1280x1024 \
  --out "$OUTDIR/$P-structures-small.json" --markdown /tmp/structures-small.md
step 150 $PY -m wgpu_il compare-shadows atrium:5 --size 1280x1024 --frames 2 --warmup 1 \
  --repeat 2 --out "$OUTDIR/$P-structures-atrium.json" --markdown /tmp/structures-atrium.md
# issue 16: trace (and build) ms against blocker triangles, grid vs BVH (10k → 5M); where the
# curves cross sets passes/structures/bvh.py AUTO_BVH_MIN_TRIANGLES (shadows="auto"). BVH refit
# vs rebuild.
step 400 $B cornell occluder atrium@10k atrium@100k atrium@1M atrium@5M --sizes 1280x1024 \
  --kernel 15 --shadows grid,bvh --frames 10 --warmup 2 --out "$OUTDIR/$P-bvh-scaling.json"
step 120 $B atrium@100k atrium@1M --sizes 1280x1024 --kernel 15 --shadows bvh \
  --set bvh_refit=false,true --frames 10 --warmup 2 --out "$OUTDIR/$P-bvh-refit.json"
# direct light: shadow map vs one traced BVH segment per pixel (direct_shadows=traced)
step 120 $B cornell atrium@100k atrium@1M --sizes 1280x1024 --kernel 15 --shadows off,bvh \
  --set direct_shadows=map,traced --frames 10 --warmup 2 --out "$OUTDIR/$P-direct-traced.json"
exit 0
