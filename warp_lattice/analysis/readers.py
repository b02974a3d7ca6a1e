"""Read a lattice back: the generator's USD, the plain lattice JSON, or the nodes/edges CSV pair.

:func:`load_lattice` picks the format from the path (``.usd``/``.usda``/``.usdc``, ``.json``, a
folder or a ``.csv``) and returns a :class:`LoadedLattice`; :func:`read_lattice` returns only its
:class:`~warp_lattice.lattice.Lattice`. Every failure is a one-line :class:`LatticeReadError`.

Edges are canonicalised: each row sorted to i < j, later duplicates dropped, file order kept;
self-loops and indices outside 0..N-1 are errors.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_lattice.errors import EnvelopeError, LatticeError
from warp_lattice.lattice import Lattice
from warp_lattice.scene.envelope import Envelope, load_envelope

USD_SUFFIXES = (".usd", ".usda", ".usdc")
STATES_PATH = "/Lattice/States"
MAX_INPUT_BYTES = 64e9
"""The largest lattice file read (a 10^8-node USD sample is about 20 GB)."""
MAX_JSON_DEPTH = 64
"""A lattice JSON is 3 levels deep; deeper ones are refused before they are parsed."""
MAX_COORDINATE = 1e150
"""The largest |coordinate| the measurements can take: squared distances stay finite in float64."""


class LatticeReadError(LatticeError):
    """A lattice file is missing, unreadable or inconsistent."""


@dataclass(frozen=True)
class LoadedLattice:
    """A lattice read from a file, with what the file says about it.

    Attributes:
        lattice: positions (N, 3) float64, edges (E, 2) int32, envelope when the file has one.
        source: the path read.
        format: ``"usd"``, ``"json"`` or ``"csv"``.
        state: the USD state name read, if any.
        time: the USD time code read, if any.
        iteration: generator iteration of that sample or state (USD), else None.
        l0: the spring rest length at that sample or state, scene units (USD, or a JSON ``"l0"``).
        states: the state names the USD file holds (empty otherwise).
    """

    lattice: Lattice
    source: str
    format: str
    state: str | None = None
    time: float | None = None
    iteration: int | None = None
    l0: float | None = None
    states: tuple[str, ...] = ()


def load_lattice(path: str | Path, *, state: str | None = None, time: float | None = None) -> LoadedLattice:
    """Read a lattice from ``path`` (format by suffix; a folder means the CSV pair).

    Args:
        state: USD only: a state under ``/Lattice/States`` (``before_compression``,
            ``after_compression``); excludes ``time``.
        time: USD only: a time code; the latest time sample at or before it is read (default:
            the last sample).
    """
    path = Path(path)
    if not path.exists():
        raise LatticeReadError(f"lattice file {str(path)!r} does not exist")
    if not path.is_dir():  # a FIFO or a device would block the reader: refused by type, before it is opened
        from warp_lattice.files import check_input

        check_input(path, "lattice file", LatticeReadError, MAX_INPUT_BYTES, empty_ok=True)
    suffix = path.suffix.lower()
    if suffix in USD_SUFFIXES:
        return read_usd(path, state=state, time=time)
    if state is not None or time is not None:
        raise LatticeReadError(f"{str(path)!r}: --state and --time apply to USD files only")
    if suffix == ".json":
        return read_json(path)
    if path.is_dir() or suffix == ".csv":
        return read_csv_pair(path)
    raise LatticeReadError(f"{str(path)!r}: unknown lattice format (expected .usd/.usda/.usdc, .json, "
                           "a folder or .csv of nodes.csv/edges.csv)")


def read_lattice(path: str | Path, *, state: str | None = None, time: float | None = None) -> Lattice:
    """The :class:`Lattice` of :func:`load_lattice`."""
    return load_lattice(path, state=state, time=time).lattice


def checked_lattice(positions, edges, envelope: Envelope | None, source: str) -> Lattice:
    """A :class:`Lattice` from raw arrays, validated and with canonical edges.

    Raises LatticeReadError for non-(N, 3) or non-finite positions, non-(E, 2) or non-integer
    edges, indices outside 0..N-1 and self-loops.
    """
    try:
        p = np.asarray(positions, dtype=np.float64)
        e = np.asarray(edges, dtype=np.float64)
    except (TypeError, ValueError):
        raise LatticeReadError(f"{source}: positions and edges must be numeric arrays") from None
    if p.size == 0:
        p = p.reshape(0, 3)
    if e.size == 0:
        e = e.reshape(0, 2)
    if p.ndim != 2 or p.shape[1] != 3:
        raise LatticeReadError(f"{source}: positions must be N x 3 (got shape {p.shape})")
    if e.ndim != 2 or e.shape[1] != 2:
        raise LatticeReadError(f"{source}: edges must be E x 2 (got shape {e.shape})")
    if not np.all(np.isfinite(p)):
        raise LatticeReadError(f"{source}: positions are not all finite")
    if p.size and np.abs(p).max() > MAX_COORDINATE:
        raise LatticeReadError(f"{source}: coordinates reach {np.abs(p).max():.3g}, beyond the {MAX_COORDINATE:.0e} "
                               "whose distances float64 can still square: rescale the lattice")
    if not np.all(np.isfinite(e)) or np.any(e != np.round(e)):
        raise LatticeReadError(f"{source}: edge indices must be integers")
    n = len(p)
    e = e.astype(np.int64)
    bad = (e < 0) | (e >= n)
    if bad.any():
        k = int(np.argmax(bad.any(axis=1)))
        raise LatticeReadError(f"{source}: edge {k} ({e[k, 0]}, {e[k, 1]}) is out of range for {n} nodes")
    loops = e[:, 0] == e[:, 1]
    if loops.any():
        k = int(np.argmax(loops))
        raise LatticeReadError(f"{source}: edge {k} joins node {e[k, 0]} to itself")
    e = np.sort(e, axis=1)
    if len(e):
        e = e[np.sort(np.unique(e, axis=0, return_index=True)[1])]  # first occurrences, file order
    return Lattice(p, e.astype(np.int32), envelope)


# --- JSON ---------------------------------------------------------------------------------------

def read_json(path: str | Path) -> LoadedLattice:
    """``{"positions": [[x, y, z], ...], "edges": [[i, j], ...]}``, optional ``"envelope"``.

    ``"envelope"`` is a mesh path, relative to the JSON file's folder, loaded with
    :func:`~warp_lattice.scene.envelope.load_envelope`; an optional ``"l0"`` (number) is passed on.
    """
    path = Path(path)
    src = repr(str(path))
    try:
        text = path.read_text()
        if _nesting(text) > MAX_JSON_DEPTH:  # before the parser recurses into it
            raise LatticeReadError(f"{src} is nested too deeply to be a lattice JSON (more than {MAX_JSON_DEPTH} "
                                   "levels)")
        data = json.loads(text)
    except RecursionError:
        raise LatticeReadError(f"{src} is nested too deeply to be a lattice JSON") from None
    except json.JSONDecodeError as exc:
        raise LatticeReadError(f"{src} is not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LatticeReadError(f"{src} cannot be read: {exc}") from None
    if not isinstance(data, dict) or "positions" not in data or "edges" not in data:
        raise LatticeReadError(f"{src}: expected an object with \"positions\" and \"edges\"")
    envelope = None
    if data.get("envelope") is not None:
        if not isinstance(data["envelope"], str):
            raise LatticeReadError(f"{src}: \"envelope\" must be a mesh path")
        try:
            envelope = load_envelope(path.parent / data["envelope"])
        except EnvelopeError as exc:
            raise LatticeReadError(f"{src}: {exc}") from None
    l0 = data.get("l0")
    if l0 is not None and (isinstance(l0, bool) or not isinstance(l0, (int, float))):
        raise LatticeReadError(f"{src}: \"l0\" must be a number")
    lattice = checked_lattice(data["positions"], data["edges"], envelope, src)
    return LoadedLattice(lattice, str(path), "json", l0=None if l0 is None else float(l0))


def _nesting(text: str, chunk: int = 1 << 24) -> int:
    """The deepest nesting of brackets and braces in ``text`` (those inside strings count too: an upper bound)."""
    deepest, depth = 0, 0
    for start in range(0, len(text), chunk):
        raw = np.frombuffer(text[start:start + chunk].encode("utf-8", "replace"), np.uint8)
        step = np.isin(raw, (91, 123)).astype(np.int32) - np.isin(raw, (93, 125)).astype(np.int32)
        if step.size:
            levels = depth + np.cumsum(step)
            deepest, depth = max(deepest, int(levels.max())), int(levels[-1])
    return deepest


# --- CSV ----------------------------------------------------------------------------------------

def read_csv_pair(path: str | Path) -> LoadedLattice:
    """The ``nodes.csv`` (id, x, y, z[, ...]) / ``edges.csv`` (i, j[, ...]) pair of :mod:`..record.export`.

    ``path`` is their folder or either file (the other is its sibling). Rows of nodes.csv may
    come in any order; ids must be 0..N-1, each once.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    nodes_path, edges_path = folder / "nodes.csv", folder / "edges.csv"
    if not path.is_dir() and path.name not in ("nodes.csv", "edges.csv"):
        raise LatticeReadError(f"{str(path)!r}: a CSV lattice is the pair nodes.csv / edges.csv")
    for p in (nodes_path, edges_path):
        if not os.path.lexists(p):
            raise LatticeReadError(f"{str(p)!r} does not exist (a CSV lattice needs nodes.csv and edges.csv)")
        from warp_lattice.files import check_input

        check_input(p, "lattice file", LatticeReadError, MAX_INPUT_BYTES, empty_ok=True)
    nodes = _load_table(nodes_path, 4)
    edges = _load_table(edges_path, 2)
    ids = nodes[:, 0]
    if len(ids) and not np.array_equal(np.sort(ids), np.arange(len(ids))):
        raise LatticeReadError(f"{str(nodes_path)!r}: node ids must be 0..{len(ids) - 1}, each once")
    order = np.argsort(ids)
    lattice = checked_lattice(nodes[order, 1:4], edges[:, :2], None, repr(str(folder)))
    return LoadedLattice(lattice, str(folder), "csv")


def _load_table(path: Path, columns: int) -> np.ndarray:
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "empty input file"
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (ValueError, OSError) as exc:
        raise LatticeReadError(f"{str(path)!r} cannot be read as CSV: {str(exc).splitlines()[0]}") from None
    if table.size == 0:
        return np.zeros((0, columns))
    if table.shape[1] < columns:
        raise LatticeReadError(f"{str(path)!r}: expected at least {columns} columns, found {table.shape[1]}")
    return table


# --- USD ----------------------------------------------------------------------------------------

def usd_states(stage) -> tuple[str, ...]:
    """Names of the prims under ``/Lattice/States`` of an open stage."""
    prim = stage.GetPrimAtPath(STATES_PATH)
    return tuple(c.GetName() for c in prim.GetChildren()) if prim and prim.IsValid() else ()


def read_usd(path: str | Path, *, state: str | None = None, time: float | None = None) -> LoadedLattice:
    """A lattice from a USD stage written by :class:`~warp_lattice.record.usd.UsdRecorder`.

    Positions from ``Nodes`` ``points``, edges from the ``Struts`` attribute
    ``warp_lattice:nodeIndices`` (int2[]), of ``/Lattice/States/<state>`` or, without a state, of
    the time-sampled ``/Lattice`` at the latest sample at or before ``time`` (default: the last).
    The envelope is ``/Lattice/Envelope`` (a Mesh; polygons fan-triangulated) when present.
    """
    path = Path(path)
    src = repr(str(path))
    if state is not None and time is not None:
        raise LatticeReadError(f"{src}: give a state or a time, not both")
    try:
        from pxr import Usd
    except ImportError:
        raise LatticeReadError("reading USD needs usd-core (pip install usd-core)") from None
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception:  # pxr raises Tf errors with multi-line C++ context
        stage = None
    if stage is None:
        raise LatticeReadError(f"{src} cannot be opened as USD (unreadable, or not a USD layer)")
    states = usd_states(stage)
    if state is not None:
        if state not in states:
            have = ", ".join(states) if states else "none"
            raise LatticeReadError(f"{src} has no state {state!r} (states present: {have})")
        root = f"{STATES_PATH}/{state}"
        code, info = Usd.TimeCode.Default(), stage.GetPrimAtPath(root)
        when = None
    else:
        root = "/Lattice"
        points = _attr(stage, f"{root}/Nodes", "points", src)
        samples = points.GetTimeSamples()
        if not samples:
            raise LatticeReadError(f"{src}: {root}/Nodes has no time samples")
        if time is None:
            when = float(samples[-1])
        else:
            if math.isnan(float(time)):
                raise LatticeReadError(f"{src}: time {time} is not a number (the samples run {samples[0]:g} to "
                                       f"{samples[-1]:g})")
            earlier = [s for s in samples if s <= float(time) + 1e-9]
            if not earlier:
                raise LatticeReadError(f"{src}: time {time:g} is before the first sample ({samples[0]:g}; "
                                       f"samples {samples[0]:g}..{samples[-1]:g})")
            when = float(earlier[-1])
        code, info = Usd.TimeCode(when), stage.GetPrimAtPath(root)
    pos = np.asarray(_attr(stage, f"{root}/Nodes", "points", src).Get(code), dtype=np.float64)
    struts = stage.GetPrimAtPath(f"{root}/Struts")
    idx_attr = struts.GetAttribute("warp_lattice:nodeIndices") if struts and struts.IsValid() else None
    if idx_attr is None or not idx_attr.IsValid():
        raise LatticeReadError(f"{src}: {root}/Struts has no warp_lattice:nodeIndices (not written by warp_lattice?)")
    raw = idx_attr.Get(code)
    edges = np.asarray(raw, dtype=np.int64).reshape(-1, 2) if raw is not None else np.zeros((0, 2), np.int64)
    lattice = checked_lattice(pos.reshape(-1, 3), edges, _usd_envelope(stage, str(path)), src)
    iteration, l0 = _scalar(info, "warp_lattice:iteration", code), _scalar(info, "warp_lattice:l0", code)
    return LoadedLattice(lattice, str(path), "usd", state=state, time=when,
                         iteration=None if iteration is None else int(iteration),
                         l0=None if l0 is None else float(l0), states=states)


def _attr(stage, prim_path: str, name: str, src: str):
    prim = stage.GetPrimAtPath(prim_path)
    if not prim or not prim.IsValid():
        raise LatticeReadError(f"{src} has no prim {prim_path} (not written by warp_lattice?)")
    attr = prim.GetAttribute(name)
    if not attr or not attr.IsValid() or not attr.HasValue():
        raise LatticeReadError(f"{src}: {prim_path} has no {name}")
    return attr


def _scalar(prim, name: str, code):
    if not prim or not prim.IsValid():
        return None
    attr = prim.GetAttribute(name)
    if not attr or not attr.IsValid() or not attr.HasValue():
        return None
    return attr.Get(code)


def _usd_envelope(stage, source: str) -> Envelope | None:
    prim = stage.GetPrimAtPath("/Lattice/Envelope")
    if not prim or not prim.IsValid():
        return None
    pts, counts, idx = (prim.GetAttribute(n).Get() for n in ("points", "faceVertexCounts", "faceVertexIndices"))
    if pts is None or counts is None or idx is None or len(counts) == 0:
        return None
    vertices = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    counts, idx = np.asarray(counts, dtype=np.int64), np.asarray(idx, dtype=np.int64)
    if np.all(counts == 3):
        faces = idx.reshape(-1, 3)
    else:  # fan-triangulate polygons
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        faces = np.array([[idx[s], idx[s + k], idx[s + k + 1]]
                          for s, c in zip(starts, counts, strict=True) for k in range(1, c - 1)])
    return Envelope(vertices=vertices, faces=faces.astype(np.int32), source=f"{source}:/Lattice/Envelope")
