"""Node reordering by hash cell, so that neighbours sit together in memory."""

import warp as wp

from .rows import world_of

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.func
def cell_of(q: float, dim: int):
    """The cell along one axis of the coordinate ``q`` (in cells), clamped to [0, dim): in float first, so that a
    coordinate past the int32 range (a node far outside, inf) lands in the border cell on every device."""
    return wp.clamp(int(wp.floor(wp.clamp(q, -1.0, float(dim)))), 0, dim - 1)


@wp.func
def cell_index(p: wp.vec3, origin: wp.vec3, inv_cell: float, dim_x: int, dim_y: int, dim_z: int):
    """The linear index (z-major) of p's cell, clamped to the grid."""
    q = (p - origin) * inv_cell
    cx = cell_of(q[0], dim_x)
    cy = cell_of(q[1], dim_y)
    cz = cell_of(q[2], dim_z)
    return (cz * dim_y + cy) * dim_x + cx


@wp.kernel
def permute_nodes(
    order: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    clearance: wp.array(dtype=wp.float32),
    ids: wp.array(dtype=wp.int32),
    reach: wp.array(dtype=wp.float32),
    concave_reach: wp.array(dtype=wp.float32),
    speed: wp.array(dtype=wp.float32),
    x_out: wp.array(dtype=wp.vec3),
    v_out: wp.array(dtype=wp.vec3),
    t_out: wp.array(dtype=wp.vec3),
    clearance_out: wp.array(dtype=wp.float32),
    ids_out: wp.array(dtype=wp.int32),
    reach_out: wp.array(dtype=wp.float32),
    concave_reach_out: wp.array(dtype=wp.float32),
    speed_out: wp.array(dtype=wp.float32),
):
    """Slot i of the new order takes the node in slot order[i] of the old one."""
    i = wp.tid()
    j = order[i]
    x_out[i] = x[j]
    v_out[i] = v[j]
    t_out[i] = t[j]
    clearance_out[i] = clearance[j]
    ids_out[i] = ids[j]
    reach_out[i] = reach[j]
    concave_reach_out[i] = concave_reach[j]
    speed_out[i] = speed[j]


@wp.kernel
def cell_keys(
    p: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    origin: wp.vec3,
    inv_cell: wp.array(dtype=wp.float32),
    dims: wp.array(dtype=wp.int32),
    keys: wp.array(dtype=wp.int32),
    slots: wp.array(dtype=wp.int32),
):
    """keys[i] = world-major cell index of p[i] (the slots of a world stay one contiguous range); slots[i] = i.
    ``inv_cell`` (1,): 1 / the cell width; ``dims`` (3,): cells per axis (set on the device or by the host)."""
    i = wp.tid()
    dx, dy, dz = dims[0], dims[1], dims[2]
    keys[i] = world_of(start, i) * (dx * dy * dz) + cell_index(p[i], origin, inv_cell[0], dx, dy, dz)
    slots[i] = i
