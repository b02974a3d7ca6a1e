"""Where a run's iterations go: every iteration's phase, rule and moving nodes, per phase (the host drives the loop).

    python bench/wait_trace.py --nodes 1000 --preset fast --json wait_trace_1000.json

One run of ``--scene`` (default the cube), host-driven (``resident=False``: the same lattice as resident, and the
controller's rows readable after every iteration). Rows per phase: iterations, each rule's firings, and the median
count of nodes moving at v_eps or faster in its waits against the still allowance. Then, for the holds and relaxes
(and the growth), the median moving count in the waits by how long ago the last band firing (breaker, lower, raise,
refill) was: how long the lattice takes to settle after an l0 step. The JSON holds the same tables and the jam kicks'
iterations.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PHASES = ("grow", "pad_down", "pad_hold", "pad_up", "relax", "done")
BAND = (0, 1, 2, 7)  # breaker, lower, raise, refill: the rules that step l0
SINCE = ((1, 5), (5, 20), (20, 50), (50, 100), (100, 200), (200, 500), (500, None))


def trace(scene_name: str, nodes: int, seed: int, sets: list[str], preset: str | None = None,
          device: str = "cpu") -> tuple[np.ndarray, object, int]:
    """(rows (iterations, 5): phase, rule, moving, events, iteration; the result; the still allowance)."""
    import warp as wp

    wp.config.quiet = True
    from warp_lattice.kernels import control as kc
    from warp_lattice.kernels import rows as kr

    from warp_lattice.engine import worlds
    from warp_lattice.engine.simulate import simulate
    from warp_lattice.scene.presets import merged, preset_values
    from warp_lattice.scene.registry import load_scene
    from warp_lattice.scene.toml_input import parse_assignments

    sections = {k: dict(v) for k, v in merged(preset_values(preset), parse_assignments(sets)).items()}
    sections.setdefault("simulation", {}).update({"nodes": nodes, "seed": seed})
    scene = load_scene(scene_name).replace(**sections)
    out = []
    step = worlds.Worlds.step

    def recorded(self, it):
        step(self, it)
        si, st = self.control.si.numpy()[0], self.stepper.stats.numpy()[0]
        out.append((si[kc.SI_PHASE], si[kc.SI_RULE], st[kr.WS_MOVING], si[kc.SI_EVENTS], it))

    worlds.Worlds.step = recorded
    try:
        result = simulate(scene, device, resident=False, handle_signals=False)
    finally:
        worlds.Worlds.step = step
    allowance = int(scene.params.controller.still_fraction * nodes)
    return np.array(out, dtype=np.int64), result, allowance


def phase_rows(a: np.ndarray, rules: list[str]) -> list[dict]:
    rows, start = [], 0
    for k in range(1, len(a) + 1):
        if k == len(a) or a[k, 0] != a[start, 0]:
            s = a[start:k]
            waits = s[s[:, 1] == rules.index("wait")]
            rows.append({"phase": PHASES[int(s[0, 0])], "first": int(s[0, 4]), "iterations": len(s),
                         "rules": {rules[r]: int((s[:, 1] == r).sum()) for r in range(len(rules))
                                   if (s[:, 1] == r).any()},
                         "wait_moving_median": int(np.median(waits[:, 2])) if len(waits) else None})
            start = k
    return rows


def settling(a: np.ndarray, rules: list[str]) -> dict:
    out = {}
    for code, name in ((2, "pad_hold"), (4, "relax"), (0, "grow")):
        last, pairs = -(10**9), []
        for i in np.where(a[:, 0] == code)[0]:
            if a[i, 1] in BAND:
                last = i
            elif a[i, 1] == rules.index("wait"):
                pairs.append((i - last, a[i, 2]))
        p = np.array(pairs).reshape(-1, 2)
        out[name] = [{"since": f"{lo}-{hi or ''}", "waits": int(len(q)), "moving_median": int(np.median(q[:, 1]))}
                     for lo, hi in SINCE if len(q := p[(p[:, 0] >= lo) & ((p[:, 0] < hi) if hi else True)])]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cube")
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--preset", default=None, help="named parameter values below --set (thesis, fast), as warp-lattice "
                    "run's")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from warp_lattice.engine.control import RULES

    rules = list(RULES)
    a, result, allowance = trace(args.scene, args.nodes, args.seed, args.set, args.preset, args.device)
    table = phase_rows(a, rules)
    print(f"{args.scene}, {args.nodes} nodes, seed {args.seed}, {' '.join(args.set) or 'defaults'}, "
          f"preset {args.preset}, {args.device}: "
          f"{result.iterations} iterations, converged {result.converged}, still allowance {allowance}")
    print(f"{'phase':9s} {'first':>6s} {'iters':>6s}  waits' median moving  rules")
    for r in table:
        print(f"{r['phase']:9s} {r['first']:6d} {r['iterations']:6d}  {str(r['wait_moving_median']):>20s}  "
              f"{r['rules']}")
    settle = settling(a, rules)
    for name, rows in settle.items():
        print(f"{name}: median moving in the waits, by iterations since the last l0 step: " +
              ", ".join(f"{r['since']}: {r['moving_median']} ({r['waits']})" for r in rows))
    kicks = [int(a[i, 4]) for i in np.where(a[:, 3] & 8)[0]]
    print(f"jam kicks at {kicks}")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "scene": args.scene, "nodes": args.nodes, "seed": args.seed, "set": args.set, "preset": args.preset,
            "device": args.device,
            "iterations": result.iterations, "converged": result.converged, "still_allowance": allowance,
            "phases": table, "settling": settle, "jam_kicks": kicks}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
