"""The engineered references of section 4, measured like the generated lattices.

For each kind (FCC, HCP, SCP) in the experiment's cube: the lattices with a whole number of
nodes along the cube's edge (``per_side`` 2, 3, ...; SCP 8, 27, 64, 125, 216) and the largest
lattice with at most N nodes for every node count N of the experiment (``target_nodes``; in
the 1000-cube FCC gives 45, 96, 200 and HCP 48, 100, 180 among others, the counts the thesis
names as its engineered samples), each distinct count once, up to the largest count of the
experiment. Each gets the same analysis as a generated state (structural test included).

Also the sphere-packing threshold of Appendix I.1: the SCP count ``p^3`` at the smallest ``p``
where an FCC of the same sphere diameter holds more spheres in the cube (216: 231 FCC spheres).
"""

from __future__ import annotations

from collections.abc import Sequence

from warp_lattice.analysis.references import reference_lattice
from warp_lattice.analysis.structure import default_gravity
from warp_lattice.analysis.summary import analyze_lattice
from warp_lattice.errors import ParamError
from warp_lattice.experiment.aggregate import analysis_row

KINDS = ("fcc", "hcp", "scp")
SIZES = ("counts", "whole")
"""Which reference lattices are built: "counts" (the default), the whole lattices and the largest of at most N nodes
for every node count N of the experiment; "whole", the whole lattices only (a whole number of nodes along the edge)."""


def reference_lattices(side: float, counts: Sequence[int], fcc_layering: str | None = None, sizes: str = "counts"
                       ) -> dict[str, dict[int, object]]:
    """``{kind: {nodes: Lattice}}`` of the references up to ``max(counts)`` nodes (see the module docstring);
    ``fcc_layering``: FCC's orientation in the cube (:data:`~warp_lattice.analysis.references.FCC_LAYERINGS`; default
    close-packed layers); ``sizes``: one of :data:`SIZES`."""
    if sizes not in SIZES:
        raise ParamError(f"reference sizes {sizes!r}: expected one of {', '.join(SIZES)}")
    top = max(counts)
    out: dict[str, dict[int, object]] = {}
    for kind in KINDS:
        layering = fcc_layering if kind == "fcc" else None
        found: dict[int, object] = {}
        for p in range(2, 64):
            lat = reference_lattice(kind, side, per_side=p, layering=layering)
            if lat.n_nodes > top:
                break
            found.setdefault(lat.n_nodes, lat)
        for n in sorted(set(counts)) if sizes == "counts" else ():
            try:
                lat = reference_lattice(kind, side, target_nodes=n, layering=layering)
            except ParamError:  # fewer nodes than the smallest lattice of this kind
                continue
            found.setdefault(lat.n_nodes, lat)
        out[kind] = dict(sorted(found.items()))
    return out


def reference_rows(side: float, counts: Sequence[int], device: str = "cpu", fcc_layering: str | None = None,
                   gravity_ratio: float | None = None, structure_iterations: int | None = None,
                   sizes: str = "counts") -> list[dict]:
    """One row per reference lattice: ``kind``, ``nodes`` and the columns of :func:`.aggregate.analysis_row`
    (``gravity_ratio``: the structural test's gravity step over the mean strut length, ``structure_iterations`` its
    iterations; default the test's; ``sizes``: which lattices, :data:`SIZES`)."""
    rows = []
    for kind, lattices in reference_lattices(side, counts, fcc_layering, sizes).items():
        for n, lat in lattices.items():
            extra = {} if gravity_ratio is None else {"gravity": default_gravity(lat, gravity_ratio)}
            if structure_iterations is not None:
                extra["iterations"] = int(structure_iterations)
            a = analyze_lattice(lat, device=device, truss=False, rigidity=False, samples=2000,
                                structure_kwargs=extra)
            rows.append({"kind": kind, "nodes": n, **analysis_row(a, n)})
    return rows


def packing_threshold(side: float = 1000.0, max_per_side: int = 12) -> dict | None:
    """Appendix I.1: the first ``p`` where FCC spheres of SCP's diameter outnumber SCP's ``p^3`` in the cube.

    Returns ``{"per_side", "scp_nodes", "fcc_nodes"}`` or None if not found up to ``max_per_side``.
    """
    for p in range(2, max_per_side + 1):
        # with fit "spheres" both have diameter side / p: p spheres touch along the x edge
        scp = reference_lattice("scp", side, per_side=p, fit="spheres", envelope=False).n_nodes
        fcc = reference_lattice("fcc", side, per_side=p, fit="spheres", envelope=False).n_nodes
        if fcc > scp:
            return {"per_side": p, "scp_nodes": scp, "fcc_nodes": fcc}
    return None
