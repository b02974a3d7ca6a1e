"""The host value type every reader, writer, analysis and reference speaks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warp_lattice.scene.envelope import Envelope


@dataclass(frozen=True)
class Lattice:
    """Nodes and struts, optionally with the envelope they fill.

    Attributes:
        positions: (N, 3) float64, scene units.
        edges: (E, 2) int32 node indices, i < j, each pair once.
        envelope: the volume the lattice fills, if known.
    """

    positions: np.ndarray
    edges: np.ndarray
    envelope: Envelope | None = None

    def __post_init__(self):
        object.__setattr__(self, "positions", np.asarray(self.positions, dtype=np.float64).reshape(-1, 3))
        object.__setattr__(self, "edges", np.asarray(self.edges, dtype=np.int32).reshape(-1, 2))

    def __getstate__(self):  # (pickled and copied without the lengths' cache: a copy measures its own)
        state = dict(self.__dict__)
        state.pop("_lengths", None)
        return state

    @property
    def n_nodes(self) -> int:
        return len(self.positions)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    def lengths(self) -> np.ndarray:
        """(E,) float64 strut lengths, read-only: computed at the first call (a state's lattice is measured by its
        fill, its analysis, its figures and its records: 0.65 s each time for 4.3e6 struts on a 2-core CPU)."""
        cached = self.__dict__.get("_lengths")
        if cached is None:
            p = self.positions
            cached = np.linalg.norm(p[self.edges[:, 0]] - p[self.edges[:, 1]], axis=1)
            cached.setflags(write=False)
            object.__setattr__(self, "_lengths", cached)
        return cached

    def valence(self) -> np.ndarray:
        """(N,) int64 struts per node."""
        return np.bincount(self.edges.ravel(), minlength=self.n_nodes)
