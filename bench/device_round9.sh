#!/usr/bin/env bash
# Device call of the fill work: the whole suite's CUDA cases (the strut test, the contracting envelope, the
# refill, batched worlds), then the shape gallery on CUDA (bench/fill_gallery.py). Parts from
# ../shared/tools/gpu-warp-parts.sh with WITH_USD=0 WARP_VERSION=1.20.1 and EXTRA="scipy pytest pluggy iniconfig
# packaging hypothesis attrs sortedcontainers networkx charset-normalizer rich markdown-it-py mdurl pygments"
# (3 parts; without usd-core the modules that import pxr are skipped), and .wgpu_clang/warp-clang.so.xz (xz of
# the CPU compiler, which the parts leave out). Calls, back to back:
#   carry .wgpu_a: rm -rf ~/wcache && mkdir -p ~/wcache && cp .wgpu_a/p ~/wcache/a
#   carry .wgpu_b: cp .wgpu_b/p ~/wcache/b
#   carry .wgpu_c + .wgpu_clang: bash bench/device_round9.sh [tests|gallery|all]
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/* .wgpu_c/p | xz -d | tar x -C /tmp/site
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 MPLBACKEND=Agg
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
case "${1:-all}" in
  tests|all)
    timeout ${T1:-330} python -m pytest -q -p no:cacheprovider --continue-on-collection-errors -k "cuda" tests \
      2>&1 | grep -v "^Module\|^Warp\|^   " | tail -25 ;;
esac
case "${1:-all}" in
  gallery|all)
    timeout ${T2:-240} python bench/fill_gallery.py --device cuda --scenes all --nodes ${NODES:-0,300} \
      --out $OUT/fill_gallery_cuda.json --figure $OUT/gallery_cuda.png \
      2>&1 | grep -v "Warning\|^Module\|^Warp\|^   " ;;
esac
