"""Exceptions of the physics library.

All are ``ValueError`` subclasses, so that callers (FMU slaves, the command line)
can catch one family and print its message, which always names the offending item.
"""


class ModelError(ValueError):
    """Base class of every error raised by ``models``."""


class ParameterError(ModelError):
    """A parameter file or value is missing, malformed or out of range."""


class KinematicSingularityError(ModelError):
    """The Euler-angle kinematics are singular (pitch at +/-90 deg)."""


class NonFiniteError(ModelError):
    """A signal (state, input or command) is NaN or infinite."""
