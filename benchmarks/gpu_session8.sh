#!/usr/bin/env bash
# The eighth session's measurements for one warm GPU machine: the seventh's (its script, since
# removed, never ran: no device came), plus, against PRE_TREE (fc34806, the tree before them),
# the blocked trace's deferred thinned units and the far flux walk over the kernel's union
# only. Most wanted first; each step has a cap, and steps past DEADLINE seconds are skipped
# and logged as such.
# DEADLINE < 350 and < 200 take shorter paths (this tree's target figures first):
#   1. issues 13 and 14: cornell and atrium@100k, hybrid and kernel, shadows off and grid, 300
#      pipelined frames (frameloop.json: the IL + upsampling ms, hybrid+grid / kernel+grid, wall
#      FPS / GPU FPS, CPU ms per frame); then hybrid + grid with the far field pass instead of
#      the blocked trace's fused far field (WGPU_IL_SEPARATE_FAR_FIELD=1);
#   2. issue 15: the light costs of this tree against BASE_TREE (before the sixth session's
#      low-res light sums, the point light's C/2 far field and S/2 shadow maps), A, B, A, B;
#   3. issue 14: CPU ms per frame (benchmarks/frame_cpu.py) of this tree against S6_TREE (the
#      sixth session's end), interleaved;
#   4. issue 16: atrium@1M/100k with the BVH kept while nothing moves against built every frame;
#      the BVH's level box pass against the atomic one (WGPU_IL_ATOMIC_REFIT=1), build and refit;
#   5. issue 17: the 1000-job batch against one renderer's pipelined rate;
#   6. issue 13: the shared-memory far field (OTHER_TREE) against this tree's; the viewer's
#      present path at 3 frames in flight;
#   (ninth session) light_cost.py with the shared trace budget against per-light, and the BVH's
#   radix sort alone against PRE_TREE's;
#   (fifteenth session, last) many lights at 1280x1024: benchmarks/many_lights.py, 1/100/1,000
#   lights, the direct-only ones in one pass a kind.
# Prepare (here):
#   mkdir -p .other/base .other/tree .other/s6 .other/pre
#   git archive 9259bc3 wgpu_il wgsl benchmarks | tar -x -C .other/base
#   git archive 19a4c38 wgpu_il wgsl | tar -x -C .other/tree  # branch farfield-tiled's tree: the
#     commit before its revert 3f960ac holds both its commits (a fresh clone has no such branch)
#   git archive c2ecafe wgpu_il wgsl benchmarks | tar -x -C .other/s6
#   git archive fc34806 wgpu_il wgsl benchmarks | tar -x -C .other/pre
# run: carry [".gl", ".whl", ".other"], command:
#   source .gl/setup.sh && BASE_TREE=.other/base OTHER_TREE=.other/tree S6_TREE=.other/s6 PRE_TREE=.other/pre DEADLINE=480 bash benchmarks/gpu_session8.sh
# Results: $OUT/ab.tar.gz (one file: a lent machine returns at most 8).
set -uo pipefail
source benchmarks/device_steps.sh  # $R, $LOG, DEADLINE and step()
B="python3 -m wgpu_il.bench"
LC="benchmarks/light_cost.py --size 1280x1024 --shadows grid --frames ${LC_FRAMES:-10} --pipelined ${LC_PIPELINED:-60}"
CPU="benchmarks/frame_cpu.py --size 1280x1024 --scenes cornell,atrium@100k --shadows grid,off --frames 300 --rounds 2"
FF="cornell --sizes 1280x1024 --il hybrid --shadows off,grid --frames 15 --warmup 3 --pipelined 100 --depth 3"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm,temperature.gpu --format=csv >> $LOG 2>&1
git log --oneline -1 >> $LOG 2>&1
# first, whether the GPU renders what lavapipe does: the path-traced references (lavapipe at
# 58b7727: cornell direct 0.0290, indirect 0.0783, thirds 103/98/93 %; occluder 0.0004, 0.083)
# (SKIP_REFERENCE=1: a last short run's seconds go to the target figures)
if [ "${SKIP_REFERENCE:-0}" != 1 ]; then
  step 40 python3 -m wgpu_il compare-reference cornell
  step 30 python3 -m wgpu_il compare-reference occluder
fi
BR="atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows bvh --set bvh_refit=false,true --set structure_builds=every-frame --frames 10 --warmup 2 --pipelined 0"
DS="cornell atrium@100k --sizes 1280x1024 --il hybrid --shadows off,grid --set far_shadow_stride=1,4 --frames 10 --warmup 2 --pipelined 0"
if [ "$DEADLINE" -lt 200 ]; then
  # the last few minutes of device time: cornell's target figures alone (issues 13, 14, 15)
  step 70 $B cornell --sizes 1280x1024 --il hybrid,kernel --shadows off,grid \
    --frames 8 --warmup 2 --pipelined 150 --depth 3 --out $R/frameloop.json
  step 80 python3 benchmarks/light_cost.py --size 1280x1024 --shadows grid --frames 5 --warmup 2 \
    --trace-budget shared,per-light \
    --pipelined 30 --out $R/light-cost.json
  step 40 $B $BR --out $R/bvh-box-level-1.json
  echo "done at $SECONDS s" >> $LOG
  tar -czf $OUT/ab.tar.gz.tmp -C $R . && mv $OUT/ab.tar.gz.tmp $OUT/ab.tar.gz
  exit 0
fi
if [ "$DEADLINE" -lt 350 ]; then
  # a short run (little device time left): this tree's target figures first, then the A/B of
  # the deferred trace and the far flux walk on cornell only
  step 90 $B cornell atrium@100k --sizes 1280x1024 --il hybrid,kernel --shadows off,grid \
    --frames 10 --warmup 2 --pipelined 200 --depth 3 --out $R/frameloop.json
  step 90 python3 $LC --trace-budget shared,per-light --out $R/light-cost.json
  step 45 $B $BR --out $R/bvh-box-level-1.json
  step 45 env WGPU_IL_ATOMIC_REFIT=1 $B $BR --out $R/bvh-box-atomic-1.json
  DSC="cornell --sizes 1280x1024 --il hybrid --shadows off,grid --set far_shadow_stride=1,4 --frames 10 --warmup 2 --pipelined 0"
  step 35 bash -c "cd ${PRE_TREE:?} && $B $DSC --out $R/defer-pre-1.json"
  step 35 $B $DSC --out $R/defer-this-1.json
  step 45 python3 $CPU --json $R/frame-cpu-this-1.json
  step 50 python3 $CPU --tree ${S6_TREE:?} --json $R/frame-cpu-s6-1.json
  step 70 $B atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows bvh --set structure_builds=on-change,every-frame --set direct_shadows=map,traced --frames 8 --warmup 2 --pipelined 60 --out $R/atrium-bvh-kept.json
  echo "done at $SECONDS s" >> $LOG
  tar -czf $OUT/ab.tar.gz.tmp -C $R . && mv $OUT/ab.tar.gz.tmp $OUT/ab.tar.gz
  exit 0
fi
step 110 $B cornell atrium@100k --sizes 1280x1024 --il hybrid,kernel --shadows off,grid \
  --frames 15 --warmup 3 --pipelined 300 --depth 3 --out $R/frameloop.json
# issue 15 first (the ninth session's shared trace budget against per-light, and the light
# costs before the sixth session), then the rest
step 100 python3 $LC --trace-budget shared,per-light --out $R/light-cost.json
# issue 14: the viewer's present path at the window's frames in flight ("auto": 3 on a GPU)
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --out $R/viewer-present.json
step 75 bash -c "cd ${BASE_TREE:?} && python3 $LC --out $R/light-cost-base-1.json"
# the thinned views' far field at half their C (WGPU_IL_FAR_THIN=1, off by default): what it
# saves of cornell4's frame (lavapipe: segments 0.37x -> 0.32x of per-light, rel. RMSE 0.0205 ->
# 0.0241 against every VPL traced)
step 90 env WGPU_IL_FAR_THIN=1 python3 $LC --out $R/light-cost-farthin.json
# the far field fused into the blocked-IL trace (passes/far_field.py FUSE_FAR_FIELD) against
# the separate far field pass, same frames
step 45 env WGPU_IL_SEPARATE_FAR_FIELD=1 $B cornell atrium@100k --sizes 1280x1024 --il hybrid \
  --shadows grid --frames 15 --warmup 3 --pipelined 100 --depth 3 --out $R/separate-far-field.json
# the coarse VPL records as storage instead of a uniform array (WGPU_IL_STORAGE_RECORDS=1): the
# blocked IL's lanes read different records, which a constant cache serves one at a time; the
# baseline is frameloop.json's hybrid rows (the blocked pass's and the far field's ms)
step 45 env WGPU_IL_STORAGE_RECORDS=1 $B cornell atrium@100k --sizes 1280x1024 --il hybrid \
  --shadows off,grid --frames 15 --warmup 3 --pipelined 0 --out $R/storage-records.json
# the deferred thinned units (blocked_il.wgsl DEFER_WINDOW) and the far field border walk over
# the union only (common/far_field.wgsl far_flux_border) against PRE_TREE (shadows off: the far
# field pass alone):
# with far_shadow_stride 4 the far segments halve; did the time? (stride 1: the same work)
step 60 bash -c "cd ${PRE_TREE:?} && $B $DS --out $R/defer-pre-1.json"
step 60 $B $DS --out $R/defer-this-1.json
step 50 python3 $CPU --json $R/frame-cpu-this-1.json
step 50 python3 $CPU --tree ${S6_TREE:?} --json $R/frame-cpu-s6-1.json
step 70 $B atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows bvh --set structure_builds=on-change,every-frame --set direct_shadows=map,traced --frames 8 --warmup 2 --pipelined 60 --out $R/atrium-bvh-kept.json
# issue 16: the BVH's box pass level by level (the default) against the atomic pass
# (WGPU_IL_ATOMIC_REFIT=1): the bvh_build pass's ms of the build (bvh_refit=false) and of the
# refit (true) at 1M (and 100k), interleaved A B A B (targets: build <= 1 ms, refit <= 0.3 ms)
step 45 $B $BR --out $R/bvh-box-level-1.json
step 45 env WGPU_IL_ATOMIC_REFIT=1 $B $BR --out $R/bvh-box-atomic-1.json
step 45 $B $BR --out $R/bvh-box-level-2.json
step 45 env WGPU_IL_ATOMIC_REFIT=1 $B $BR --out $R/bvh-box-atomic-2.json
# the BVH's radix sort alone (benchmarks/radix_sort_ab.py, 100k and 1M keys): 6 passes of 5 bits
# (this tree) against 8 of 4 (PRE_TREE), and the scatter through workgroup memory
step 30 bash -c "PYTHONPATH=${PRE_TREE:?} python3 benchmarks/radix_sort_ab.py --repeat 30 > $R/radix-pre.json"
step 30 bash -c "PYTHONPATH=. python3 benchmarks/radix_sort_ab.py --repeat 30 > $R/radix-this.json"
step 30 bash -c "WGPU_IL_RADIX_LOCAL=1 PYTHONPATH=. python3 benchmarks/radix_sort_ab.py --repeat 30 > $R/radix-local.json"
step 150 python3 benchmarks/batch_throughput.py --spec benchmarks/batch_1000_gpu.json --workers 1 --no-kill --out $R/batch-1000.json
step 40 bash -c "cd ${OTHER_TREE:?} && $B $FF --out $R/ff-other-1.json"
step 40 $B $FF --out $R/ff-this-1.json
# the window's frames in flight: "auto" (3 on a GPU) against the 2 of rev 2bc4562 (0.56x/0.65x
# the bench's real FPS: the poll thread resolves a read-back one submission late)
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --frames-in-flight 2 --out $R/viewer-present-2.json
step 60 bash -c "cd ${PRE_TREE:?} && $B $DS --out $R/defer-pre-2.json"
step 60 $B $DS --out $R/defer-this-2.json
step 75 bash -c "cd ${BASE_TREE:?} && python3 $LC --out $R/light-cost-base-2.json"
step 100 python3 $LC --trace-budget shared,per-light --out $R/light-cost-this-2.json
step 50 python3 $CPU --tree ${S6_TREE:?} --json $R/frame-cpu-s6-2.json
step 50 python3 $CPU --json $R/frame-cpu-this-2.json
# (fifteenth session) many lights: the lights beyond both budgets in one pass a kind
# (DirectBatchPass) against the per-view path it replaced (lavapipe 32x24, 1,000 lights:
# 3,038 -> 52 dispatches, frame CPU 25.2 -> 12.5 ms); render() wall and frame CPU at 1280x1024
step 90 python3 benchmarks/many_lights.py --size 1280x1024 --rsm-size 256 --counts 1,100,1000 --frames 30 --renders 3 --clock wall --json $R/many-lights.json
echo "done at $SECONDS s" >> $LOG
tar -czf $OUT/ab.tar.gz.tmp -C $R . && mv $OUT/ab.tar.gz.tmp $OUT/ab.tar.gz
