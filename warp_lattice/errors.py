"""The errors a user can meet. The CLI prints each as one line and exits with 2 (bad input, found before the run
starts) or, for a :class:`RunFailure` (a fault once the run is under way), with 3."""


class LatticeError(Exception):
    """Base class: a problem with the user's input or environment, stated in one line."""


class ParamError(LatticeError):
    """A scene or parameter value is unknown, of the wrong type or out of range."""


class EnvelopeError(LatticeError):
    """The envelope mesh cannot be used (unreadable, not watertight, no volume...)."""


class DeviceError(LatticeError):
    """The requested Warp device does not exist on this machine."""


class OutputError(LatticeError):
    """An output path cannot be written."""


class CapacityError(LatticeError):
    """A buffer cannot grow to what the run needs."""


class MemoryLimitError(CapacityError):
    """The run would not fit in the device's (or the host's) memory; raised before anything is allocated."""


class CheckpointError(LatticeError):
    """A checkpoint cannot be written, read, or does not belong to this run."""


class RunFailure(LatticeError):
    """A fault detected once the run was under way (a runtime invariant, a buffer that could not grow, an output
    that could not be written): not the user's input. The CLI exits with 3."""


class InvariantError(RunFailure):
    """A runtime invariant failed (a non-finite position or velocity, a node outside the envelope).

    The run stopped at the last state that passed every check; ``result`` holds it (its
    ``iterations`` is that state's iteration) and ``fault`` says what was found where.
    """

    def __init__(self, message: str, result=None, fault: dict | None = None):
        super().__init__(message)
        self.result = result
        self.fault = fault or {}


class SolidError(LatticeError):
    """A solid lattice cannot be made as asked (a radius or a thickness out of range, no envelope to clip to)."""
