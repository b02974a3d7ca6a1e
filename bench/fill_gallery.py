"""Fill of the shape gallery: every scene run to its end, the fill measures of its before- and after-compression
states in a table and a JSON file.

    python bench/fill_gallery.py --scenes all --nodes 0 --seeds 1 --out bench/results/fill_gallery.json
    python bench/fill_gallery.py --scenes sphere,cube --nodes 100,240 --seeds 1,2 --set controller.relax_l0_cap=1.3

``--nodes 0`` takes each scene's own N; ``--set section.key=value`` overrides a parameter of every run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="all")
    ap.add_argument("--nodes", default="0")
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--out", default="")
    ap.add_argument("--figure", default="", help="a PNG grid of the after-compression lattices")
    args = ap.parse_args()

    from warp_lattice.analysis.fill import fill_measurements
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.errors import LatticeError
    from warp_lattice.scene.registry import builtin_scenes, load_scene

    names = sorted(builtin_scenes()) if args.scenes == "all" else args.scenes.split(",")
    overrides: dict[str, dict] = {}
    for item in args.set:
        key, value = item.split("=", 1)
        section, field = key.split(".", 1)
        overrides.setdefault(section, {})[field] = _value(value)
    rows, drawn = [], []
    head = (f"{'scene':<12} {'N':>5} {'seed':>4} {'iters':>7} {'conv':>5} {'state':<7} {'cover':>6} {'void':>5} "
            f"{'top':>6} {'n_out':>5} {'s_out':>5} {'exit':>6} {'surf':>5} {'wall':>6}")
    print(head, flush=True)
    for name in names:
        for n in [int(k) for k in args.nodes.split(",")]:
            for seed in [int(k) for k in args.seeds.split(",")]:
                scene = load_scene(name)
                sim = {"seed": seed, **({"nodes": n} if n else {})}
                scene = scene.replace(simulation={**sim, **overrides.get("simulation", {})},
                                      **{k: v for k, v in overrides.items() if k != "simulation"})
                t0 = time.perf_counter()
                try:
                    result = simulate(scene, args.device, handle_signals=False)
                    error = ""
                except LatticeError as exc:
                    result, error = getattr(exc, "result", None), str(exc)
                wall = time.perf_counter() - t0
                row = {"scene": name, "nodes": scene.params.simulation.nodes, "seed": seed, "wall_s": wall,
                       "error": error}
                if result is not None:
                    row.update(iterations=result.iterations, converged=result.converged,
                               counters=result.counters, unfilled=result.unfilled,
                               compression=result.press.mode if result.press else None)
                    for state in ("before_compression", "after_compression"):
                        snap = result.states.get(state)
                        if snap is None:
                            continue
                        f = fill_measurements(snap.lattice, scene.envelope, device=args.device)
                        row[state] = f
                        if state == "after_compression":
                            drawn.append((f"{name}, {row['nodes']} nodes: coverage {f['coverage']:.2f}, "
                                          f"void {f['void']:.2f} s", snap.lattice))
                        print(f"{name:<12} {row['nodes']:>5} {seed:>4} {result.iterations:>7} "
                              f"{str(result.converged):>5} {state[:6]:<7} {f['coverage']:>6.3f} {f['void']:>5.2f} "
                              f"{f['top_gap']:>6.2f} {f['nodes_outside']:>5} {f['struts_outside']:>5} "
                              f"{f['strut_exit']:>6.3f} {f['on_surface']:>5.2f} {wall:>6.1f}", flush=True)
                if error:
                    print(f"{name:<12} {row['nodes']:>5} {seed:>4} error: {error[:150]}", flush=True)
                rows.append(row)
                if args.out:  # after every run: a run cut short keeps the rows before it
                    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
                    Path(args.out).write_text(json.dumps({"device": args.device, "set": args.set, "rows": rows},
                                                         indent=1))
    if args.figure and drawn:
        from warp_lattice.figures import gallery_grid

        gallery_grid(drawn, Path(args.figure), title="after three compressions (struts: length deviation, green "
                                                     "near the mean)")


if __name__ == "__main__":
    main()
