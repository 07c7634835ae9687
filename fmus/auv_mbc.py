"""MBC FMU: the model-based controller of the paper (eq. 13)."""
from __future__ import annotations

from auv_cosim.fmus.controller import COMMON_PARAMETERS, ControllerSlave, gain_vector
from auv_cosim.fmus.support import ACTUATED, Var, vector
from auv_cosim.models.control import MBC as MBCLaw
from auv_cosim.models.control import MBCGains

_G = MBCGains()


class MBC(ControllerSlave):
    """Model-based tracking control (Santhakumar & Asokan eq. 13), K_P = diag(16, 20, 20),
    K_D = diag(4, 2, 10) by default."""

    description = "Model-based tracking controller (Santhakumar & Asokan eq. 13)"
    PARAMETERS = (COMMON_PARAMETERS
                  + vector("K_P", ACTUATED, "parameter", "1/s2", "proportional gain", _G.K_P)
                  + vector("K_D", ACTUATED, "parameter", "1/s", "derivative gain", _G.K_D)
                  + (Var("epsilon", "parameter", "Lyapunov constant of eq. 12: lambda_min(K_D) > epsilon > 0",
                         _G.epsilon, "1/s"),
                     Var("form", "parameter", "paper (eq. 11 block), rows (full actuated rows) or full "
                         "(exact 6-DOF inverse)", "paper", type="String"),
                     Var("damping_velocity", "parameter", "C and D multiply the measured or the desired "
                         "velocity (eq. 13 as printed)", "measured", type="String"),
                     Var("bandwidth_scaling", "parameter", "scale each axis' feedback bandwidth to what its "
                         "actuator can give (a saturation remedy; not in the paper)", False, type="Boolean")))

    def build_law(self, model, mapping, p):
        gains = MBCGains(K_P=gain_vector(p, "K_P"), K_D=gain_vector(p, "K_D"), epsilon=float(p["epsilon"]))
        return MBCLaw(model=model, mapping=mapping, gains=gains, form=p["form"],
                      damping_velocity=p["damping_velocity"], bandwidth_scaling=bool(p["bandwidth_scaling"]))
