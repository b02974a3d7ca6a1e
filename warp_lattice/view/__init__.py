"""The browser view: a live run (``run --view``) and any output file (``warp-lattice view FILE``), over viser.

``feed`` (the run's side: a latest-value slot, pause, stop) and ``frames`` (what is drawn, within budgets) need
no viser; ``server``, ``live`` and ``replay`` draw with it (the ``view`` extra).
"""
