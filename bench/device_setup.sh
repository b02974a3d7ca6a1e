# Sourced by the bench/device_round*.sh scripts on the device machine: unpack the carried parts into /tmp/site
# (once a machine) and point Python at the tree and at them. PARTS: the folder holding .wgpu_c, .wgpu_t and
# .wgpu_clang; ~/wcache and ~/ecache hold the parts copied by the calls before.
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/* ${PARTS:-.}/.wgpu_c/p | xz -d | tar x -C /tmp/site
  [ -n "$(ls ~/ecache 2>/dev/null)" ] && cat ~/ecache/* | xz -d | tar x -C /tmp/site
  xz -d -c ${PARTS:-.}/.wgpu_t/p | tar x -C /tmp/site
  xz -d -c ${PARTS:-.}/.wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONPATH=$PWD:/tmp/site PYTHONUNBUFFERED=1 MPLBACKEND=Agg
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
