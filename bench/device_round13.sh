#!/usr/bin/env bash
# Device call of the strut test's fade: the pinned CUDA runs checked under their file's "set" and written anew at the
# defaults, and the suite's CUDA cases. Parts and the first three calls as in bench/device_round11.sh's header;
# then, carrying .wgpu_c and .wgpu_clang:
#   TR=270 bash bench/device_round13.sh refs   (on an H100 at 31900cb, TR=150 gave only the cube's two rows a pass)
#   a later call on the warm machine: T1=480 bash bench/device_round13.sh tests
# (the complete runs and the population of both trees: bench/device_round11.sh conv | pop, carrying _base too).
# Each mode writes its JSON and its whole output (MODE.log) under $OUT.
set -u
. bench/device_parts.sh
NEW=$PWD:/tmp/site
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    tests) PYTHONPATH=$NEW timeout ${T1:-480} python -m pytest -q -rfE -p no:cacheprovider --continue-on-collection-errors \
             -k "${TK:-cuda}" ${TPATH:-tests} > $OUT/tests.log 2>&1; log tests 30 ;;
    refs) # the new pins first (the first pass compiles: about 80 s of the cube's first row on an H100), then the old
          # pins checked under their file's "set"
          PYTHONPATH=$NEW timeout ${TR:-270} python bench/reference_runs.py --device cuda \
            --json $OUT/reference_runs_cuda.json > $OUT/refs.log 2>&1
          PYTHONPATH=$NEW timeout ${TR:-270} python bench/reference_runs.py --device cuda \
            --check tests/reference_runs_cuda.json >> $OUT/refs.log 2>&1
          log refs 22 ;;
  esac
done
echo "=== end $(date +%T)"
