#!/usr/bin/env bash
# Device calls for the batched worlds. Parts: ~/wcache/{a,b} (warp, trimesh, usd), ~/ecache/{e,f} (dask, scipy,
# matplotlib), .wgpu_c, .wgpu_t (pytest), .wgpu_clang. Modes:
#   check:      the worlds/batch/agreement tests on CUDA, the 10M step benchmark, CPU-vs-CUDA complete runs
#   experiment: the whole default experiment (410 runs) with batching on the GPU
#   converge:   a 1e6-node complete run as one world of simulate_batch
# Building the extra parts here (they stay out of git, listed in .git/info/exclude):
#   .wgpu_a/.wgpu_b/.wgpu_c: bash ../shared/tools/gpu-warp-parts.sh
#   .wgpu_clang/warp-clang.so.xz: xz -c "$(python -c 'import warp,os;print(os.path.dirname(warp.__file__))')/bin/warp-clang.so"
#   .wgpu_e/.wgpu_f: pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp
#     --platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux_2_28_x86_64 -d whl
#     dask distributed cloudpickle toolz partd locket fsspec pyyaml msgpack psutil tornado tblib zict jinja2
#     markupsafe click urllib3 importlib_metadata zipp scipy matplotlib kiwisolver pillow fonttools contourpy
#     cycler pyparsing python-dateutil six; unzip every wheel into one folder, tar | xz, split -b 30000000
#   .wgpu_t: the same for pytest pluggy iniconfig packaging hypothesis attrs sortedcontainers (one part)
# Calls: carry .wgpu_a (cp to ~/wcache/a), .wgpu_b (~/wcache/b), .wgpu_e+.wgpu_f (cp to ~/ecache/e, f), then
# .wgpu_c+.wgpu_clang+.wgpu_t+.devtree with: export PARTS=$PWD; cd .devtree && bash bench/device_round5.sh MODE
set -u
source "$(dirname "$0")/device_setup.sh"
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
