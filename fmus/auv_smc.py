"""SMC FMU: the paper's sliding-mode controller (eq. 29)."""
from __future__ import annotations

import dataclasses

from auv_cosim.fmus.controller import COMMON_PARAMETERS, ControllerSlave, gain_vector
from auv_cosim.fmus.support import ACTUATED, Var, vector
from auv_cosim.models.control import SMC as SMCLaw
from auv_cosim.models.control import SMCGains

_G = SMCGains()
_FORM = next(f.default for f in dataclasses.fields(SMCLaw) if f.name == "form")


class SMC(ControllerSlave):
    """Sliding-mode tracking control (Santhakumar & Asokan eq. 29, Slotine-Li form),
    lambda = 0.3, phi = 15, K_s = 120 I, K = 20 I by default."""

    description = "Sliding-mode tracking controller (Santhakumar & Asokan eq. 29)"
    PARAMETERS = (COMMON_PARAMETERS
                  + (Var("lambda", "parameter", "bandwidth of the sliding surface s = e_dot + lambda e",
                         _G.lam, "1/s"),
                     Var("phi", "parameter", "boundary layer thickness of sat(s/phi)", _G.phi),
                     Var("form", "parameter", "rows (full actuated rows, the default) or paper (the eq. 11 "
                         "block literally)", _FORM, type="String"))
                  + vector("K_s", ACTUATED, "parameter", ("N.s/m", "N.m.s/rad", "N.m.s/rad"), "sliding gain",
                           _G.K_s)
                  + vector("K", ACTUATED, "parameter", ("N", "N.m", "N.m"), "saturation gain", _G.K))

    def build_law(self, model, mapping, p):
        gains = SMCGains(lam=float(p["lambda"]), phi=float(p["phi"]), K_s=gain_vector(p, "K_s"),
                         K=gain_vector(p, "K"))
        return SMCLaw(model=model, mapping=mapping, gains=gains, form=p["form"])
