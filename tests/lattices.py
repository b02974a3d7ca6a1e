"""Small lattices with known mechanisms, shared by the mechanism and bracing tests."""

import itertools

import numpy as np

from warp_lattice.analysis.references import perturbed, reference_lattice, with_planted_mechanisms
from warp_lattice.lattice import Lattice


def grid(k: int = 3, spacing: float = 500.0) -> Lattice:
    """The k x k x k simple-cubic grid: 3 k^2 (k - 1) struts (54 and 21 mechanisms for k = 3)."""
    pos = np.array(list(itertools.product(range(k), repeat=3)), float)
    edges = [(i, j) for i, j in itertools.combinations(range(len(pos)), 2) if np.abs(pos[i] - pos[j]).sum() == 1]
    return Lattice(pos * spacing, edges)


def perturbed_fcc(per_side: int, seed: int = 1, jitter: float = 0.05, envelope: bool = False) -> Lattice:
    """An FCC reference with its nodes moved by ``jitter`` of the spacing (generic positions, rigid)."""
    return perturbed(reference_lattice("fcc", 1000.0, per_side=per_side, envelope=envelope), jitter, seed)


def with_hinged_flap(base: Lattice) -> tuple[Lattice, tuple[int, int]]:
    """``base`` plus two nodes joined to each other and to the two ends of one strut near the top (both valence 3):
    a flap that turns about that strut, one mechanism. Returns the lattice and the flap's two nodes."""
    p, e = base.positions, base.edges
    top = e[np.argmax(p[e[:, 0], 2] + p[e[:, 1], 2])]
    h1, h2 = p[top[0]], p[top[1]]
    mid, axis = 0.5 * (h1 + h2), (h2 - h1) / np.linalg.norm(h2 - h1)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.cross(side, axis)
    length = np.linalg.norm(h2 - h1)
    a = mid - 0.3 * length * axis + 0.7 * length * up + 0.1 * length * side
    b = mid + 0.3 * length * axis + 0.7 * length * up - 0.1 * length * side
    n = len(p)
    new = [(top[0], n), (top[1], n), (top[0], n + 1), (top[1], n + 1), (n, n + 1)]
    return Lattice(np.vstack([p, a, b]), np.vstack([e, np.sort(np.array(new), axis=1)])), (n, n + 1)


with_valence_two = with_planted_mechanisms
"""``base`` with ``count`` interior nodes, no two neighbours, stripped to 2 struts: one mechanism each."""
