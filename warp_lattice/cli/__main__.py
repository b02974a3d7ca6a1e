"""``python -m warp_lattice.cli``: the ``warp-lattice`` command."""

from warp_lattice.cli import entry

entry()
