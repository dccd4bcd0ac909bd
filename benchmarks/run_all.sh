#!/usr/bin/env bash
# Reproduces the project's benchmark table on this machine, then rebuilds the report.
#
#   bash benchmarks/run_all.sh [NAME]
#
# runs the standard sweep into benchmarks/results/NAME.json (default NAME: the GPU adapter's
# name), then writes benchmarks/REPORT.md and its plots from every benchmarks/results/*.json.
# The standard sweep: cornell, occluder and the atrium at ~10k / ~100k / ~1M triangles;
# 640x512, 1280x1024, 1920x1080; K = 5, 9, 15, 21; every indirect-shadow mode this build has
# ("all": off, and on when available); 30 timed frames after 5 warm-up frames.
# Override any part through the environment, e.g. for a quick run on lavapipe (CPU):
#   SCENES="cornell atrium@10k" SIZES=320x256,640x512 KERNELS=5,15 FRAMES=5 WARMUP=2 \
#     bash benchmarks/run_all.sh lavapipe
# Pick the GPU with WGPU_IL_ADAPTER=<name substring> (see `wgpu-il info`).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}

SCENES=${SCENES:-"cornell occluder atrium@10k atrium@100k atrium@1M"}
SIZES=${SIZES:-640x512,1280x1024,1920x1080}
KERNELS=${KERNELS:-5,9,15,21}
SHADOWS=${SHADOWS:-all}
RSM=${RSM:-256}
FRAMES=${FRAMES:-30}
WARMUP=${WARMUP:-5}
NAME=${1:-$("$PY" -c 'import re; from wgpu_il.gpu.device import get_gpu
print(re.sub(r"[^a-z0-9]+", "-", get_gpu().info.get("device", "gpu").lower()).strip("-"))')}

status=0
# shellcheck disable=SC2086  # SCENES is a list
"$PY" -m wgpu_il.bench $SCENES --sizes "$SIZES" --kernel "$KERNELS" --shadows "$SHADOWS" \
  --rsm-size "$RSM" --frames "$FRAMES" --warmup "$WARMUP" \
  --out "benchmarks/results/$NAME.json" || status=$?
# the report covers every device's bench results (a failed configuration is listed, not fatal);
# results/ also holds compare-shadows tables and probe output, which are not bench results
mapfile -t RESULTS < <(grep -l '"schema": "wgpu_il.bench/' benchmarks/results/*.json)
"$PY" -m wgpu_il.bench --report "${RESULTS[@]}" --report-dir benchmarks
exit $status
