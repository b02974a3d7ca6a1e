#!/usr/bin/env bash
# Device call: unpack the carried deps (once per machine), CUDA kernel tests, every built-in scene
# on CUDA, and the step benchmark (three variants). Output under $OUT.
set -u
[ -d /tmp/site/warp ] || { mkdir -p /tmp/site && cat ~/wcache/* ${PARTS:-.}/.wgpu_c/p | xz -d | tar x -C /tmp/site; }
[ -f /tmp/site/warp/bin/warp-clang.so ] || xz -d -c ${PARTS:-.}/.wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -m pytest -q -p no:cacheprovider tests/test_springs_kernel.py tests/test_forces_kernel.py \
  tests/test_force_passes.py tests/test_boundary.py 2>&1 | tail -4
for s in cube tetrahedron sphere torus dumbbell; do
  python -m warp_lattice.cli run $s --device cuda --report $OUT/$s.json -q 2>&1 | grep -E "scene|iterations|converged|wall|compression"
done
python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --scenes cube,torus \
  --variants gather-verlet,gather-grid,scatter --iterations 30 --json $OUT/step_v1.json
