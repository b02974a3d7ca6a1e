# Sourced by bench/device_round11.sh and later on the device machine: unpack the carried parts into /tmp/site (once a
# machine) and start each script's log. The calls before copied .wgpu_a/p, .wgpu_b/p and .wgpu_d/p to ~/wcache/a, b and
# extra; this call carries .wgpu_c (the rest of the packages) and .wgpu_clang (Warp's CPU compiler).
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/a ~/wcache/b .wgpu_c/p | xz -d | tar x -C /tmp/site
  xz -d -c ~/wcache/extra | tar x -C /tmp/site
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so
fi
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg PYTHONFAULTHANDLER=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
log() { echo "--- $1: $OUT/$1.log (its last lines)"; grep -v "Warning\|^Module\|^Warp\|^   \|return load" "$OUT/$1.log" | tail -n ${2:-30}; }
