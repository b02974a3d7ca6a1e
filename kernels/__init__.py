"""Warp kernels of warp_lattice, split by concern.

Kernels take only arrays, scalars and ``wp.uint64`` ids; host wrappers live in
:mod:`warp_lattice.engine.iteration`. Nothing here imports the rest of the package.
"""
