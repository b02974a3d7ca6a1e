#!/usr/bin/env bash
# Device call of the strut test's fade (its kernels and the pinned CUDA runs anew), the suite's CUDA cases, and the
# complete runs and population of both trees (issue 20: _base/ is dd4669b's tree, carried). Parts and the first
# three calls as in bench/device_round11.sh's header; then, carrying .wgpu_c and .wgpu_clang (and _base):
#   T1=480 bash bench/device_round13.sh tests
#   later calls on the warm machine: bash bench/device_round13.sh refs,conv | pop
# Modes: tests (the -k cuda cases of TPATH, default all of tests/), refs (the pinned runs checked under the CUDA
# file's "set", then written anew at the defaults), conv (complete runs of both trees, thesis pace, CS sizes), pop
# (bench/population.py of both trees). Each mode writes its JSON and its whole output (MODE.log) under $OUT.
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/a ~/wcache/b .wgpu_c/p | xz -d | tar x -C /tmp/site
  xz -d -c ~/wcache/extra | tar x -C /tmp/site
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg PYTHONFAULTHANDLER=1
NEW=$PWD:/tmp/site
OLD=$PWD/_base:/tmp/site
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
log() { echo "--- $1: $OUT/$1.log (its last lines)"; grep -v "Warning\|^Module\|^Warp\|^   \|return load" "$OUT/$1.log" | tail -n ${2:-30}; }
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    tests) PYTHONPATH=$NEW timeout ${T1:-480} python -m pytest -q -rfE -p no:cacheprovider --continue-on-collection-errors \
             -k "${TK:-cuda}" ${TPATH:-tests} > $OUT/tests.log 2>&1; log tests 30 ;;
    refs) PYTHONPATH=$NEW timeout ${TR:-200} python bench/reference_runs.py --device cuda \
            --check tests/reference_runs_cuda.json > $OUT/refs.log 2>&1
          PYTHONPATH=$NEW timeout ${TR:-200} python bench/reference_runs.py --device cuda \
            --json $OUT/reference_runs_cuda.json >> $OUT/refs.log 2>&1
          log refs 22 ;;
    conv) for t in before after; do
            if [ $t = before ]; then P=$OLD; S=_base/bench/converge.py; else P=$NEW; S=bench/converge.py; fi
            PYTHONPATH=$P timeout ${TC:-200} python $S --device cuda --sizes ${CS:-100,10000} --pace thesis \
              --json $OUT/converge_$t.json >> $OUT/conv.log 2>&1
          done; log conv 12 ;;
    pop) for t in before after; do
           if [ $t = before ]; then P=$OLD; S=_base/bench/population.py; else P=$NEW; S=bench/population.py; fi
           PYTHONPATH=$P timeout ${TPOP:-200} python $S --device cuda --json $OUT/population_$t.json >> $OUT/pop.log 2>&1
         done; log pop 6 ;;
  esac
done
echo "=== end $(date +%T)"
