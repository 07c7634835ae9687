"""auv-cosim: co-simulation master, scenarios, sweeps, Taguchi tuning and exports of the AUV toolkit.

The one installed package (the repository's orchestrator/ folder); its subpackages
``auv_cosim.models`` (models/: the physics and control laws, pure numpy) and
``auv_cosim.fmus`` (fmus/: the PythonFMU slaves) are installed inside it. Importing it
imports nothing else: the Python API (:mod:`auv_cosim.api`: ``auv_cosim.run``,
``auv_cosim.compare``, ``auv_cosim.load_scenario``, ...) is imported at its first use, and
``python -m auv_cosim`` and the ``auv-cosim`` script start with :mod:`auv_cosim.__main__`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .api import (DEFAULT_FMUS, AuvCosimError, Comparison, EnvelopeResult, Levels, RequestError, RunResult,
                      SweepResult, Tuning, build, compare, envelope, load_scenario, run, scenario_from_dict, scenarios,
                      sweep, trim, tune, tune_levels, validate)

#: The names of :mod:`auv_cosim.api` that ``import auv_cosim`` offers.
__all__ = ["AuvCosimError", "RequestError", "DEFAULT_FMUS", "scenarios", "load_scenario", "scenario_from_dict",
           "run", "compare", "sweep", "tune", "tune_levels", "envelope", "trim", "build", "validate",
           "RunResult", "Comparison", "SweepResult", "Tuning", "Levels", "EnvelopeResult"]


def __getattr__(name: str) -> Any:
    """The API's names, imported at their first use (``import auv_cosim`` stays cheap)."""
    if name in __all__:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
