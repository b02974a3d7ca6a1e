"""Bytes a USD time sample costs, per node and per strut, against warp_lattice.record.usd_size's model.

    python bench/usd_size.py --sizes 1000,10000,100000 --struts-per-node 2,4.5 [--json out.json]

Each row writes 1 and 4 samples of a random lattice (N nodes, s N struts) with the recorder's own LatticeStage
and takes the difference over 3: what one more sample adds to the file.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from warp_lattice.lattice import Lattice
from warp_lattice.record.usd import LatticeStage
from warp_lattice.record.usd_size import sample_bytes


def random_lattice(n: int, per_node: float, rng) -> Lattice:
    x = rng.uniform(-500.0, 500.0, (n, 3))
    e = rng.integers(0, n, (int(3 * per_node * n) + 8, 2))
    e = np.unique(np.sort(e[e[:, 0] != e[:, 1]], axis=1), axis=0)[: int(per_node * n)]
    return Lattice(x, e.astype(np.int32))


def measure(n: int, per_node: float, suffix: str, folder: Path, rng) -> dict:
    sizes, struts = [], 0
    for samples in (1, 4):
        path = folder / f"s{n}_{samples}{suffix}"
        stage = LatticeStage(path, 0.001, 1000.0 / n ** (1.0 / 3.0))
        nodes, curves = stage.define_lattice("/Lattice", n)
        for t in range(samples):
            lattice = random_lattice(n, per_node, rng)
            stage.write_lattice(nodes, curves, lattice, float(t))
        stage.save()
        sizes.append(path.stat().st_size)
        struts = lattice.n_edges
        path.unlink()
    per = (sizes[1] - sizes[0]) / 3
    return {"nodes": n, "struts": struts, "suffix": suffix, "bytes_per_sample": per, "bytes_per_node": per / n,
            "model": sample_bytes(n, struts, suffix)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--struts-per-node", default="2,3.85,4.5")
    ap.add_argument("--suffixes", default=".usdc,.usda")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    print(f"{'nodes':>9} {'struts':>9} {'suffix':>6} {'B/sample':>12} {'B/node':>8} {'model':>12} {'model/real':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in map(int, args.sizes.split(",")):
            for s in map(float, args.struts_per_node.split(",")):
                for suffix in args.suffixes.split(","):
                    r = measure(n, s, suffix, Path(tmp), rng)
                    rows.append(r)
                    ratio = r["model"] / r["bytes_per_sample"]
                    print(f"{n:>9,} {r['struts']:>9,} {suffix:>6} {r['bytes_per_sample']:>12,.0f} "
                          f"{r['bytes_per_node']:>8.1f} {r['model']:>12,.0f} {ratio:>10.3f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
