"""Reference FMU: the trajectory as a function of time (auv_cosim.models.trajectory)."""
from __future__ import annotations


from auv_cosim.fmus.support import AuvSlave, Var, actuated_reference, vector
from auv_cosim.models.trajectory import TRAJECTORIES, get_trajectory, reference_floats

class Reference(AuvSlave):
    """Desired path point and the path's own reference of the actuated states (x_d and the
    path-tangent angles theta_p = atan(-z_d'), psi_p = atan(y_d')) with their analytic time
    derivatives; it depends on time only. The output after doStep(t, h) is the value at t + h."""

    description = "Reference trajectory: the desired 3-D path point and the path-tangent reference of x, theta, psi"
    PARAMETERS = (
        Var("trajectory", "parameter", f"shipped trajectory: {', '.join(TRAJECTORIES)}", "fig4", type="String"),
    )
    INPUTS = ()
    FLOAT_INPUTS = True
    OUTPUTS = (actuated_reference("path_ref", "output", "the path's reference of the actuated states")
               + vector("path", ("x", "y", "z"), "output", "m", "desired 3-D path point"))

    def configure(self, p):
        self.traj = get_trajectory(p["trajectory"])

    _start_time = 0.0  #: s, set by setupExperiment

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def _outputs(self, t):
        return reference_floats(self.traj, t)

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        return self._outputs(self._start_time)

    def start(self, inputs):
        return self._outputs(self._start_time)

    def step(self, t_next, h, inputs):
        return self._outputs(t_next)
