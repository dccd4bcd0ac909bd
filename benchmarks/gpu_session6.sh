#!/usr/bin/env bash
# The sixth session's measurements for one warm GPU machine, most wanted first (each step has a
# cap, and the steps past DEADLINE seconds are skipped and logged as such):
#   1. issue 15: the light costs of this tree against BASE_TREE (the revision before the
#      low-res light sums and the point light's far field at C/2), interleaved A, B, A, B;
#   2. issue 17: the 1000-job batch against one renderer's pipelined rate (pipelined workers);
#   3. issue 13: the default frame of OTHER_TREE (the shared-memory far field) and of PACK_TREE
#      (if set: the coarse VPLs as uniform records) against this tree's, interleaved (the far
#      field's pass times tell them apart);
#   4. issue 14: the viewer's present path at 3 frames in flight against 2;
#   5. issue 16: atrium@1M with the BVH kept while nothing moves (structure_builds, the new
#      default) against built every frame, with the shadow map and traced direct shadows; the
#      atrium@1M grid row and the pipelined proxies.
# Prepare (here):
#   mkdir -p .other/base .other/tree
#   git archive 9259bc3 wgpu_il wgsl benchmarks | tar -x -C .other/base
#   git archive farfield-tiled wgpu_il wgsl | tar -x -C .other/tree
#   git archive farpack wgpu_il wgsl | tar -x -C .other/pack   # optional (PACK_TREE)
# run: carry [".gl", ".whl", ".other"], command:
#   source .gl/setup.sh && BASE_TREE=.other/base OTHER_TREE=.other/tree DEADLINE=540 bash benchmarks/gpu_session6.sh
# Results: $OUT/ab.tar.gz (one file: a lent machine returns at most 8).
set -uo pipefail
source benchmarks/device_steps.sh  # $R, $LOG, DEADLINE and step()
B="python3 -m wgpu_il.bench"
LC="benchmarks/light_cost.py --size 1280x1024 --shadows grid --frames ${LC_FRAMES:-10} --pipelined ${LC_PIPELINED:-60}"
FF="cornell --sizes 1280x1024 --il hybrid --shadows off,grid --frames 15 --warmup 3 --pipelined 100 --depth 3"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm,temperature.gpu --format=csv >> $LOG 2>&1
git log --oneline -1 >> $LOG 2>&1
lc() { step 75 bash -c "cd ${BASE_TREE:?} && python3 $LC --out $R/light-cost-base-$1.json"
        step 75 python3 $LC --out $R/light-cost-this-$1.json; }
lc 1
step 70 $B atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows bvh --set structure_builds=on-change,every-frame --set direct_shadows=map,traced --frames 8 --warmup 2 --pipelined 60 --out $R/atrium-bvh-kept.json
if [ "$DEADLINE" -lt 400 ]; then  # a short run: one far-field round before the long batch
  step 40 bash -c "cd ${OTHER_TREE:?} && $B $FF --out $R/ff-other-0.json"
  step 40 $B $FF --out $R/ff-this-0.json
fi
step 200 python3 benchmarks/batch_throughput.py --spec benchmarks/batch_1000_gpu.json --workers 1 --no-kill --out $R/batch-1000.json
for i in 1 2; do
  step 40 bash -c "cd ${OTHER_TREE:?} && $B $FF --out $R/ff-other-$i.json"
  [ -n "${PACK_TREE:-}" ] && step 40 bash -c "cd $PACK_TREE && $B $FF --out $R/ff-pack-$i.json"
  step 40 $B $FF --out $R/ff-this-$i.json
done
lc 2
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --frames-in-flight 3 --out $R/viewer-fif3.json
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --frames-in-flight 2 --out $R/viewer-fif2.json
step 60 $B atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows grid,proxies --frames 8 --warmup 2 --pipelined 60 --out $R/atrium-grid-proxies.json
echo "done at $SECONDS s" >> $LOG
tar -czf $OUT/ab.tar.gz.tmp -C $R . && mv $OUT/ab.tar.gz.tmp $OUT/ab.tar.gz
