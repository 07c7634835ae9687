"""OwnPD: a user's own tracking controller for the flat-fish AUV, as an FMI 2.0
co-simulation FMU written with PythonFMU alone.

It does not import auv-cosim: a controller only has to declare the variables of the
controller interface, and the co-simulation connects every input to the output of the same
name in another component. This one reads

    eta.x, eta.theta, eta.psi            measured position (m) and attitude (rad), earth frame
    eta_dot.x, eta_dot.theta, eta_dot.psi  their time derivatives (m/s, rad/s)
    nu.u                                 measured surge speed (m/s)
    ref.x, ref.theta, ref.psi            the reference of the actuated states (m, rad)
    ref_dot.x, ref_dot.theta, ref_dot.psi  its time derivative (m/s, rad/s)

and writes

    cmd.thrust (N), cmd.stern (rad), cmd.rudder (rad)

all in SI units (PythonFMU declares no units; the co-simulation takes an input or output
without a unit to be in the unit of the variable it connects to).

The law: three decoupled PD loops on the actuated states x, theta and psi.

    thrust = drag * ref_dot.x |ref_dot.x|  +  K_P.x e_x  +  K_D.x e_x_dot
    M      = K_P.theta e_theta + K_D.theta e_theta_dot      (the pitch moment asked for, N m)
    N      = K_P.psi   e_psi   + K_D.psi   e_psi_dot        (the yaw moment asked for, N m)

with e = ref - measured (e_psi wrapped into (-pi, pi]). The moments are turned into fin
angles through a linearised fin map, M = fin.M_stern u_e |u_e| stern and N = fin.N_rudder
u_e |u_e| rudder, with u_e the surge speed floored at fin.speed_floor; then everything is
saturated (thrust within +/- thrust_max, fins within +/- fin_max). The defaults are the flat fish's:
drag 50.8 N s2/m2 (its straight-line surge drag X_u|u| + X_u of Table 3, 1/2 rho L^2
(3.68e-3 + 1.34e-3)), fin.M_stern -78.4 and fin.N_rudder -222.3 N m s2/(rad m2) (M'_ds and
N'_dr of Table 3 times 1/2 rho L^3), limits 1000 N and 25 deg. Nothing else of the vehicle's
model is used: no Coriolis, damping or restoring terms, no feed-forward of the reference's
acceleration, no cross coupling.

Build it with:  pythonfmu build -f own_pd.py
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment

INPUTS = ("eta.x", "eta.theta", "eta.psi", "eta_dot.x", "eta_dot.theta", "eta_dot.psi", "nu.u",
          "ref.x", "ref.theta", "ref.psi", "ref_dot.x", "ref_dot.theta", "ref_dot.psi")
OUTPUTS = ("cmd.thrust", "cmd.stern", "cmd.rudder")
#: Parameters with their defaults (SI units) and what they are.
PARAMETERS = {
    "K_P.x": (1800.0, "surge stiffness, N/m"),
    "K_D.x": (3600.0, "surge damping, N s/m"),
    "K_P.theta": (18000.0, "pitch stiffness, N m/rad"),
    "K_D.theta": (27000.0, "pitch damping, N m s/rad"),
    "K_P.psi": (18000.0, "yaw stiffness, N m/rad"),
    "K_D.psi": (27000.0, "yaw damping, N m s/rad"),
    "drag": (50.8, "surge drag coefficient of the thrust feed-forward, N s2/m2"),
    "fin.M_stern": (-78.4, "pitch moment per stern angle and u|u|, N m s2/(rad m2)"),
    "fin.N_rudder": (-222.3, "yaw moment per rudder angle and u|u|, N m s2/(rad m2)"),
    "fin.speed_floor": (0.3, "the fin map's lowest surge speed, m/s"),
    "thrust_max": (1000.0, "thrust limit, N"),
    "fin_max": (math.radians(25.0), "fin angle limit, rad"),
}


def _wrap(angle):
    """The angle in (-pi, pi]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


def _clip(value, low, high):
    return min(max(value, low), high)


class OwnPD(Fmi2Slave):
    """PD control of x, theta and psi through a linearised fin map (see the module docstring)."""

    author = "an auv-cosim user"
    description = "PD tracking controller of x, theta, psi with a linearised fin map (example)"
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = {}
        for name, (start, text) in PARAMETERS.items():
            self._declare(name, start, Fmi2Causality.parameter, Fmi2Variability.fixed, text)
        for name in INPUTS:
            self._declare(name, 0.0, Fmi2Causality.input, Fmi2Variability.continuous, "SI units")
        for name in OUTPUTS:
            self._declare(name, 0.0, Fmi2Causality.output, Fmi2Variability.continuous, "SI units")

    def _declare(self, name, start, causality, variability, description):
        """A Real variable held in ``self.values`` (PythonFMU's getters and setters, so that
        the dotted names need no attributes)."""
        self.values[name] = start
        self.register_variable(Real(name, causality=causality, variability=variability, description=description,
                                    getter=lambda: self.values[name],
                                    setter=lambda value: self.values.__setitem__(name, value)))

    def exit_initialization_mode(self):
        self._command()  # the first command, from the initial measurement

    def do_step(self, current_time, step_size):
        self._command()  # the inputs are those at the end of the step
        return True

    def _command(self):
        v = self.values
        e_x = v["ref.x"] - v["eta.x"]
        e_x_dot = v["ref_dot.x"] - v["eta_dot.x"]
        e_theta = _wrap(v["ref.theta"] - v["eta.theta"])
        e_theta_dot = v["ref_dot.theta"] - v["eta_dot.theta"]
        e_psi = _wrap(v["ref.psi"] - v["eta.psi"])
        e_psi_dot = v["ref_dot.psi"] - v["eta_dot.psi"]
        u_ref = v["ref_dot.x"]
        thrust = v["drag"] * u_ref * abs(u_ref) + v["K_P.x"] * e_x + v["K_D.x"] * e_x_dot
        pitch_moment = v["K_P.theta"] * e_theta + v["K_D.theta"] * e_theta_dot
        yaw_moment = v["K_P.psi"] * e_psi + v["K_D.psi"] * e_psi_dot
        u = max(v["nu.u"], v["fin.speed_floor"])
        fin_max = v["fin_max"]
        v["cmd.thrust"] = _clip(thrust, -v["thrust_max"], v["thrust_max"])
        v["cmd.stern"] = _clip(pitch_moment / (v["fin.M_stern"] * u * u), -fin_max, fin_max)
        v["cmd.rudder"] = _clip(yaw_moment / (v["fin.N_rudder"] * u * u), -fin_max, fin_max)
