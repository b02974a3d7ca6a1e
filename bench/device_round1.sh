#!/usr/bin/env bash
# One device call: unpack the carried deps, check CUDA, run the kernel tests on CUDA, every
# built-in scene on CUDA, and the step benchmark. Output under $OUT.
set -u
[ -d /tmp/site/warp ] || { mkdir -p /tmp/site && cat ~/wcache/* .wgpu_c/p | xz -d | tar x -C /tmp/site; }
[ -f /tmp/site/warp/bin/warp-clang.so ] || xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python -c "import warp as wp; wp.init(); print(wp.get_cuda_device_count(), wp.get_device('cuda:0').name)"
python -m pytest -q -p no:cacheprovider tests/test_springs_kernel.py 2>&1 | tail -3
for s in cube tetrahedron sphere torus dumbbell; do
  python -m warp_lattice.cli run $s --device cuda --out $OUT/$s.usdc --report $OUT/$s.json -q 2>&1 | tail -12
done
python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --scenes cube,torus --json $OUT/step_v0.json
