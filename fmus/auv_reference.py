"""Reference FMU: trajectory and optional LOS guidance (models.trajectory, SPEC 5)."""
from __future__ import annotations

import numpy as np

from fmus.support import ACTUATED, ETA, ETA_UNITS, AuvSlave, Var, vector
from models.trajectory import LOSGuidance, get_trajectory, guided_reference

_LOS = LOSGuidance()


class Reference(AuvSlave):
    """Desired path point and the reference of the actuated states x, theta, psi with
    their first and second time derivatives; the output after doStep(t, h) is the
    reference at t + h (with guidance, from the eta input)."""

    description = "Reference trajectory of the actuated states (x, theta, psi) and the desired 3-D path"
    INITIAL_DEPENDS_ON_INPUTS = True
    PARAMETERS = (
        Var("trajectory", "parameter", "shipped trajectory: fig4, complex or depth", "fig4", type="String"),
        Var("guidance.enabled", "parameter", "add line-of-sight cross-track corrections", False,
            type="Boolean"),
        Var("guidance.lookahead", "parameter", "LOS look-ahead distance", _LOS.lookahead, "m"),
        Var("guidance.max_correction", "parameter", "limit of each LOS angle correction",
            _LOS.max_correction, "rad"),
    )
    INPUTS = vector("eta", ETA, "input", ETA_UNITS, "measured earth-fixed position and attitude (for guidance)")
    OUTPUTS = (
        vector("ref", ACTUATED, "output", ("m", "rad", "rad"), "reference of the actuated states")
        + vector("ref_dot", ACTUATED, "output", ("m/s", "rad/s", "rad/s"), "first time derivative")
        + vector("ref_ddot", ACTUATED, "output", ("m/s2", "rad/s2", "rad/s2"), "second time derivative")
        + vector("path", ("x", "y", "z"), "output", "m", "desired 3-D path point")
    )

    def configure(self, p):
        self.traj = get_trajectory(p["trajectory"])
        self.guidance = LOSGuidance(enabled=bool(p["guidance.enabled"]),
                                    lookahead=float(p["guidance.lookahead"]),
                                    max_correction=float(p["guidance.max_correction"]))

    _start_time = 0.0  #: s, set by setupExperiment

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def _outputs(self, t, eta):
        r = guided_reference(self.traj, t, eta, self.guidance)
        return np.concatenate((r.eta_d, r.eta_d_dot, r.eta_d_ddot, r.path))

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        return self._outputs(self._start_time, inputs)

    def start(self, inputs):
        return self._outputs(self._start_time, inputs)

    def step(self, t_next, h, inputs):
        return self._outputs(t_next, inputs)
