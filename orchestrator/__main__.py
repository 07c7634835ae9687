"""``python -m auv_cosim`` and the ``auv-cosim`` console script.

The signals are taken first, before the command line's imports (about a second of numpy,
matplotlib and fmpy), so that a Ctrl-C at any moment gives one line, never a traceback.
"""
from __future__ import annotations


def entry() -> None:
    """Take the signals, then import and run the command line (:func:`auv_cosim.cli.entry`)."""
    from .engine import signals
    signals.install("startup")
    from . import cli
    cli.entry()


if __name__ == "__main__":  # pragma: no cover
    entry()
