"""``python -m warp_lattice.cli``: the ``warp-lattice`` command."""

import sys

from warp_lattice.cli import main

sys.exit(main())
