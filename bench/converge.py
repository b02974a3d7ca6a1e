"""Wall time of complete runs (to the end of the third compression) per size.

    python bench/converge.py --device cuda --sizes 1000,100000,1000000 --json converge.json
    python bench/converge.py --device cpu --sizes 240
    python bench/converge.py --device cuda --sizes 1000000 --batch   # one world of simulate_batch (graphs)
    python bench/converge.py --device cpu --sizes 100,1000,8000 --pace thesis,spacing   # both paces, one run
    python bench/converge.py --sizes 3000 --pace spacing --set controller.still_fraction=0.1   # any parameter

Each size runs at each pace of ``--pace`` (``controller.pace``; default the scene's), in the same process.

Each row: nodes, iterations, converged, the phase it ended in, wall time (the whole run, its rank check and bracing
included), the loop's seconds (``Result.wall_time_s``: the iterations and their fill checks), iterations per second,
and the after-compression springs and average valence. Kernels are compiled before the clock starts. At millions of
nodes the rank check on the host takes minutes: ``--rigidity off`` (``structure.rigidity_check = false``) leaves it
out, as ``warp-lattice run --brace skip`` does.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--scene", default="cube")
    ap.add_argument("--sizes", default="240")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-iterations", type=int, default=0, help="0: the scene's guard")
    ap.add_argument("--json", default="")
    ap.add_argument("--batch", action="store_true", help="run each size as one world of simulate_batch (the same "
                                                         "lattice; the iteration replayed from captured graphs)")
    ap.add_argument("--graph", choices=("auto", "on", "off"), default="auto",
                    help="simulate's stepping: from captured graphs or kernel by kernel (auto: simulate's choice)")
    ap.add_argument("--resident", choices=["on", "off"], default="on",
                    help="run the iterations in which nothing is due resident on the device (the same lattice)")
    ap.add_argument("--report-every", type=int, default=0, help="print the iteration, time and phase this often")
    ap.add_argument("--pace", default="", help="comma-separated controller.pace values to run each size at "
                                               "(thesis, spacing; default: the scene's)")
    ap.add_argument("--rigidity", choices=("on", "off"), default="on",
                    help="the final lattice's rank check and bracing (structure.rigidity_check; on: as a run does it, "
                         "minutes at 1e6 nodes on the host; the row gives the loop's seconds apart)")
    ap.add_argument("--preset", default=None, help="named parameter values below --set (thesis, fast), as warp-lattice "
                                                 "run --preset")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="any parameter of every run (repeatable), as warp-lattice run --set")
    args = ap.parse_args()
    import warp as wp

    from warp_lattice import load_scene, simulate
    from warp_lattice.engine.simulate_batch import simulate_batch
    from warp_lattice.scene.presets import merged, preset_values
    from warp_lattice.scene.toml_input import parse_assignments

    t_run = [0.0]
    resident = {} if args.resident == "on" else {"resident": False}  # (a tree without the option runs as before)

    def plain_progress(it, ctrl, stats):
        print(f"  iteration {it:>9,} {time.perf_counter() - t_run[0]:8.1f} s  phase {ctrl.phase.value:<9} "
              f"compressions {ctrl.compressions}", flush=True)

    def batch_progress(it, running):
        print(f"  iteration {it:>9,} {time.perf_counter() - t_run[0]:8.1f} s  worlds running {running}", flush=True)

    def run(scene, every=0):
        t_run[0] = time.perf_counter()
        if args.batch:
            return simulate_batch([scene], args.device, progress=batch_progress if every else None,
                                  progress_every=every or 1000, **resident)[0]
        return simulate(scene, args.device, progress=plain_progress if every else None, progress_every=every or 200,
                        graph={"auto": None, "on": True, "off": False}[args.graph], **resident)

    run(load_scene(args.scene).replace(simulation={"nodes": 8, "max_iterations": 3}))
    name = wp.get_device(args.device).name
    rows = []
    print(f"{'scene':<8} {'device':<22} {'pace':<8} {'N':>9} {'iterations':>10} {'conv':>5} {'phase':<9} "
          f"{'wall s':>8} {'loop s':>8} {'it/s':>8} {'springs':>9} {'avg val':>7} {'dev %':>6}")
    paces = [p for p in args.pace.split(",") if p] or [None]
    for n, pace in ((int(float(s)), pace) for s in args.sizes.split(",") for pace in paces):
        sim = {"nodes": n, "seed": args.seed}
        if args.max_iterations:
            sim["max_iterations"] = args.max_iterations
        scene = load_scene(args.scene)
        if args.set or args.preset:
            scene = scene.replace(**merged(preset_values(args.preset), parse_assignments(args.set)))
        scene = scene.replace(simulation=sim, output={"every": 10**9})
        if pace is not None:
            scene = scene.replace(controller={"pace": pace})
        if args.rigidity == "off":
            scene = scene.replace(structure={"rigidity_check": False})
        pace = scene.params.controller.pace
        t = time.perf_counter()
        r = run(scene, args.report_every)
        wall = time.perf_counter() - t
        after = r.states.get("after_compression")
        m = after.measurements() if after else {}
        row = {"scene": args.scene, "device": args.device, "device_name": name, "pace": pace, "nodes": n,
               "seed": args.seed, "mean_abs_deviation_pct": m.get("mean_abs_deviation_pct"),
               "fill": r.fill.get("final"), "fill_after": r.fill.get("after_compression"),
               "kept": (r.kept or {}).get("state"), "unfilled": list(r.unfilled),
               "iterations": r.iterations, "converged": r.converged, "phase": r.phase, "wall_s": wall,
               "loop_s": r.wall_time_s, "rigidity": args.rigidity,
               "iterations_per_s": r.iterations / wall, "path": "simulate_batch" if args.batch else "simulate",
               "resident": args.resident, "resident_iterations": getattr(r, "resident_iterations", 0),
               "resident_stops": getattr(r, "resident_stops", {}), "list_builds": getattr(r, "list_builds", None),
               "stepping": r.stepping, "springs": m.get("springs"),
               "average_valence": m.get("average_valence"), "l0_step": r.scale.l0_step, "rules": r.counters,
               "set": list(args.set)}
        rows.append(row)
        print(f"{args.scene:<8} {name:<22} {pace:<8} {n:>9} {r.iterations:>10} {str(r.converged):>5} {r.phase:<9} "
              f"{wall:8.1f} {r.wall_time_s:8.1f} {row['iterations_per_s']:8.0f} {m.get('springs', 0):>9} "
              f"{m.get('average_valence', 0):7.3f} {m.get('mean_abs_deviation_pct', 0):6.2f}", flush=True)
        if row["kept"]:
            print(f"  the lattice after the compressions fails {', '.join((r.kept or {}).get('why', []))}: the run "
                  f"ends with the lattice {row['kept']} (the row's springs, valence and deviation are the after "
                  "state's)", flush=True)
        if row["resident_stops"]:
            print(f"  {row['list_builds']:,} list builds; the host took over after resident runs for: "
                  + ", ".join(f"{k} {v:,}" for k, v in row["resident_stops"].items()), flush=True)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
