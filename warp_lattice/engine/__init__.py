"""Stage 2, the engine: the device state of 1..B lattices, the one stepper, the controller, the one host loop, and
what keeps a run whole (checkpoints, interrupts, runtime invariants).

``simulate(scene)`` runs one lattice (``simulate``), ``simulate_batch(scenes)`` many (``simulate_batch``): both set up
their runs as the worlds of one stepper (``worlds``) and hand them to the one host loop (``loop``), which fills in
their Results (``result``). The stepper (``stepper``, with ``iteration``'s constants and ``state``'s arrays) launches
``warp_lattice.kernels``; the controller runs on the device (``control``), with the plain ``controller`` as its
state record and reference, its draws counter-based (``draws``); ``compression`` plans the pad or the contracted
envelope.
"""
