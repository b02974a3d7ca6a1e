"""Pinned reference runs: digests of a few short runs over the gallery, to hold the engine to the lattices it made.

    python bench/reference_runs.py --device cpu --json tests/reference_runs_cpu.json
    python bench/reference_runs.py --device cpu --check tests/reference_runs_cpu.json   # exit 1 on a difference

Each run is a scene at a node count and seed with an iteration limit (some run to the end, some stop part-way,
in the phase the limit lands in); its row holds the iterations, whether it converged, the springs and a SHA-256
of the final positions (float64, node order) and springs, and of the controller's counters (a counter newer than
the pinned files, :data:`PINNED_COUNTERS`, enters the digest only where it fired: a rule added later that does not
fire in a pinned run leaves its digest as it was).
``tests/test_reference_runs.py`` runs them again and compares; a change of the engine that is meant to change
lattices writes the file anew and says so in its commit. A file that cannot be written anew (the CUDA one needs
its card) keeps holding the engine to its lattices under the parameters that give the older behaviour: its
``"set"`` (section -> key -> value, as ``--set``) applies to every run it checks (:data:`OLDER`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time

RUNS = (
    # scene, nodes, seed, iteration limit (0: the scene's own), graph (None: the default)
    ("cube", 40, 3, 0, None),
    ("cube", 40, 3, 0, False),
    ("arch", 80, 2, 5000, None),
    ("arch", 60, 1, 0, False),
    ("cavity", 70, 1, 5000, None),
    ("torus", 60, 4, 4000, False),
    ("dumbbell", 50, 5, 6000, None),
    ("tetrahedron", 30, 2, 0, None),
)


OLDER = {"simulation": {"strut_fade": 1.0}}
"""The older behaviour of the changes since the CUDA file was pinned (``resume_checks.OLDER_BEHAVIOUR``'s values)."""


PINNED_COUNTERS = ("breaker", "lower", "raise", "expand", "expand_capped", "refill", "fill_checks", "wait",
                   "equilibrium", "jam_kicks", "lower_futile", "jam_let_be")
"""The controller's counters when the pinned files were written: each is digested, fired or not."""


def counters_digest(counters: dict[str, int]) -> str:
    """SHA-256 of the counters (sorted JSON) that are pinned or fired."""
    kept = {k: v for k, v in counters.items() if k in PINNED_COUNTERS or v}
    return hashlib.sha256(json.dumps(kept, sort_keys=True).encode()).hexdigest()[:24]


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(a.tobytes())
    return h.hexdigest()[:24]


def run_one(scene_name: str, nodes: int, seed: int, limit: int, graph, device: str,
            overrides: dict | None = None) -> dict:
    """One pinned run; ``overrides``: section -> key -> value for its parameters (a pinned file's ``"set"``)."""
    import numpy as np

    from warp_lattice.engine.simulate import simulate
    from warp_lattice.scene.registry import load_scene

    sections = {k: dict(v) for k, v in (overrides or {}).items()}
    sim = {**sections.pop("simulation", {}), "nodes": nodes, "seed": seed}
    if limit:
        sim["max_iterations"] = limit
    scene = load_scene(scene_name).replace(simulation=sim, output={"every": 10_000_000}, **sections)
    t0 = time.perf_counter()
    r = simulate(scene, device, graph=graph, handle_signals=False)
    lat = r.final.lattice
    return {"scene": scene_name, "nodes": nodes, "seed": seed, "limit": limit, "graph": graph,
            "iterations": r.iterations, "converged": r.converged, "phase": r.phase, "springs": int(lat.n_edges),
            "lattice": digest(np.ascontiguousarray(lat.positions, dtype=np.float64),
                              np.ascontiguousarray(lat.edges, dtype=np.int32)),
            "counters": counters_digest(r.counters), "wall_s": time.perf_counter() - t0}


KEYS = ("iterations", "converged", "phase", "springs", "lattice", "counters")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default="", help="write the rows here")
    ap.add_argument("--check", default="", help="compare with the rows of this file (exit 1 on a difference), "
                    "under its \"set\"")
    args = ap.parse_args(argv)
    from warp_lattice.devices import resolve_device

    device = str(resolve_device(args.device))
    want, overrides = {}, None
    if args.check:
        with open(args.check) as f:
            pinned = json.load(f)
        want = {(r["scene"], r["nodes"], r["seed"], r["limit"], r["graph"]): r for r in pinned["runs"]}
        overrides = pinned.get("set", overrides)
    rows, differ = [], 0
    print(f"{'scene':12} {'nodes':>5} {'seed':>4} {'limit':>6} {'graph':>5} {'iterations':>10} {'conv':>5} "
          f"{'springs':>7} {'lattice':24} {'s':>6}  check")
    for spec in RUNS:
        row = run_one(*spec, device, overrides)
        rows.append(row)
        ref = want.get(spec[:5])
        check = "" if not args.check else ("same" if ref and all(ref[k] == row[k] for k in KEYS) else "DIFFERS")
        differ += check == "DIFFERS"
        print(f"{row['scene']:12} {row['nodes']:>5} {row['seed']:>4} {row['limit']:>6} {str(row['graph']):>5} "
              f"{row['iterations']:>10,} {str(row['converged']):>5} {row['springs']:>7} {row['lattice']:24} "
              f"{row['wall_s']:6.1f}  {check}", flush=True)
        if args.json:  # after every row: a run cut short by a time limit still leaves the rows it made
            _write(args.json, device, rows, overrides, partial=len(rows) < len(RUNS))
    return 1 if differ else 0


def _write(path: str, device: str, rows: list[dict], overrides, partial: bool) -> None:
    """The pin file (``"partial": true`` while rows are missing: not one to pin a device with)."""
    import warp as wp

    out = {"device": device, "device_name": wp.get_device(device).name, "runs": rows}
    if partial:
        out["partial"] = True
    if overrides:
        out["set"] = overrides
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
