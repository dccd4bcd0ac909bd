#!/usr/bin/env bash
# The measurements the fifth session prepared and could not run (benchmarks/results/
# h100-2026-12-17.md, "What ran, and what could not"), for one warm GPU machine:
#   git archive farfield-tiled wgpu_il wgsl | tar -x -C .other/tree   # the tree to compare
#   run: carry [".gl", ".whl", ".other"], command:
#   source .gl/setup.sh && OTHER_TREE=.other/tree DEADLINE=400 bash benchmarks/gpu_second_run.sh
# The other tree's and this tree's default frames (hybrid) interleaved A, B, A, B (the far
# field's pass times tell the two apart), the queue's timestamp period, the 1000-job batch
# against one renderer's pipelined rate, the light costs, the viewer at 3 frames in flight
# against 2 with a cProfile of its draws, the atrium@1M grid row and the pipelined proxies.
# Results: $OUT/ab.tar.gz (one file: a lent machine returns at most 8).
set -uo pipefail
source benchmarks/device_steps.sh  # $R, $LOG, DEADLINE and step()
FF="cornell occluder --sizes 1280x1024 --il hybrid --shadows off,grid --frames 15 --warmup 3 --pipelined 100 --depth 3"
B="python3 -m wgpu_il.bench"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm,temperature.gpu --format=csv >> $LOG 2>&1
step 20 python3 -c "from wgpu_il.gpu.device import get_gpu; from wgpu_il.gpu import resources as g; print('timestamp period ns', g.timestamp_period_ns(get_gpu().device))"
for i in 1 2; do
  [ $i = 2 ] && step 200 python3 benchmarks/batch_throughput.py --spec benchmarks/batch_1000_gpu.json --workers 1 --no-kill --out $R/batch-1000.json
  step 40 bash -c "cd ${OTHER_TREE:?a tree to compare: see above} && python3 -c 'import wgpu_il; print(wgpu_il.__file__)' && $B $FF --out $R/ff-other-$i.json"
  step 40 $B $FF --out $R/ff-this-$i.json
done
step 70 python3 benchmarks/light_cost.py --size 1280x1024 --shadows grid --frames 10 --pipelined 100 --out $R/light-cost-after.json
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --frames-in-flight 3 --out $R/viewer-fif3.json
step 45 python3 benchmarks/viewer_present.py --size 1280x1024 --frames 300 --shadows off,grid --targets texture --frames-in-flight 2 --out $R/viewer-fif2.json
step 60 python3 benchmarks/viewer_profile.py
step 60 $B atrium@1M atrium@100k --sizes 1280x1024 --il kernel --shadows grid,proxies --frames 8 --warmup 2 --pipelined 60 --out $R/atrium-grid-proxies.json
