#!/usr/bin/env bash
# Device call of the still test (controller.still_fraction) and the paces (issue 16), and the suite's CUDA cases of
# the controller, the resident loop and the reductions (issue 20). Parts and the first three calls as in
# bench/device_round11.sh's header; then, carrying .wgpu_c and .wgpu_clang:
#   bash bench/device_round12.sh tests,small,pop,large
# Modes: tests (TPATH, T1), small (complete runs at 100 nodes, thesis and spacing paces), pop (bench/population.py at
# the spacing pace, with and without the still test: PF, the fractions), large (complete runs at LS sizes, spacing pace, still test off
# and on; TL a run's limit). Each mode writes its JSON and its whole output (MODE.log) under $OUT.
set -u
. bench/device_parts.sh
export PYTHONPATH=$PWD:/tmp/site
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    tests) timeout ${T1:-300} python -m pytest -q -rfE -p no:cacheprovider -k "${TK:-cuda}" \
             ${TPATH:-tests/test_control_device.py tests/test_motion_reduction.py tests/test_resident.py} \
             > $OUT/tests.log 2>&1; log tests 25 ;;
    small) timeout ${TS:-120} python bench/converge.py --device cuda --sizes 100 --pace thesis,spacing \
             --json $OUT/converge_small.json > $OUT/small.log 2>&1
           timeout ${TS:-120} python bench/converge.py --device cuda --sizes 100 --pace spacing \
             --set controller.still_fraction=0.1 --json $OUT/converge_small_still.json >> $OUT/small.log 2>&1
           log small 8 ;;
    pop) for f in ${PF:-0.1 0.0}; do
           timeout ${TP:-150} python bench/population.py --device cuda --set controller.pace=spacing \
             --set controller.still_fraction=$f --json $OUT/population_spacing_still$f.json >> $OUT/pop.log 2>&1
         done; log pop 6 ;;
    large) for n in ${LS:-10000,100000}; do
             for f in 0.1 0.0; do
               timeout ${TL:-150} python bench/converge.py --device cuda --sizes $n --pace spacing \
                 --set controller.still_fraction=$f --json $OUT/converge_${n}_still$f.json >> $OUT/large.log 2>&1
             done
           done; log large 12 ;;
  esac
done
echo "=== end $(date +%T)"
