"""warp_lattice: fill a closed volume with a self-organised space-frame lattice of exactly N nodes.

The public API is small::

    from warp_lattice import load_scene, simulate
    result = simulate(load_scene("cube").replace(simulation={"nodes": 27}), device="cpu")
    result.states["after_compression"].lattice   # a Lattice: positions (N, 3), edges (E, 2)
"""

__version__ = "0.1.0"


def _map_source_tree_kernels() -> None:
    """Run from a source checkout without installing: find ``kernels/`` as ``warp_lattice.kernels``."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    if importlib.util.find_spec(f"{__name__}.kernels") is None and (root / "kernels" / "__init__.py").is_file():
        __path__.append(str(root))


_map_source_tree_kernels()


def _cli_starting() -> bool:
    """Whether this process is the command line (``warp-lattice`` or ``python -m warp_lattice.cli``): then a signal
    during the imports below is noted for the command to answer (:func:`~warp_lattice.engine.interrupts.defer_signals`),
    not raised inside a library's import, where it could be swallowed or end in a traceback."""
    import os
    import sys

    args = list(getattr(sys, "orig_argv", None) or sys.argv)
    if any(a == "warp_lattice.cli" and i and args[i - 1] == "-m" for i, a in enumerate(args)):
        return True
    return any(os.path.basename(a) == "warp-lattice" for a in args[:2])


if _cli_starting():
    from warp_lattice.engine.interrupts import defer_signals

    defer_signals()

from warp_lattice.engine.simulate import Result, simulate  # noqa: E402
from warp_lattice.errors import LatticeError  # noqa: E402
from warp_lattice.lattice import Lattice  # noqa: E402
from warp_lattice.scene.params import Params  # noqa: E402
from warp_lattice.scene.registry import Scene, load_scene  # noqa: E402

__all__ = ["Lattice", "LatticeError", "Params", "Result", "Scene", "load_scene", "simulate", "__version__"]
