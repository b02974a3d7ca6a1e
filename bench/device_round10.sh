#!/usr/bin/env bash
# Device call of the GPU rows the open issues ask for: both paces of complete runs (bench/converge.py), the suite's
# CUDA cases, the live view's cost (bench/view_overhead.py), the rank check at 1e6 nodes (bench/rigidity_scaling.py;
# scipy on the host's cores) and the field solid on the GPU (bench/solid.py). Parts: .wgpu_a/b/c from
# ../shared/tools/gpu-warp-parts.sh (WITH_USD=0 WARP_VERSION=1.20.1, EXTRA="scipy pytest pluggy iniconfig packaging
# hypothesis attrs sortedcontainers networkx charset-normalizer rich markdown-it-py mdurl pygments"), .wgpu_d (viser
# and its wheels, manifold3d: pip download --no-deps, unzipped, tar | xz) and .wgpu_clang/warp-clang.so.xz. Calls:
#   carry .wgpu_a: rm -rf ~/wcache && mkdir -p ~/wcache && cp .wgpu_a/p ~/wcache/a
#   carry .wgpu_b .wgpu_d: cp .wgpu_b/p ~/wcache/b && cp .wgpu_d/p ~/wcache/extra
#   carry .wgpu_c .wgpu_clang: bash bench/device_round10.sh pace
#   later calls on the warm machine: bash bench/device_round10.sh tests,view | rigid,solid | determinism (alone:
#   deterministic mode recompiles the spring module for each doubling of its record bound, minutes on a fresh machine)
# Each mode writes its JSON and its whole output (MODE.log) under $OUT as it goes, and prints the log's last lines
# when it ends; a mode cut off by its timeout, or a call cut off by its limit, keeps what it wrote there.
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/a ~/wcache/b .wgpu_c/p | xz -d | tar x -C /tmp/site
  xz -d -c ~/wcache/extra | tar x -C /tmp/site
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 MPLBACKEND=Agg PYTHONFAULTHANDLER=1  # SIGABRT: every thread's stack
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
log() { echo "--- $1: $OUT/$1.log (its last lines)"; grep -v "Warning\|^Module\|^Warp\|^   " "$OUT/$1.log" | tail -n ${2:-30}; }
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    none) ;;
    pace) timeout ${TP:-540} python bench/converge.py --device cuda --sizes ${SIZES:-100,10000,100000,1000000} \
            --pace spacing,thesis --json $OUT/converge_paces_cuda.json > $OUT/pace.log 2>&1; log pace ;;
    tests) timeout ${T1:-260} python -m pytest -q -rfE -p no:cacheprovider --continue-on-collection-errors \
             -k "${TK:-cuda and not real_deterministic}" ${TPATH:-tests} > $OUT/tests.log 2>&1; log tests 25 ;;
    determinism) timeout ${TD:-500} python -m pytest -q -rfE -p no:cacheprovider -k real_deterministic \
             tests/test_deterministic_records.py > $OUT/determinism.log 2>&1; log determinism 25 ;;  # recompiles
    view) timeout -s ABRT ${TV:-150} python bench/view_overhead.py --device cuda --no-browser --nodes 1000 --iterations 8000 \
            --large 100000 --large-iterations 400 --large-seconds ${LS:-10} --large-repeats ${LR:-2} --json $OUT/view_overhead_cuda.json \
            > $OUT/view.log 2>&1; log view ;;
    rigid) timeout -s ABRT ${TR:-400} python bench/rigidity_scaling.py --sizes ${RSIZES:-100000,1000000} --plant 3 \
             --machine "GPU host, $(nproc) CPU cores" --out $OUT/rigidity_scaling_gpuhost.json > $OUT/rigid.log 2>&1
           log rigid ;;
    solid) for voxel in ${VOXELS:-1.0:100,10000,100000 0.5:100000}; do  # grid step / radius : strut counts
             timeout ${TS:-150} python bench/solid.py --fcc ${voxel#*:} --methods sdf --device cuda --voxel ${voxel%%:*} \
               --json $OUT/solid_sdf_cuda_voxel${voxel%%:*}.json > $OUT/solid_${voxel%%:*}.log 2>&1; log solid_${voxel%%:*}
           done ;;
  esac
done
echo "=== end $(date +%T)"
