"""The errors a user can meet. The CLI prints each as one line and exits with 2."""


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
