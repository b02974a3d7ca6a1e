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

from .errors import LatticeError  # noqa: E402
from .lattice import Lattice  # noqa: E402
from .params import Params  # noqa: E402
from .scene import Scene, load_scene  # noqa: E402
from .simulate import Result, simulate  # noqa: E402

__all__ = ["Lattice", "LatticeError", "Params", "Result", "Scene", "load_scene", "simulate", "__version__"]
