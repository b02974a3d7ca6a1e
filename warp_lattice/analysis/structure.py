"""The thesis's structural test (Appendix I.10): the lattice settling under a small gravity.

Every strut becomes a linear spring whose rest length is its current length, with
``k = 1/12`` in tension and compression (1 / the largest valence allowed). There is no
envelope, only a floor plane at the lowest node. No velocity is carried: each iteration
a node moves by the sum of its strut forces plus a gravity step along -Z, and a node
that would pass the floor stops on it (frictionless). After ``iterations`` steps (1000
in the thesis) the struts' strains and the nodes' displacements are measured.

Gravity. The thesis applies "a small amount of gravity" to every node and gives no
number. The default here is ``1e-4`` of the mean strut length per iteration, so the test
is independent of scale. With ``k = 1/12`` a single vertical strut carrying one node
settles at a compression of ``gravity / k = 12 gravity``, i.e. a strain of 0.12 %; a
lattice of n levels stays at about n times that, small enough for the linear regime
the thesis describes. As in the thesis the gravity per node is fixed, so heavier
(larger N) lattices strain more.

The kernels are in :mod:`warp_lattice.kernels.gravity`; this module only launches them.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_lattice.kernels import gravity as gk
from warp_lattice.lattice import Lattice

DEFAULT_GRAVITY_RATIO = 1e-4
"""Default gravity step per iteration, as a fraction of the mean strut length."""

DEFAULT_STIFFNESS = 1.0 / 12.0
"""The thesis's k = 1 / maximum valence, the same in tension and compression."""


def _device(device):
    if device is None or isinstance(device, str):
        from warp_lattice.devices import resolve_device

        return resolve_device(device)
    return device


def default_gravity(lattice: Lattice, ratio: float = DEFAULT_GRAVITY_RATIO) -> float:
    """The default gravity step: ``ratio`` times the mean strut length (0 without struts)."""
    if lattice.n_edges == 0:
        return 0.0
    return float(ratio * lattice.lengths().mean())


def dynamic_gravity_test(
    lattice: Lattice,
    *,
    device="cpu",
    gravity: float | None = None,
    iterations: int = 1000,
    stiffness: float = DEFAULT_STIFFNESS,
    strain_tolerance: float = 1e-9,
    return_positions: bool = False,
) -> dict:
    """Run the thesis's gravity test on ``lattice`` and measure it.

    Args:
        lattice: nodes and struts; any envelope is ignored (the test has none).
        device: Warp device or its name.
        gravity: displacement per iteration along -Z for every node, scene units;
            ``None`` gives ``1e-4`` of the mean strut length (:func:`default_gravity`).
        iterations: number of gravity iterations (thesis: 1000).
        stiffness: spring constant k (thesis: 1/12, tension and compression alike).
        strain_tolerance: a strut counts as compressed below ``-strain_tolerance`` and as
            tensioned above ``+strain_tolerance`` (strain as a fraction, not %).
        return_positions: also return ``positions`` (N, 3) after the test and ``strains``
            (E,) signed strain fractions (NumPy arrays; drop them before writing JSON).

    Returns:
        A JSON-ready dict: ``mean_abs_strain_pct``, ``max_abs_strain_pct`` (over struts,
        strain = (final - rest) / rest), ``mean_displacement``, ``max_displacement``
        (node moves, scene units), ``centroid_displacement`` ([dx, dy, dz]) and
        ``centroid_displacement_norm``, ``compressed``, ``tensioned``, ``unstrained``
        (strut counts), ``compression_tension_ratio`` (compressed / tensioned, ``None``
        when no strut is in tension), ``gravity``, ``iterations``, ``stiffness``,
        ``floor_z``, ``floor_nodes`` (nodes on the floor at the end) and
        ``residual_step`` (largest node move in the last iteration: close to ``gravity``
        means some part was still falling, close to 0 means it had settled).
    """
    dev = _device(device)
    n, e = lattice.n_nodes, lattice.n_edges
    if gravity is None:
        gravity = default_gravity(lattice)
    gravity = float(gravity)
    iterations = int(iterations)
    if iterations < 0:
        raise ValueError("iterations must be >= 0")
    if n == 0:
        return _measure(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 3)), 0.0,
                        gravity, iterations, stiffness, strain_tolerance, return_positions)

    x0 = np.ascontiguousarray(lattice.positions, dtype=np.float64)
    floor_z = float(x0[:, 2].min())
    x = wp.array(x0, dtype=wp.vec3d, device=dev)
    x_prev = wp.empty_like(x)
    f = wp.zeros(n, dtype=wp.vec3d, device=dev)
    edges = wp.array(np.ascontiguousarray(lattice.edges, dtype=np.int32), dtype=wp.vec2i, device=dev)
    rest = wp.empty(e, dtype=wp.float64, device=dev)
    final = wp.empty(e, dtype=wp.float64, device=dev)
    if e:
        wp.launch(gk.strut_lengths, e, inputs=[x, edges], outputs=[rest], device=dev)
    k, g, fz = wp.float64(stiffness), wp.float64(gravity), wp.float64(floor_z)
    wp.copy(x_prev, x)
    for it in range(iterations):
        if it == iterations - 1:
            wp.copy(x_prev, x)
        if e:
            wp.launch(gk.accumulate_strut_forces, e, inputs=[x, edges, rest, k], outputs=[f], device=dev)
        wp.launch(gk.gravity_floor_move, n, inputs=[x, f, g, fz], device=dev)
    if e:
        wp.launch(gk.strut_lengths, e, inputs=[x, edges], outputs=[final], device=dev)
    return _measure(x0, x.numpy(), rest.numpy(), final.numpy(), x_prev.numpy(), floor_z, gravity, iterations,
                    stiffness, strain_tolerance, return_positions)


def _measure(x0, x1, rest, final, x_prev, floor_z, gravity, iterations, stiffness, tol, return_positions) -> dict:
    with np.errstate(divide="ignore", invalid="ignore"):
        strain = np.where(rest > 0, (final - rest) / np.where(rest > 0, rest, 1.0), 0.0)
    disp = np.linalg.norm(x1 - x0, axis=1)
    centroid = (x1.mean(axis=0) - x0.mean(axis=0)) if len(x0) else np.zeros(3)
    compressed = int(np.count_nonzero(strain < -tol))
    tensioned = int(np.count_nonzero(strain > tol))
    abs_pct = 100.0 * np.abs(strain)
    out = {
        "mean_abs_strain_pct": float(abs_pct.mean()) if len(strain) else 0.0,
        "max_abs_strain_pct": float(abs_pct.max()) if len(strain) else 0.0,
        "mean_displacement": float(disp.mean()) if len(disp) else 0.0,
        "max_displacement": float(disp.max()) if len(disp) else 0.0,
        "centroid_displacement": [float(c) for c in centroid],
        "centroid_displacement_norm": float(np.linalg.norm(centroid)),
        "compressed": compressed,
        "tensioned": tensioned,
        "unstrained": int(len(strain) - compressed - tensioned),
        "compression_tension_ratio": (compressed / tensioned) if tensioned else None,
        "gravity": gravity,
        "iterations": iterations,
        "stiffness": float(stiffness),
        "floor_z": floor_z,
        "floor_nodes": int(np.count_nonzero(x1[:, 2] <= floor_z)) if len(x1) else 0,
        "residual_step": float(np.linalg.norm(x1 - x_prev, axis=1).max()) if len(x1) and iterations else 0.0,
    }
    if return_positions:
        out["positions"] = x1
        out["strains"] = strain
    return out
