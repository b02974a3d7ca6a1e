"""Spring (strut) creation: every pair of temporary positions within the threshold D."""

import warp as wp


@wp.kernel
def build_springs(
    grid: wp.uint64,
    t: wp.array(dtype=wp.vec3),
    threshold: float,
    edges: wp.array(dtype=wp.vec2i),
    edge_count: wp.array(dtype=wp.int32),
    valence: wp.array(dtype=wp.int32),
):
    """One thread per node: count neighbours within ``threshold`` and write pairs i < j.

    ``edge_count[0]`` is advanced atomically for every pair, also past ``edges.shape[0]``,
    so the host can see an overflow, grow the buffer and launch again.
    """
    i = wp.tid()
    p = t[i]
    r2 = threshold * threshold
    deg = int(0)
    query = wp.hash_grid_query(grid, p, threshold)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            d = t[j] - p
            if wp.dot(d, d) <= r2:
                deg += 1
                if i < j:
                    slot = wp.atomic_add(edge_count, 0, 1)
                    if slot < edges.shape[0]:
                        edges[slot] = wp.vec2i(i, j)
    valence[i] = deg
