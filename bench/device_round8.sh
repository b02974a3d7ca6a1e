#!/usr/bin/env bash
# Device call of the fifth session: Warp's deterministic mode's cost at 1e6 nodes (bench/determinism.py, which
# now prints each row as it is measured); the CUDA tests of the queued boundary (its scatter case in
# deterministic mode) and of the deterministic records; a 1e6 complete run with the queue on by default
# (CUDA, N >= 250,000); then the whole test suite's CUDA cases. Parts and calls as bench/device_round7.sh:
#   export PARTS=$PWD; cd .devtree && bash bench/device_round8.sh [all|det]
# (`det`: the deterministic mode's cost alone, at 1e6 and 1e5 nodes, after the first call's check of every
# iteration's sorted springs had cost minutes at 1e6)
set -u
source "$(dirname "$0")/device_setup.sh"
for n in $([ "${1:-all}" = det ] && echo 1000000 100000 || echo 1000000); do
  timeout 240 python bench/determinism.py --device cuda --nodes $n --modes off,run-to-run,gpu-to-gpu \
    --json $OUT/determinism_${n}_h100.json 2>&1 | grep -v "^Module\|^Warp\|^   \|^     " | tail -8
done
[ "${1:-all}" = det ] && exit 0
timeout 90 python -m pytest -q -p no:cacheprovider -k "cuda" tests/test_boundary_queue.py \
  tests/test_deterministic_records.py 2>&1 | tail -15
timeout 140 python bench/converge.py --device cuda --sizes 1000000 --max-iterations 2000000 \
  --report-every 100000 --json $OUT/converge_1e6_v5.json 2>&1 | tail -3
timeout ${T2:-150} python -m pytest -q -p no:cacheprovider -x -k "cuda" tests 2>&1 | tail -6
