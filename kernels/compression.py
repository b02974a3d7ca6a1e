"""What the compression can do in an envelope: the surface crossings of vertical lines (see
``warp_lattice.engine.compression``)."""

import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients are taken: no adjoint code


@wp.kernel
def column_crossings(
    mesh: wp.uint64,
    starts: wp.array(dtype=wp.vec3),
    length: float,
    heights: wp.array2d(dtype=wp.float32),
    normal_z: wp.array2d(dtype=wp.float32),
    count: wp.array(dtype=wp.int32),
):
    """For each start point above the envelope, the heights where the line straight down crosses the surface
    (top to bottom, at most ``heights.shape[1]``) and the Z component of the face's outward normal there (> 0:
    the line enters the solid there, < 0: it leaves it)."""
    c = wp.tid()
    p = starts[c]
    down = wp.vec3(0.0, 0.0, -1.0)
    travelled = float(0.0)
    k = int(0)
    while k < heights.shape[1] and travelled < length:
        q = wp.mesh_query_ray(mesh, p, down, length - travelled)
        if not q.result:
            break
        hit = p + q.t * down
        heights[c, k] = hit[2]
        normal_z[c, k] = q.normal[2]
        k += 1
        step = q.t + 1.0e-5 * length
        p = p + step * down
        travelled += step
    count[c] = k
