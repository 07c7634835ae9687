"""PID FMU: the paper's PID controller (eq. 28)."""
from __future__ import annotations

from auv_cosim.fmus.controller import COMMON_PARAMETERS, ControllerSlave, gain_vector
from auv_cosim.fmus.support import ACTUATED, vector
from auv_cosim.models.control import PID as PIDLaw
from auv_cosim.models.control import PIDGains

_G = PIDGains()


class PID(ControllerSlave):
    """PID tracking control (Santhakumar & Asokan eq. 28), K_P = 250 I, K_I = 0.1 I, K_D = 500 I
    by default; the integral is part of the FMU state."""

    description = "PID tracking controller (Santhakumar & Asokan eq. 28)"
    PARAMETERS = (COMMON_PARAMETERS
                  + vector("K_P", ACTUATED, "parameter", ("N/m", "N.m/rad", "N.m/rad"), "proportional gain", _G.K_P)
                  + vector("K_I", ACTUATED, "parameter", ("N/(m.s)", "N.m/(rad.s)", "N.m/(rad.s)"),
                           "integral gain", _G.K_I)
                  + vector("K_D", ACTUATED, "parameter", ("N.s/m", "N.m.s/rad", "N.m.s/rad"), "derivative gain",
                           _G.K_D))

    def build_law(self, model, mapping, p):
        gains = PIDGains(K_P=gain_vector(p, "K_P"), K_I=gain_vector(p, "K_I"), K_D=gain_vector(p, "K_D"))
        return PIDLaw(model=model, mapping=mapping, gains=gains)
