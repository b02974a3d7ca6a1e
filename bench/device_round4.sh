#!/usr/bin/env bash
# Device calls of the second session. `bash bench/device_round4.sh converge`: complete runs at 1e5 and 1e6 on CUDA;
# `bash bench/device_round4.sh soak`: the CUDA soak of every built-in scene, then the device-parametrised tests on CUDA.
set -u
[ -d /tmp/site/warp ] || { mkdir -p /tmp/site && cat ~/wcache/* ${PARTS:-.}/.wgpu_c/p | xz -d | tar x -C /tmp/site; }
[ -f /tmp/site/warp/bin/warp-clang.so ] || xz -d -c ${PARTS:-.}/.wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
case "${1:-converge}" in
  converge)
    python bench/converge.py --device cuda --sizes 100000 --json $OUT/converge_1e5.json
    timeout ${T1E6:-330} python bench/converge.py --device cuda --sizes 1000000 --json $OUT/converge_1e6.json ;;
  soak)
    python bench/soak.py --device cuda --iterations 100000 --json $OUT/soak_cuda.json
    [ -d /tmp/site/pytest ] || xz -d -c ${PARTS:-.}/.wgpu_t/p | tar x -C /tmp/site
    timeout 240 python -m pytest -q -p no:cacheprovider -k "cuda" tests --ignore=tests/test_structure.py --continue-on-collection-errors 2>&1 | tail -15 ;;
esac
