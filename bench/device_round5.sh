#!/usr/bin/env bash
# Device calls for the batched worlds. Parts: ~/wcache/{a,b} (warp, trimesh, usd), ~/ecache/{e,f} (dask, scipy,
# matplotlib), .wgpu_c, .wgpu_t (pytest), .wgpu_clang. Modes:
#   check:      the worlds/batch/agreement tests on CUDA, the 10M step benchmark, CPU-vs-CUDA complete runs
#   experiment: the whole default experiment (410 runs) with batching on the GPU
#   converge:   a 1e6-node complete run as one world of simulate_batch
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/* ${PARTS:-.}/.wgpu_c/p | xz -d | tar x -C /tmp/site
  [ -n "$(ls ~/ecache 2>/dev/null)" ] && cat ~/ecache/* | xz -d | tar x -C /tmp/site
  xz -d -c ${PARTS:-.}/.wgpu_t/p | tar x -C /tmp/site
  xz -d -c ${PARTS:-.}/.wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 MPLBACKEND=Agg
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
case "${1:-check}" in
  tests)
    timeout 150 python -m pytest -q -p no:cacheprovider tests/test_worlds.py tests/test_simulate_batch.py \
      tests/test_device_agreement.py tests/test_force_passes.py 2>&1 | tail -6
    timeout 60 python bench/step.py --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet \
      --settle 300 --iterations 30 --json $OUT/step_v3.json 2>&1 | tail -3 ;;
  all)
    timeout 100 python -m pytest -q -p no:cacheprovider tests/test_worlds.py tests/test_simulate_batch.py \
      tests/test_device_agreement.py 2>&1 | tail -4
    timeout 200 python bench/experiment.py --device cuda --json $OUT/experiment_cuda.json --out /tmp/exp --keep \
      2>&1 | grep -v "Warning\|legend\|converged .* it," | tail -12
    mkdir -p $OUT/exp; cp /tmp/exp/report.md $OUT/exp/ 2>/dev/null
    timeout 50 python bench/step.py --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet \
      --settle 300 --iterations 30 --json $OUT/step_v3.json 2>&1 | tail -3
    for det in off run-to-run; do
      timeout 30 python bench/step.py --device cuda --sizes 1000000 --scenes cube --variants scatter --settle 100 \
        --iterations 20 --deterministic $det --json $OUT/step_det_$det.json 2>&1 | tail -1
    done
    ;;
  check)
    python -c "import numpy, scipy, matplotlib, distributed; print('numpy', numpy.__version__, 'scipy', scipy.__version__)"
    timeout 200 python -m pytest -q -p no:cacheprovider tests/test_worlds.py tests/test_simulate_batch.py \
      tests/test_device_agreement.py tests/test_controller_batch.py 2>&1 | tail -6
    python bench/step.py --device cuda --sizes 100000,1000000,10000000 --scenes cube,torus --variants gather-verlet \
      --settle 600 --iterations 40 --json $OUT/step_v3.json 2>&1 | tail -8
    for det in off run-to-run; do
      python bench/step.py --device cuda --sizes 1000000 --scenes cube --variants scatter,gather-verlet --settle 200 \
        --iterations 20 --deterministic $det --json $OUT/step_det_$det.json 2>&1 | tail -2
    done
    timeout 150 python bench/agreement.py --nodes 100 --seeds 1:6 --json $OUT/agreement.json 2>&1 | tail -12 ;;
  experiment)
    timeout 560 python bench/experiment.py --device cuda --json $OUT/experiment_cuda.json --out /tmp/exp --keep \
      2>&1 | tail -25; mkdir -p $OUT/exp; cp /tmp/exp/report.md /tmp/exp/*.csv $OUT/exp/ 2>/dev/null; ls /tmp/exp ;;
  converge)
    timeout ${T1E6:-560} python bench/converge.py --device cuda --sizes 1000000 --batch --max-iterations 2000000 \
      --json $OUT/converge_1e6_batch.json ;;
esac
