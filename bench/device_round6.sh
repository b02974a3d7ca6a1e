#!/usr/bin/env bash
# Device calls of the third session: the (S, N) candidate list (100M nodes), simulate stepping from captured graphs
# (GraphStepper) beside the plain Stepper, and the first CUDA runs of the worlds code. Parts and calls as bench/device_round5.sh
# (its header says how to build them). Modes (first and second: two calls of under 600 s each; next: the runs
# the third session left, one call):
#   step:     the CUDA tests of the worlds, batches and kernels; bench/step.py for the plain Stepper and the
#             worlds path at 1e5..1e7 (cube, torus), then 1e8 nodes (cube); Warp's deterministic mode at 1e6
#   converge: a complete 1e6-node run (simulate, graphs: the default on CUDA); bench/agreement.py (CPU vs CUDA)
#   experiment: the default experiment (410 runs) batched on the GPU
set -u
source "$(dirname "$0")/device_setup.sh"
case "${1:-step}" in
  next)  # what the third session could not run (the partial-slot maxima, determinism, agreement), under 600 s
    timeout 60 python -m pytest -q -p no:cacheprovider tests/test_device_agreement.py tests/test_motion_reduction.py \
      -k "cuda or agree" 2>&1 | tail -3
    timeout 130 python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,worlds --settle 600 --iterations 40 --json $OUT/step_v4.json 2>&1 | tail -9
    timeout 60 python bench/kernel_times.py --sizes 100000,10000000 --json $OUT/kernel_times_v4.json 2>&1 | tail -30
    for det in off run-to-run; do
      timeout 35 python bench/step.py --device cuda --sizes 1000000 --scenes cube --variants scatter \
        --settle 100 --iterations 20 --deterministic $det --json $OUT/step_det_$det.json 2>&1 | tail -1
    done
    timeout ${T1:-230} python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
      --report-every 100000 --json $OUT/converge_1e6_v4.json 2>&1 | tail -8 ;;
  first)  # the most-needed figures in one call (under 600 s)
    timeout 100 python -m pytest -q -p no:cacheprovider -k "cuda" tests/test_graph_stepper.py tests/test_worlds.py \
      tests/test_simulate_batch.py tests/test_force_passes.py 2>&1 | tail -4
    timeout 110 python bench/step.py --device cuda --sizes 100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,worlds --settle 200 --iterations 30 --json $OUT/step_v3.json 2>&1 | tail -7
    timeout 80 python bench/step.py --device cuda --sizes 100000000 --scenes cube --variants gather-verlet \
      --settle 40 --iterations 8 --json $OUT/step_1e8.json 2>&1 | tail -2
    timeout ${T1:-270} python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
      --report-every 100000 --json $OUT/converge_1e6.json 2>&1 | tail -14 ;;
  second)
    timeout 150 python bench/agreement.py --nodes 100 --seeds 1:6 --json $OUT/agreement.json 2>&1 | tail -12
    timeout 60 python -m pytest -q -p no:cacheprovider tests/test_device_agreement.py 2>&1 | tail -2
    for det in off run-to-run; do
      timeout 40 python bench/step.py --device cuda --sizes 1000000 --scenes cube --variants scatter \
        --settle 100 --iterations 20 --deterministic $det --json $OUT/step_det_$det.json 2>&1 | tail -1
    done
    timeout 60 python bench/step.py --device cuda --sizes 10000000 --scenes torus --variants gather-verlet,worlds \
      --settle 200 --iterations 30 --json $OUT/step_v3_torus.json 2>&1 | tail -2 ;;
  step)
    timeout 150 python -m pytest -q -p no:cacheprovider -k "cuda or agreement" tests/test_graph_stepper.py \
      tests/test_worlds.py tests/test_simulate_batch.py tests/test_device_agreement.py tests/test_force_passes.py \
      tests/test_springs_kernel.py tests/test_forces_kernel.py 2>&1 | tail -8
    timeout 140 python bench/step.py --device cuda --sizes 100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,worlds --settle 300 --iterations 40 --json $OUT/step_v3.json 2>&1 | tail -7
    timeout 60 python bench/step.py --device cuda --sizes 10000000 --scenes torus --variants gather-verlet,worlds \
      --settle 300 --iterations 30 --json $OUT/step_v3_torus.json 2>&1 | tail -2
    timeout 120 python bench/step.py --device cuda --sizes 100000000 --scenes cube --variants gather-verlet \
      --settle 60 --iterations 10 --json $OUT/step_1e8.json 2>&1 | tail -2
    for det in off run-to-run; do
      timeout 40 python bench/step.py --device cuda --sizes 1000000 --scenes cube --variants scatter \
        --settle 100 --iterations 20 --deterministic $det --json $OUT/step_det_$det.json 2>&1 | tail -1
    done ;;
  converge)
    timeout ${T1:-300} python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
      --report-every 100000 --json $OUT/converge_1e6.json 2>&1 | tail -14
    timeout 150 python bench/agreement.py --nodes 100 --seeds 1:6 --json $OUT/agreement.json 2>&1 | tail -12 ;;
  experiment)
    timeout 300 python bench/experiment.py --device cuda --json $OUT/experiment_cuda.json --out /tmp/exp --keep \
      2>&1 | tail -15; mkdir -p $OUT/exp; cp /tmp/exp/report.md /tmp/exp/*.csv $OUT/exp/ 2>/dev/null ;;
esac
