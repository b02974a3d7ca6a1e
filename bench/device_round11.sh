#!/usr/bin/env bash
# Device call of the one stepper against the code before it (issue 20): bench/step.py of both trees on one card in
# one call, the pinned reference runs on CUDA (both trees: the same lattices?), and the suite's CUDA cases. The
# tree before is a copy of its warp_lattice/, kernels/, scenes/ and bench/{step,reference_runs}.py in _base/
# (excluded from git: carry it). Parts and the first two calls as in bench/device_round10.sh's
# header; then:
#   carry .wgpu_c .wgpu_clang: bash bench/device_round11.sh step
#   later calls on the warm machine: bash bench/device_round11.sh kt,refs | conv | pop | tests
# Each mode writes its JSON and its whole output (MODE.log) under $OUT as it goes and prints the log's last lines.
set -u
. bench/device_parts.sh
NEW=$PWD:/tmp/site
OLD=$PWD/_base:/tmp/site
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    none) ;;
    step) SZ=${SIZES:-10000,100000,1000000,10000000}
          for size1 in ${SZ//,/ }; do
              PYTHONPATH=$OLD timeout ${TS:-200} python _base/bench/step.py --device cuda --sizes $size1 --scenes cube \
                --variants gather-verlet,queued --iterations 40 --settle 300 --json $OUT/step_before_$size1.json \
                >> $OUT/step.log 2>&1
              PYTHONPATH=$NEW timeout ${TS:-200} python bench/step.py --device cuda --sizes $size1 --scenes cube \
                --variants graphs,launches,queued --iterations 40 --settle 300 --json $OUT/step_after_$size1.json \
                >> $OUT/step.log 2>&1
          done; log step 40 ;;
    refs) PYTHONPATH=$OLD timeout ${TR:-250} python _base/bench/reference_runs.py --device cuda \
            --json $OUT/reference_runs_cuda_before.json > $OUT/refs.log 2>&1
          PYTHONPATH=$NEW timeout ${TR:-250} python bench/reference_runs.py --device cuda \
            --check $OUT/reference_runs_cuda_before.json --json $OUT/reference_runs_cuda_after.json >> $OUT/refs.log 2>&1
          log refs 25 ;;
    kt) for t in before after; do
          if [ $t = before ]; then P=$OLD; S=_base/bench/kernel_times.py; else P=$NEW; S=bench/kernel_times.py; fi
          PYTHONPATH=$P timeout ${TK2:-200} python $S --sizes ${KSIZES:-100000,10000000} --settle 300 --iterations 20 \
            --queue --json $OUT/kernel_times_$t.json >> $OUT/kt.log 2>&1
        done; log kt 10 ;;
    conv) for t in before after; do  # complete runs, thesis pace (CS sizes, default 100 and 10,000 nodes)
            if [ $t = before ]; then P=$OLD; S=_base/bench/converge.py; else P=$NEW; S=bench/converge.py; fi
            PYTHONPATH=$P timeout ${TC:-200} python $S --device cuda --sizes ${CS:-100,10000} --pace thesis \
              --json $OUT/converge_$t.json >> $OUT/conv.log 2>&1
          done; log conv 12 ;;
    pop) for t in before after; do
           if [ $t = before ]; then P=$OLD; S=_base/bench/population.py; else P=$NEW; S=bench/population.py; fi
           PYTHONPATH=$P timeout ${TPOP:-200} python $S --device cuda --json $OUT/population_$t.json >> $OUT/pop.log 2>&1
         done; log pop 6 ;;
    tests) PYTHONPATH=$NEW timeout ${T1:-420} python -m pytest -q -rfE -p no:cacheprovider --continue-on-collection-errors \
             -k "${TK:-cuda}" ${TPATH:-tests} > $OUT/tests.log 2>&1; log tests 25 ;;
  esac
done
echo "=== end $(date +%T)"
