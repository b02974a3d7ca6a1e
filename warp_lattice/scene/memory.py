"""Memory: what a run of N nodes needs, what the device has, checked before anything is allocated.

Bytes per node on the device (scene: :class:`~warp_lattice.engine.state.LatticeState`, hash grid, sampling):

    x, v, t, f, t_build (vec3f)                          5 x 12 = 60
    valence, clearance, ids, candidate_count (32 bit)     4 x 4 = 16
    spring buffer (vec2i), C = max(capacity, valence_max / 2) springs a node, 25% headroom   10 C
    Verlet candidate list (int32), about 2.5 valence_max slots a node                      10 valence_max
    hash grid: point ids, cells, sort scratch (4 x int32) + at most 4 cells a node x 2 int32   48
    initial sampling: 1.2 / fill candidates a node (vec3f + int32), fill = volume / box volume 19.2 / fill
    a log row's sums (2 x int64, int32) and the last sample kept on the device (vec3f, int32, its springs)
                                                                                      20 + 16 + 8 C
    the fill probe's cell grid over the positions, kept from its first probe (as the hash grid's) 48

Host, per node: positions and snapshots (float64 positions, sorted springs, a Lattice) and a USD
sample (float32 points, strut segments, colours, indices): about 500 + 100 x valence_max / 2 bytes.
On the CPU device both come from the same memory. The estimate is deliberately generous (the
spring buffer at valence_max, headroom everywhere); the run is refused above 90% of what is free.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from warp_lattice.errors import MemoryLimitError
from warp_lattice.scene.params import Params

USABLE_FRACTION = 0.9
"""Share of the free memory a run may plan to use."""


@dataclass(frozen=True)
class MemoryEstimate:
    """Bytes per node a run needs, on its device and on the host."""

    device_per_node: float
    host_per_node: float

    def total(self, nodes: int, cpu: bool) -> tuple[float, float]:
        """(device bytes, host bytes) for ``nodes``; on the CPU the device's share is host memory too."""
        dev, host = self.device_per_node * nodes, self.host_per_node * nodes
        return (0.0, dev + host) if cpu else (dev, host)


def estimate(params: Params, fill: float) -> MemoryEstimate:
    """Bytes per node of a run with these parameters in an envelope filling ``fill`` of its bounding box."""
    sim, vmax = params.simulation, params.controller.valence_max
    springs = max(sim.edge_capacity_per_node, vmax / 2.0)
    device = 60 + 16 + 10 * springs + 10 * vmax + 48 + 19.2 / max(fill, 1e-6) + 36 + 8 * springs + 48
    host = 500 + 100 * vmax / 2.0 + 48 / max(fill, 1e-6)
    return MemoryEstimate(device, host)


def host_available() -> float | None:
    """Bytes of host memory available now (Linux MemAvailable, else free physical pages); None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def device_available(device) -> float | None:
    """Free bytes on a CUDA device (Warp's ``free_memory``); None for the CPU or when Warp cannot tell."""
    if not getattr(device, "is_cuda", False):
        return None
    free = getattr(device, "free_memory", None)
    return float(free) if free else None


def free_memory(device) -> tuple[float | None, float | None]:
    """(host, device) bytes free now beside the Warp device ``device``; None where the machine cannot tell."""
    return host_available(), device_available(device)


ASK = -1.0
"""A free-memory argument's default: ask the machine now (None: it cannot tell, and that check is skipped)."""


def _free_or_ask(device, host_free: float | None, device_free: float | None) -> tuple[float | None, float | None]:
    """(host, device) free bytes: those given, the machine's now where one is :data:`ASK`."""
    return (host_available() if host_free == ASK else host_free,
            device_available(device) if device_free == ASK else device_free)


def check_memory(params: Params, fill: float, device, host_free: float | None = ASK,
                 device_free: float | None = ASK) -> MemoryEstimate:
    """Raise :class:`MemoryLimitError` (one line: need, have, the largest N that fits) when the run cannot fit.

    ``host_free`` and ``device_free`` default to what the machine reports now (:data:`ASK`).
    """
    est = estimate(params, fill)
    n = params.simulation.nodes
    cpu = not getattr(device, "is_cuda", False)
    need_dev, need_host = est.total(n, cpu)
    host_free, device_free = _free_or_ask(device, host_free, device_free)
    per_host = est.host_per_node + (est.device_per_node if cpu else 0.0)
    checks = [("host memory" if not cpu else f"memory on {device}", need_host, host_free, per_host, cpu)]
    if not cpu:
        checks.insert(0, (f"memory on {device}", need_dev, device_free, est.device_per_node, True))
    for what, need, free, per_node, holds_springs in checks:
        if free is None or need <= USABLE_FRACTION * free:
            continue
        fits = int(USABLE_FRACTION * free / per_node)
        capacity = params.simulation.edge_capacity_per_node
        why = (f"; simulation.edge_capacity_per_node = {capacity:g} reserves {10 * capacity:,.0f} of those bytes "
               "(8 is the default)" if holds_springs and 10 * capacity > 0.5 * per_node and capacity > 64 else "")
        raise MemoryLimitError(f"simulation.nodes = {n} needs about {_size(need)} of {what} (about "
                               f"{per_node:,.0f} bytes a node), but {_size(free)} is free: at most about {fits:,} "
                               f"nodes fit{why}")
    return est


def _size(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if b < 1024 or unit == "PiB":
            return f"{b:.1f} {unit}" if unit != "B" else f"{b:.0f} B"
        b /= 1024.0
    return f"{b:.1f} PiB"


def check_batch_memory(runs: list[tuple[MemoryEstimate, int]], device, host_free: float | None = ASK,
                       device_free: float | None = ASK) -> None:
    """Raise :class:`MemoryLimitError` when a batch of runs ((estimate, nodes) each) cannot fit together.

    Every run alone passed :func:`check_memory`; the worlds of a batch share one state, so their sum counts.
    """
    cpu = not getattr(device, "is_cuda", False)
    need_dev = sum(est.total(n, cpu)[0] for est, n in runs)
    need_host = sum(est.total(n, cpu)[1] for est, n in runs)
    host_free, device_free = _free_or_ask(device, host_free, device_free)
    checks = [("host memory" if not cpu else f"memory on {device}", need_host, host_free)]
    if not cpu:
        checks.insert(0, (f"memory on {device}", need_dev, device_free))
    nodes = sum(n for _, n in runs)
    for what, need, free in checks:
        if free is not None and need > USABLE_FRACTION * free:
            raise MemoryLimitError(f"a batch of {len(runs)} runs ({nodes:,} nodes in all) needs about {_size(need)} "
                                   f"of {what}, but {_size(free)} is free: run fewer worlds a batch (--batch-size)")
