"""Physics and control laws of an under-actuated AUV (Santhakumar & Asokan), pure numpy.

Modules: ``parameters`` (vehicle data files), ``kinematics`` (J(eta), eq. 3-5),
``dynamics`` (6-DOF model, eq. 1-2, 6-8), ``actuators``, ``integrator`` (RK4),
``plant`` (the vehicle integrated over a step), ``current`` (eq. 30-31, disturbances),
``trajectory`` (reference paths), ``guidance`` (LOS guidance and its reference filter),
``control`` (MBC, PID, SMC: eq. 13, 28, 29), ``roll`` (zero dynamics, eq. 24-27) and
``kernels`` (the per-step computations in plain Python floats, checked against the matrix
forms above; compiled where an FMU build compiled them, see ``compiled``). Nothing here
imports FMI.
"""
from pathlib import Path as _Path

from .compiled import use_compiled

use_compiled(f"{__name__}.kernels", _Path(__file__).resolve().parent / "kernels")
