"""Soak test (not in CI): every built-in scene for a long run, with the runtime invariants checked often.

    python bench/soak.py --device cpu --iterations 100000
    python bench/soak.py --device cuda --iterations 100000 --json bench/results/soak_cuda.json

Each scene runs at its default N with ``compression.count`` raised so the pad keeps cycling
until exactly ``--iterations`` iterations (the usual run ends after three compressions, about
40,000 iterations). Positions and velocities are checked for NaN/Inf every ``--check-every``
iterations, every node's side of the envelope and the pad as often (``--inside-every``), and each
snapshot's springs against the iteration's count (a truncated spring buffer would show there).
A failed invariant stops that scene's run (as in production); the table then shows it.

Columns: iterations done, the phase and compressions reached, checks done, NaN (nodes with a
non-finite position or velocity), escaped (nodes outside by more than the tolerance, 1e-5 max(L, diagonal)),
the largest distance outside among those, overflows (snapshots whose springs were truncated),
spring-buffer regrowths (normal: the buffer grows instead of truncating), wall time, iterations
per second. All of NaN, escaped and overflows must be 0.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from warp_lattice.engine.simulate import Checks, simulate  # noqa: E402
from warp_lattice.errors import InvariantError  # noqa: E402
from warp_lattice.scene.registry import builtin_scenes, load_scene  # noqa: E402

COLUMNS = ("scene", "nodes", "iterations", "phase", "compressions", "checks", "nan", "escaped", "max_outside",
           "overflows", "regrowths", "wall_s", "it_per_s")


def soak_one(name: str, device: str, iterations: int, checks: Checks, nodes: int | None, capacity: float | None):
    scene = load_scene(name)
    sim = {"max_iterations": iterations}
    if nodes:
        sim["nodes"] = nodes
    if capacity:
        sim["edge_capacity_per_node"] = capacity
    scene = scene.replace(simulation=sim, compression={"count": 10**6}, output={"every": 1000})
    t0 = time.perf_counter()
    fault = None
    try:
        result = simulate(scene, device, checks=checks)
    except InvariantError as exc:
        result, fault = exc.result, exc.fault
    wall = time.perf_counter() - t0
    inv = result.invariants
    return {
        "scene": name, "nodes": result.nodes, "iterations": result.iterations, "phase": result.phase,
        "compressions": result.compressions, "checks": inv["checks"], "inside_checks": inv["inside_checks"],
        "nan": inv["non_finite"], "escaped": inv["escaped"], "max_outside": inv["max_outside"],
        "overflows": inv["truncated_snapshots"], "regrowths": result.spring_buffer_regrowths,
        "wall_s": round(wall, 1), "it_per_s": round(result.iterations / max(wall, 1e-9)),
        "tolerance": inv["tolerance"], "fault": fault["message"] if fault else None,
    }


def table(rows: list[dict]) -> str:
    cells = [[str(r[c]) if not isinstance(r[c], float) or c != "max_outside" else f"{r[c]:.3g}" for c in COLUMNS]
             for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(COLUMNS)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(COLUMNS, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    ap.add_argument("--iterations", type=int, default=100_000)
    ap.add_argument("--scenes", nargs="*", default=None, help="default: every built-in scene")
    ap.add_argument("--nodes", type=int, help="override every scene's N")
    ap.add_argument("--check-every", type=int, default=100)
    ap.add_argument("--inside-every", type=int, default=100)
    ap.add_argument("--edge-capacity", type=float, help="initial spring-buffer capacity per node (e.g. 0.1: regrow)")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    checks = Checks(every=args.check_every, inside_every=args.inside_every)
    rows = []
    for name in args.scenes or list(builtin_scenes()):
        row = soak_one(name, args.device, args.iterations, checks, args.nodes, args.edge_capacity)
        rows.append(row)
        print(f"{name}: {row['iterations']} iterations in {row['wall_s']} s"
              + (f"; FAULT: {row['fault']}" if row["fault"] else ""), file=sys.stderr, flush=True)
    print(f"soak: device {args.device}, {args.iterations} iterations a scene, NaN check every {args.check_every}, "
          f"inside check every {args.inside_every} (tolerance 1e-5 max(L, diagonal))")
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps({"device": args.device, "iterations": args.iterations, "rows": rows},
                                        indent=1) + "\n")
    bad = sum(r["nan"] + r["escaped"] + r["overflows"] for r in rows)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
