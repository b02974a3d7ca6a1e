"""How long each kernel module takes to compile cold, on one device, under the module options as they are.

    python bench/compile_times.py --device cuda --json compile_times.json

Every module of ``kernels/`` is loaded (``wp.load_module``) into a kernel cache of its own (a fresh temporary
directory, removed at the end, so nothing is read from an earlier run) and timed. ``--backward on|off`` builds the
adjoint code or not (the project takes no gradients), and ``--max-unroll`` sets Warp's unroll bound for every module
(kernels/struts.py sets 1 of its own): Warp's defaults are ``--backward on --max-unroll 16``. A comparison of options
is two runs of this script, each in a process of its own. The device is initialised before the first module is
timed. Rows: the module, its kernels, seconds.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--backward", choices=("as-is", "on", "off"), default="as-is",
                    help="the adjoint code: as each module sets it, built, or not built")
    ap.add_argument("--max-unroll", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cache = tempfile.mkdtemp(prefix="wl_compile_")
    try:
        return _timed(args, cache)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def _timed(args, cache: str) -> int:
    import warp as wp

    wp.config.kernel_cache_dir = cache
    wp.config.quiet = True
    if args.max_unroll is not None:
        wp.config.max_unroll = args.max_unroll
    wp.init()
    wp.get_device(args.device)  # (its context made before the first module is timed)
    import kernels

    rows = []
    for info in sorted(pkgutil.iter_modules(kernels.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"kernels.{info.name}")
        wm = wp.get_module(mod.__name__)
        if args.backward != "as-is":
            wm.options["enable_backward"] = args.backward == "on"
        if args.max_unroll is not None:
            wm.options["max_unroll"] = args.max_unroll
        t = time.perf_counter()
        wp.load_module(mod, device=args.device)
        rows.append({"module": info.name, "kernels": len(wm.kernels), "backward": bool(wm.options["enable_backward"]),
                     "max_unroll": wm.options.get("max_unroll"), "seconds": time.perf_counter() - t})
    name = wp.get_device(args.device).name
    print(f"{'module':14s} {'kernels':>7s} {'seconds':>8s}   ({name}; backward {args.backward})")
    for r in rows:
        print(f"{r['module']:14s} {r['kernels']:7d} {r['seconds']:8.2f}")
    print(f"{'all':14s} {sum(r['kernels'] for r in rows):7d} {sum(r['seconds'] for r in rows):8.2f}")
    if args.json:
        out = {"device": name, "backward": args.backward, "max_unroll": args.max_unroll, "rows": rows}
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
