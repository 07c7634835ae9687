"""Plain-float kernels of the per-step computations: the same laws as the matrix forms of
``models`` (the documented reference), written out in Python floats for speed, one module
per law. The Vehicle and controller FMUs and the in-process loop all step through them,
so that co-simulation and in-process runs stay identical.

``plant``: the plant's derivative, RK4 step and outputs (bit-identical to
:func:`auv_cosim.models.plant.step`); ``mbc``, ``pid``, ``smc``: the three control laws, every form
(to rounding, see :data:`auv_cosim.models.kernels.mbc.COMMAND_RTOL`), on the shared ``actuated``
(the earth-frame terms of the actuated rows) and ``mapping`` (the force-to-command mapping,
bit-identical to :func:`auv_cosim.models.control.solve_command`); ``current``: the current and the
white disturbances (bit-identical to :mod:`auv_cosim.models.current`). A law without a kernel runs
its reference through :class:`ReferenceLaw`, which has the kernels' interface.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..control import MBC, PID, SMC, TrackingController
from .current import CurrentKernel
from .guidance import GuidanceKernel
from .mbc import COMMAND_RTOL, KernelOutput, MBCKernel
from .pid import PIDKernel
from .plant import ETA_DOT_ULPS, PlantKernel
from .smc import SMCKernel


def _array(values: Sequence[float] | None) -> np.ndarray | None:
    return None if values is None else np.asarray(values, dtype=float)


class ReferenceLaw:
    """A control law without a kernel, behind the kernels' interface: its own ``command``
    on arrays made from the sequences it is given (the same values)."""

    __slots__ = ("law",)

    def __init__(self, law: TrackingController) -> None:
        self.law = law

    def initial_state(self) -> np.ndarray:
        return self.law.initial_state()

    def advance(self, state: np.ndarray, output: Any, h: float) -> np.ndarray:
        return self.law.advance(state, output, h)

    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: np.ndarray | None = None,
                v_c: Sequence[float] | None = None) -> Any:
        return self.law.command(_array(eta), _array(nu), _array(eta_d), _array(eta_d_dot), _array(eta_d_ddot),
                                state, _array(v_c))


#: The kernel of each control law.
_KERNELS: tuple[tuple[type[TrackingController], type], ...] = ((MBC, MBCKernel), (PID, PIDKernel), (SMC, SMCKernel))


def controller_kernel(law: TrackingController) -> MBCKernel | PIDKernel | SMCKernel | ReferenceLaw:
    """The kernel of a control law (its reference behind the same interface where it has none)."""
    for cls, kernel in _KERNELS:
        if type(law) is cls:
            return kernel(law)
    return ReferenceLaw(law)


def floats(values: Any) -> list[float]:
    """A sequence of numbers as a list of Python floats (a kernel's arguments)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


__all__ = ["COMMAND_RTOL", "ETA_DOT_ULPS", "CurrentKernel", "KernelOutput", "MBCKernel", "PIDKernel", "PlantKernel",
           "ReferenceLaw", "SMCKernel", "controller_kernel", "floats"]
