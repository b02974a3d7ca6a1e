"""The validation layer: everything about a run's inputs is checked here, before any kernel runs.

:func:`preflight` is called by :func:`~warp_lattice.engine.simulate.simulate` (and by the CLI, after its
output-path checks): the device exists, the envelope is valid (:mod:`warp_lattice.scene.envelope`; the
parameters were validated when the scene was built, :mod:`warp_lattice.scene.params`), float32 can
resolve the equilibrium speed where the envelope lies, and the run fits in memory
(:mod:`warp_lattice.scene.memory`). Each problem is one :class:`~warp_lattice.errors.LatticeError` line.
"""

from __future__ import annotations

import numpy as np

from warp_lattice.devices import resolve_device
from warp_lattice.errors import CapacityError, EnvelopeError, ParamError
from warp_lattice.scene.envelope import FLOAT32_EPS
from warp_lattice.scene.memory import check_memory, free_memory
from warp_lattice.scene.scale import run_scale

MAX_NODES = 2**27
"""Most nodes of one state (134,217,728): the device counters (spring count, valence sum) are int32, and stay
exact below a mean valence of 16 at this N."""


def check_node_count(n: int) -> None:
    """Raise :class:`CapacityError` (one line) when ``n`` nodes exceed :data:`MAX_NODES`."""
    if n > MAX_NODES:
        raise CapacityError(f"{n:,} nodes exceed the {MAX_NODES:,} one lattice can hold (its device counters are "
                            "int32); split the envelope or use fewer nodes")


def preflight(scene, device, free: tuple[float | None, float | None] | None = None):
    """(the Warp device, the validated envelope) of a run of ``scene`` on ``device``, or one clear error.

    ``free``: (host, device) bytes free, as :func:`free_memory` reads them; read here when not given (a batch reads
    them once for all its scenes: a CUDA query can take a fifth of a second)."""
    dev = resolve_device(device)
    check_node_count(scene.params.simulation.nodes)
    check_band_reachable(scene.params)
    envelope = scene.envelope
    check_precision(scene, envelope)
    lo, hi = envelope.bounds
    fill = envelope.volume / float(np.prod(np.maximum(hi - lo, 1e-300)))
    host_free, device_free = free_memory(dev) if free is None else free
    check_memory(scene.params, fill, dev, host_free=host_free, device_free=device_free)
    return dev, envelope


def check_band_reachable(params) -> None:
    """A node has at most N - 1 neighbours: with N <= valence_min the band cannot be met and the run would never
    converge. Checked on the Params a run uses (not on each step of building them, where an override may follow)."""
    n, low = params.simulation.nodes, params.controller.valence_min
    if n <= low:
        raise ParamError(f"simulation.nodes = {n} cannot meet controller.valence_min = {low}: a node has at most "
                         f"{n - 1} neighbours (use at least {low + 1} nodes, or a lower valence_min)")


def check_precision(scene, envelope) -> None:
    """float32 positions must resolve the equilibrium speed v_eps where the envelope lies."""
    scale = run_scale(scene.params, envelope.volume)
    reach = float(np.abs(envelope.vertices).max())
    resolution = reach * FLOAT32_EPS
    if resolution > scale.v_eps:
        raise EnvelopeError(
            f"envelope {envelope.source!r}: float32 positions resolve {resolution:.3g} at coordinates up to "
            f"{reach:.3g}, coarser than the equilibrium speed v_eps = {scale.v_eps:.3g} of "
            f"{scene.params.simulation.nodes} nodes; centre the mesh on the origin or use fewer nodes")
