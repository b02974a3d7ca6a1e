"""Time what the host does when a run stops for a state, a sample, the fill probe or its end, per size.

    python bench/host_views.py --device cuda --sizes 100000,1000000 --json host_views.json

Nodes start uniform in the envelope and are settled for ``--settle`` iterations at l0 = 1.1 L / N^(1/3) (as in
bench/step.py: about the valence of a settled lattice), then each of the host's views is timed (the median of
``--repeat``): the positions and the springs copied back in node order, a whole snapshot (both, and the
lattice), the fill measures (the first call draws the sample points: timed apart), the controller's fill probe
(the measures without the mesh), and the invariant checks; and a log row (a sample no recorder reads) both ways:
its snapshot and measurements on the host (``row_host``), and summed on the device with the lattice kept there
(``row_device``, what a run does since the sums moved there). These are what a run of N nodes pays at each of its
states, samples and probes, beside its iterations.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace

VIEWS = ("positions", "springs_now", "snapshot", "row_host", "row_device", "fill_first", "fill", "fill_now",
         "probe_host", "probe", "checks")


def bench_one(scene_name: str, n: int, device: str, settle: int, repeat: int) -> dict:
    import warp as wp

    from warp_lattice.engine.worlds import Worlds, checked
    from warp_lattice.scene.registry import load_scene

    scene = load_scene(scene_name).replace(simulation={"nodes": n, "seed": 1})
    dev, (env,) = checked([scene], device)
    w = Worlds([scene], dev, [env])
    st = w.stepper
    l0 = 1.1 * w.results[0].scale.spacing
    top = float(env.bounds[1, 2])
    mv = 0.0
    for _ in range(settle):
        mv = 2.0 * st.step_one(l0, top, mv).springs / n
    wp.synchronize_device(dev)
    w.iterations[0] = settle

    def timed(fn):
        t = time.perf_counter()
        out = fn()
        wp.synchronize_device(dev)
        return time.perf_counter() - t, out

    lattice = w.snapshots([0])[0].lattice
    row = {"scene": scene_name, "device": device, "device_name": dev.name, "nodes": n, "springs": lattice.n_edges}
    row["fill_first_s"] = timed(lambda: w.fill(0, replace(lattice)))[0]  # (a fresh lattice each time, as a state's:
    runs = {"positions": lambda: st.positions(), "springs_now": lambda: st.springs_now(),  # none of it cached)
            "snapshot": lambda: w.snapshots([0]),
            "row_host": lambda: w.snapshots([0])[0].measurements(),  # a log row read on the host
            "row_device": lambda: w.light_snapshots([0])[0].measurements(),  # and summed on the device
            "fill": lambda: w.fill(0, replace(lattice)),  # a state's measures with a k-d tree
            "fill_now": lambda: w.fill(0, replace(lattice), now=True),  # and with the device's distances
            "probe_host": lambda: w.meter(0).fills(st.positions()[0], st.springs_now([0])[0]),  # the k-d tree's
            "probe": lambda: w.fills([0]),  # and the device's
            "checks": lambda: w.checker.check_worlds([0], [0], w.pad)}
    for name, fn in runs.items():
        row[f"{name}_s"] = statistics.median(timed(fn)[0] for _ in range(repeat))
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="100000")
    ap.add_argument("--scenes", default="cube")
    ap.add_argument("--settle", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from warp_lattice.devices import resolve_device

    resolve_device(args.device)
    rows = []
    print(f"{'scene':<8} {'device':<22} {'N':>10} {'springs':>10} " + " ".join(f"{v:>11}" for v in VIEWS)
          + "   (seconds)")
    for scene in args.scenes.split(","):
        for n in (int(float(x)) for x in args.sizes.split(",")):
            r = bench_one(scene, n, args.device, args.settle, args.repeat)
            rows.append(r)
            print(f"{scene:<8} {r['device_name']:<22} {n:>10} {r['springs']:>10} "
                  + " ".join(f"{r[v + '_s']:11.3f}" for v in VIEWS), flush=True)
            if args.json:
                with open(args.json, "w") as fh:
                    json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
