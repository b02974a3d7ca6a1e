#!/usr/bin/env bash
# Device calls of the fourth session: the motion maxima through int32 atomics on float bits (1,024 slots),
# Warp's deterministic mode with a per-thread record bound that doubles on demand, and its cost; the queued
# boundary response (bench/step.py variant `queued`, bench/kernel_times.py --queue). Parts and calls
# as bench/device_round5.sh (its header says how to build them), one call:
#   carry .wgpu_a (cp to ~/wcache/a), .wgpu_b (~/wcache/b), then .wgpu_c+.wgpu_clang+.wgpu_t+.devtree with
#   export PARTS=$PWD; cd .devtree && bash bench/device_round7.sh v4
# (.devtree_base: the tree of the commit before, `git archive 1894b6d`, for a baseline on the same card)
set -u
source "$(dirname "$0")/device_setup.sh"
case "${1:-v4}" in
  v4)
    [ -d ../.devtree_base ] && (cd ../.devtree_base && PYTHONPATH=$PWD:/tmp/site timeout 75 python bench/step.py \
      --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet --settle 300 --iterations 40 \
      --json $OUT/step_base_1894b6d.json 2>&1 | tail -3)
    timeout 80 python -m pytest -q -p no:cacheprovider -k "cuda" tests/test_motion_reduction.py \
      tests/test_deterministic_records.py tests/test_boundary_queue.py tests/test_graph_stepper.py \
      tests/test_force_passes.py 2>&1 | tail -3
    timeout 130 python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,queued,worlds --settle 600 --iterations 40 --json $OUT/step_v4.json 2>&1 | tail -9
    timeout 40 python bench/step.py --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet \
      --settle 300 --iterations 40 --json $OUT/step_v4_settle300.json 2>&1 | tail -3
    timeout 70 python bench/kernel_times.py --queue --sizes 10000,100000,10000000 --json $OUT/kernel_times_v4.json 2>&1 | tail -90
    timeout 90 python bench/determinism.py --device cuda --nodes 1000000 --modes off,run-to-run,gpu-to-gpu \
      --json $OUT/determinism_h100.json 2>&1 | tail -6
    timeout ${T1:-150} python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
      --report-every 100000 --json $OUT/converge_1e6_v4.json 2>&1 | tail -8 ;;
  short)  # the same, most needed first, to fit a call of ~6 minutes
    timeout 75 python bench/step.py --device cuda --sizes 10000,100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,queued,worlds --settle 600 --iterations 40 --json $OUT/step_v4.json 2>&1 | tail -9
    [ -d ../.devtree_base ] && (cd ../.devtree_base && PYTHONPATH=$PWD:/tmp/site timeout 50 python bench/step.py \
      --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet --settle 300 --iterations 40 \
      --json $OUT/step_base_1894b6d.json 2>&1 | tail -3)
    timeout 30 python bench/step.py --device cuda --sizes 100000,10000000 --scenes cube --variants gather-verlet \
      --settle 300 --iterations 40 --json $OUT/step_v4_settle300.json 2>&1 | tail -3
    timeout 45 python bench/kernel_times.py --queue --sizes 10000,100000,10000000 --json $OUT/kernel_times_v4.json 2>&1 | tail -90
    timeout 60 python bench/determinism.py --device cuda --nodes 1000000 --modes off,run-to-run,gpu-to-gpu \
      --json $OUT/determinism_h100.json 2>&1 | tail -6
    timeout 60 python -m pytest -q -p no:cacheprovider -k "cuda" tests/test_motion_reduction.py \
      tests/test_deterministic_records.py tests/test_boundary_queue.py tests/test_force_passes.py 2>&1 | tail -3
    timeout ${T1:-140} python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
      --report-every 100000 --json $OUT/converge_1e6_v4.json 2>&1 | tail -8 ;;
  tiny)  # under 3 minutes: the change against its baseline on the same card, and the deterministic mode's cost
    timeout 50 python bench/step.py --device cuda --sizes 100000,1000000,10000000 --scenes cube \
      --variants gather-verlet,queued --settle 300 --iterations 40 --json $OUT/step_v4_settle300.json 2>&1 | tail -7
    [ -d ../.devtree_base ] && (cd ../.devtree_base && PYTHONPATH=$PWD:/tmp/site timeout 50 python bench/step.py \
      --device cuda --sizes 100000,1000000,10000000 --scenes cube --variants gather-verlet --settle 300 \
      --iterations 40 --json $OUT/step_base_1894b6d.json 2>&1 | tail -4)
    timeout 50 python bench/determinism.py --device cuda --nodes 1000000 --modes off,run-to-run \
      --json $OUT/determinism.json 2>&1 | tail -5
    timeout 25 python bench/kernel_times.py --queue --sizes 100000 --json $OUT/kernel_times_v4.json 2>&1 | tail -32
    timeout 40 python -m pytest -q -p no:cacheprovider -k "cuda" tests/test_boundary_queue.py \
      tests/test_deterministic_records.py 2>&1 | tail -3 ;;
esac
