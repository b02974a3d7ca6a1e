#!/usr/bin/env bash
# Device call: the step benchmark at 1e6-1e8 (gather-verlet), then complete runs at 1e3, 1e5, 1e6.
set -u
[ -d /tmp/site/warp ] || { mkdir -p /tmp/site && cat ~/wcache/* ${PARTS:-.}/.wgpu_c/p | xz -d | tar x -C /tmp/site; }
[ -f /tmp/site/warp/bin/warp-clang.so ] || xz -d -c ${PARTS:-.}/.wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python bench/step.py --device cuda --sizes 100000,1000000,10000000 --scenes cube,torus --variants gather-verlet \
  --settle 600 --iterations 40 --json $OUT/step_v2.json
python bench/step.py --device cuda --sizes 100000000 --scenes cube --variants gather-verlet --settle 10 \
  --iterations 5 --json $OUT/step_1e8.json
python bench/converge.py --device cuda --sizes 1000,100000 --json $OUT/converge_small.json
timeout ${T1E6:-250} python bench/converge.py --device cuda --sizes 1000000 --json $OUT/converge_1e6.json
