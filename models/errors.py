"""Exceptions of the physics library, and the base class of every exception of auv-cosim.

All of the library's are ``ValueError`` subclasses, so that callers (FMU slaves, the
command line) can catch one family and print its message, which always names the
offending item. Every refusal of the toolkit (a bad scenario, name, value or option, an
unusable folder) and every failure to write results derives from :class:`AuvCosimError`
as well: the command line prints the message of one and exits, a script catches that one
class (``auv_cosim.AuvCosimError``).
"""


class AuvCosimError(Exception):
    """Base class of the exceptions that auv-cosim raises with a message of its own: a
    refusal names the item, the value and the rule it breaks (the command line prints it
    as ``auv-cosim: error: MESSAGE``)."""


class ModelError(AuvCosimError, ValueError):
    """Base class of every error raised by ``models``."""


class ParameterError(ModelError):
    """A parameter file or value is missing, malformed or out of range."""


class KinematicSingularityError(ModelError):
    """The Euler-angle kinematics are singular (pitch at +/-90 deg)."""


class NonFiniteError(ModelError):
    """A signal (state, input or command) is NaN or infinite."""


#: Significant digits of a number in a message: enough for any value a user types,
#: few enough to hide binary rounding (math.degrees(math.radians(120)) = 119.99999999999999).
MESSAGE_DIGITS = 12


def number_text(value: object) -> str:
    """A value as a message shows it: a number with up to :data:`MESSAGE_DIGITS`
    significant digits and no numpy wrapper (``120``, ``0``, ``-1``, ``nan``), anything
    else as its repr."""
    import numbers
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    return f"{float(value):.{MESSAGE_DIGITS}g}"
