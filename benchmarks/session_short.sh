set -uo pipefail
B="python3 -m wgpu_il.bench"
timeout 40 $B cornell --sizes 1280x1024 --il hybrid --shadows off,grid --set far_vpls=16,32 --set shadow_map_size=1024,2048 --frames 20 --warmup 2 --out $OUT/fidelity-cost.json 2>&1 | grep -v '^\s*$' | cut -c1-200
timeout 50 $B atrium@100k atrium@1M --sizes 1280x1024 --il kernel --shadows grid,bvh --frames 8 --warmup 1 --out $OUT/bvh-scaling.json 2>&1 | grep -v '^\s*$' | cut -c1-200
timeout 20 $B cornell --sizes 1280x1024 --il kernel --shadows grid,bvh --set direct_shadows=map,traced --frames 15 --warmup 1 --out $OUT/direct-traced.json 2>&1 | grep -v '^\s*$' | cut -c1-200
timeout 40 $B atrium@5M --sizes 1280x1024 --il kernel --shadows bvh --frames 3 --warmup 1 --out $OUT/bvh-5m.json 2>&1 | grep -v '^\s*$' | cut -c1-200
timeout 30 $B cornell4 cornell --sizes 1280x1024 --shadows grid --frames 10 --warmup 1 --out $OUT/many-lights.json 2>&1 | grep -v '^\s*$' | cut -c1-200
