#!/usr/bin/env bash
# Device call of the fill work: the whole suite's CUDA cases (the strut test, the contracting envelope, the
# refill, batched worlds), then the shape gallery on CUDA (bench/fill_gallery.py). Parts from
# ../shared/tools/gpu-warp-parts.sh with WARP_VERSION=1.20.1 and EXTRA="scipy pytest pluggy iniconfig packaging
# hypothesis attrs sortedcontainers networkx charset-normalizer rich markdown-it-py mdurl pygments" (4 parts), and
# .wgpu_clang/warp-clang.so.xz (xz of the CPU compiler, which the parts leave out). Calls, back to back:
#   carry .wgpu_a: rm -rf ~/wcache && mkdir -p ~/wcache && cp .wgpu_a/p ~/wcache/a
#   carry .wgpu_b: cp .wgpu_b/p ~/wcache/b        carry .wgpu_c: cp .wgpu_c/p ~/wcache/c
#   carry .wgpu_d + .wgpu_clang: bash bench/device_round9.sh [tests|gallery|all]
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/* .wgpu_d/p | xz -d | tar x -C /tmp/site
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 MPLBACKEND=Agg
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
case "${1:-all}" in
  tests|all)
    timeout ${T1:-330} python -m pytest -q -p no:cacheprovider -k "cuda" tests 2>&1 | tail -15 ;;
esac
case "${1:-all}" in
  gallery|all)
    timeout ${T2:-240} python bench/fill_gallery.py --device cuda --scenes all --out $OUT/fill_gallery_cuda.json \
      2>&1 | grep -v "Warning\|^Module\|^Warp\|^   " ;;
esac
