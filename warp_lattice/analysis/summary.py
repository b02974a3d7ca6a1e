"""All measurements of one lattice in one JSON-ready dict, and a terminal table of it."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from warp_lattice.analysis.considerations import considerations
from warp_lattice.analysis.fill import fill_measurements
from warp_lattice.analysis.geometry import geometry_measurements
from warp_lattice.analysis.rigidity import rigidity_analysis
from warp_lattice.analysis.topology import topology_measurements
from warp_lattice.lattice import Lattice


def jsonable(obj):
    """``obj`` with numpy arrays and scalars turned into lists and Python numbers, NaN/inf into None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _optional(module: str, function: str):
    """``(callable, None)`` from ``warp_lattice.analysis.<module>``, or ``(None, reason)`` if absent."""
    import importlib

    name = f"{__package__}.{module}"
    try:
        mod = importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name != name:
            raise
        return None, f"{name} is not available"
    fn = getattr(mod, function, None)
    return (fn, None) if fn is not None else (None, f"{name} has no {function}")


def _without_arrays(result: Mapping) -> dict:
    """``result`` less per-strut arrays (``axial_forces``), which do not belong in the summary."""
    return {k: (_without_arrays(v) if isinstance(v, Mapping) else v) for k, v in result.items()
            if not (isinstance(v, np.ndarray) and v.ndim >= 1)}


def analyze_lattice(
    lattice: Lattice,
    *,
    l0: float | None = None,
    device: str = "cpu",
    structure: bool = True,
    truss: bool = True,
    rigidity: bool = True,
    seed: int = 0,
    structure_kwargs: Mapping | None = None,
    truss_kwargs: Mapping | None = None,
    samples: int = 20000,
    bins: int = 20,
    rigidity_max_nodes: int = 200000,
) -> dict:
    """Every measurement family of one lattice, JSON-ready (lists, numbers, None for undefined).

    Args:
        lattice: the lattice; its envelope, if any, is used for conformance.
        l0: the generator's rest length (scene units), reference of conformance; default the
            mean strut length.
        device: Warp device of the dynamic structural test.
        structure, truss, rigidity: compute those sections (False: ``{"skipped": ...}``).
        seed: seed of the surface sampling (conformance).
        structure_kwargs: extra keyword arguments of ``dynamic_gravity_test`` (e.g. ``gravity``, ``iterations``).
        truss_kwargs: extra keyword arguments of ``solve_truss``.
        samples: surface samples of conformance.
        bins: histogram bins of the length distributions.
        rigidity_max_nodes: above this many nodes the rigidity section is skipped (LOBPCG grows about linearly:
            about a minute for 100,000 perturbed FCC nodes on two CPU cores, ``bench/rigidity_scaling.py``);
            call :func:`~.rigidity.rigidity_analysis` directly to force it.

    Returns:
        ``{"meta", "geometry", "topology", "rigidity", "considerations", "fill", "structure_dynamic",
        "truss"}``: see :func:`~.geometry.geometry_measurements`,
        :func:`~.topology.topology_measurements`, :func:`~.rigidity.rigidity_analysis`,
        :func:`~.considerations.considerations`, :func:`~.fill.fill_measurements` (``available`` False without
        an envelope), ``structure.dynamic_gravity_test`` (thesis
        I.10, 1000 iterations) and ``truss.solve_truss`` (less its per-strut NumPy arrays). A
        section not computed (disabled, or its module not importable) is ``{"skipped": reason}``.
    """
    out: dict = {
        "meta": {"nodes": lattice.n_nodes, "springs": lattice.n_edges, "l0": l0, "seed": seed,
                 "envelope": lattice.envelope.source if lattice.envelope is not None else None},
        "geometry": geometry_measurements(lattice, bins=bins),
        "topology": topology_measurements(lattice),
        "rigidity": (rigidity_analysis(lattice) if rigidity and lattice.n_nodes <= rigidity_max_nodes
                     else {"skipped": "disabled" if not rigidity
                           else f"{lattice.n_nodes} nodes > rigidity_max_nodes {rigidity_max_nodes}"}),
        "considerations": considerations(lattice, l0=l0, samples=samples, seed=seed),
        "fill": fill_measurements(lattice, seed=seed),
    }
    if structure:
        fn, reason = _optional("structure", "dynamic_gravity_test")
        kwargs = {"iterations": 1000, **dict(structure_kwargs or {})}
        out["structure_dynamic"] = fn(lattice, device=device, **kwargs) if fn is not None else {"skipped": reason}
    else:
        out["structure_dynamic"] = {"skipped": "disabled"}
    if truss:
        fn, reason = _optional("truss", "solve_truss")
        out["truss"] = (_without_arrays(fn(lattice, **dict(truss_kwargs or {}))) if fn is not None
                        else {"skipped": reason})
    else:
        out["truss"] = {"skipped": "disabled"}
    return jsonable(out)


def _fmt(v, digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


NOISE = 1e-6
"""A mean absolute length deviation below this fraction of the mean length is float rounding (float32 positions
resolve about 1e-7 of a length): shown as 0, not as "6.46e-15%"."""


def _deviation(g: Mapping) -> str:
    dev, mean = g["mean_abs_deviation"], g["mean_length"]
    if dev is not None and mean and abs(dev) <= NOISE * abs(mean):
        return "0 (0%: equal lengths, to float rounding)"
    return f"{_fmt(dev)} ({_fmt(g['mean_abs_deviation_pct'], 3)}%)"


def summary_table_rows(analysis: Mapping) -> list[tuple[str, str]]:
    """(label, value) rows of an :func:`analyze_lattice` dict for a two-column terminal table."""
    g, t = analysis.get("geometry", {}), analysis.get("topology", {})
    rows: list[tuple[str, str]] = []
    if g:
        rows += [
            ("nodes / struts", f"{g['nodes']} / {g['springs']}"),
            ("mean strut length", f"{_fmt(g['mean_length'])} "
                                  f"(min {_fmt(g['min_length'])}, max {_fmt(g['max_length'])})"),
            ("length deviation", _deviation(g)),
            ("nearest node distance", f"mean {_fmt(g['nearest_neighbour']['mean'])}, "
                                      f"min {_fmt(g['nearest_neighbour']['min'])}"),
        ]
    if t:
        hist = " ".join(f"{v}:{c}" for v, c in enumerate(t["valence_histogram"]) if c)
        rows += [
            ("average valence", f"{t['average_valence']:.3f} (min {t['min_valence']}, max {t['max_valence']})"),
            ("valence histogram", hist or "-"),
            ("Laman 3N-6 / excess", f"{t['laman']} / {t['laman_excess']:+d}"),
            ("isolated / under 3 / over 12", f"{t['isolated']} / {t['under_connected']} / {t['over_connected']}"),
            ("components", str(t["components"])),
        ]
    r = analysis.get("rigidity", {})
    if r and "skipped" not in r:
        bound = "" if r["exact"] else " (lower bound)"
        rows.append(("rigidity", f"rank {r['rank']} of {r['columns'] - r['trivial']} needed, "
                                 f"{r['mechanisms']} mechanisms{bound}, {r['self_stresses']} self-stresses "
                                 f"[{r['method']}]"))
    c = analysis.get("considerations", {})
    if c:
        a, cl, co = c["angles"], c["clearance"], c["conformance"]
        rows.append(("angles at nodes", f"min {_fmt(a['min'], 3)} deg, mean {_fmt(a['mean'], 3)} deg, "
                                        f"{a['below_threshold']} pairs < {a['threshold_deg']:g} deg"))
        rows.append(("closest separate struts", f"{_fmt(cl['min_distance'])} "
                                                f"({_fmt(cl['min_distance_rel'], 3)} of mean), "
                                                f"{cl['pairs_below_tolerance']} pairs < {_fmt(cl['tolerance'])}"))
        if co.get("available"):
            rows.append(("envelope to nodes", f"max {_fmt(co['max_distance'])}, mean {_fmt(co['mean_distance'])}, "
                                              f"{100 * co['fraction_within']:.1f}% within {co['reference']}"))
        else:
            rows.append(("envelope to nodes", f"- ({co.get('reason', 'not computed')})"))
    f = analysis.get("fill")
    if f:
        if f.get("available"):
            top = round(f["top_gap"], 2) + 0.0  # no "-0.00"
            rows.append(("fill (s = mean strut)", f"coverage {f['coverage']:.3f}, void {f['void']:.2f} s, top gap "
                                                  f"{top:.2f} s, {f['nodes_outside']} nodes and "
                                                  f"{f['struts_outside']} struts outside (up to "
                                                  f"{f['strut_exit']:.3f} s)"))
        else:
            rows.append(("fill (s = mean strut)", f"- ({f.get('reason', 'not computed')})"))
    sd = analysis.get("structure_dynamic")
    if sd is not None:
        if "skipped" in sd:
            rows.append(("gravity test (I.10)", f"skipped: {sd['skipped']}"))
        else:
            rows.append(("gravity test (I.10)", ", ".join(
                f"{label} {_fmt(sd.get(key))}" for key, label in _STRUCTURE_ROWS if key in sd)))
    tr = analysis.get("truss")
    if tr is not None:
        if "skipped" in tr:
            rows.append(("truss", f"skipped: {tr['skipped']}"))
        elif tr.get("mechanism"):
            rows.append(("truss", f"mechanism ({_fmt(tr.get('zero_energy_modes'))} zero-energy modes)"))
        else:
            for case in ("self_weight", "lateral"):
                sec = tr.get(case)
                if isinstance(sec, Mapping):
                    rows.append((f"truss {case.replace('_', ' ')}", ", ".join(
                        f"{label} {_fmt(sec.get(key))}" for key, label in _TRUSS_ROWS if key in sec)))
    rows += _opensees_rows(analysis.get("opensees"))
    return rows


def _opensees_rows(o) -> list[tuple[str, str]]:
    """The OpenSees script and, where it ran, its agreement with the truss solve."""
    if not isinstance(o, Mapping):
        return []
    if "skipped" in o:
        return [("opensees", f"{o['script']} (not solved: {o['skipped']})")]
    if o.get("mechanism"):
        also = "cannot solve it either" if o.get("opensees_mechanism") else "solved it (ours did not)"
        return [("opensees", f"{o['script']}; a mechanism: OpenSees {also}")]
    agree = ", ".join(f"{case.replace('_', ' ')} u {o[case]['displacement_rel_error']:.1e} N "
                      f"{o[case]['force_rel_error']:.1e}" for case in ("self_weight", "lateral") if case in o)
    return [("opensees", f"{o['script']}; relative difference {agree}")]


_STRUCTURE_ROWS = (("mean_abs_strain_pct", "mean |strain| %"), ("mean_displacement", "mean move"),
                   ("centroid_displacement_norm", "centroid move"),
                   ("compression_tension_ratio", "compressed/tensioned"), ("residual_step", "last step"))
_TRUSS_ROWS = (("max_displacement_m", "max displacement m"), ("max_abs_stress_mpa", "max |stress| MPa"),
               ("compliance_j", "compliance J"))
