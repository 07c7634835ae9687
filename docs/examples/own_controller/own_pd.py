"""OwnPD: a user's own tracking controller for the flat-fish AUV, as an FMI 2.0
co-simulation FMU written with PythonFMU alone.

It does not import auv-cosim: a controller only has to declare the variables of the
controller interface, and the co-simulation connects every input to the output of the
same name in another component (here: the Vehicle's eta.*, eta_dot.*, nu.u and the
Guidance's ref.*, ref_dot.*). Its outputs cmd.thrust, cmd.stern and cmd.rudder drive the
Vehicle. Everything is in SI units (m, rad, s, N); PythonFMU declares no units, and the
co-simulation takes a variable without a unit to be in the unit of the one it connects to.

The law: three decoupled PD loops on the actuated states x, theta and psi,

    thrust = drag * U |U| + K_P.x e_x + K_D.x e_x_dot           (U = ref_dot.x)
    M      = K_P.theta e_theta + K_D.theta e_theta_dot          (pitch moment asked for, N m)
    N      = K_P.psi e_psi + K_D.psi e_psi_dot                  (yaw moment asked for, N m)

with e = ref - measured (angle errors wrapped into (-pi, pi]) and e_dot = ref_dot - eta_dot.
A linearised fin map turns the moments into fin angles, M = fin.M_stern u_e^2 stern and
N = fin.N_rudder u_e^2 rudder, u_e the measured surge speed floored at fin.speed_floor;
then the thrust is limited to +/- thrust_max and the fins to +/- fin_max.

The defaults are the flat fish's: drag 50.8 N s2/m2 (its straight-line surge drag,
X'_u|u| + X'_u of the paper's Table 3 times 1/2 rho L^2 = 10125 kg/m), fin.M_stern -78.4 and
fin.N_rudder -222.3 N m s2/(rad m2) (M'_ds and N'_dr times 1/2 rho L^3 = 45562.5 kg), limits
1000 N and 25 deg. Nothing else of the vehicle's model is used: no Coriolis, damping or
restoring terms, no feed-forward of the reference's acceleration, no cross coupling, no
current.

Build:  pythonfmu build -f own_pd.py        (writes OwnPD.fmu)
Run:    auv-cosim run fig4 --controller-fmu OwnPD.fmu
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment

#: Inputs: name -> description (unit).
INPUTS = {
    "eta.x": "measured north position, m",
    "eta.theta": "measured pitch angle, rad",
    "eta.psi": "measured yaw angle, rad",
    "eta_dot.x": "its rate of change, m/s",
    "eta_dot.theta": "its rate of change, rad/s",
    "eta_dot.psi": "its rate of change, rad/s",
    "nu.u": "measured surge speed, m/s",
    "ref.x": "reference north position, m",
    "ref.theta": "reference pitch angle, rad",
    "ref.psi": "reference yaw angle, rad",
    "ref_dot.x": "its rate of change, m/s",
    "ref_dot.theta": "its rate of change, rad/s",
    "ref_dot.psi": "its rate of change, rad/s",
}
#: Outputs: name -> description (unit).
OUTPUTS = {
    "cmd.thrust": "commanded thrust, N",
    "cmd.stern": "commanded stern-plane angle, rad",
    "cmd.rudder": "commanded rudder angle, rad",
}
#: Parameters: name -> (default, description (unit)).
PARAMETERS = {
    "K_P.x": (1800.0, "surge stiffness, N/m"),
    "K_D.x": (3600.0, "surge damping, N s/m"),
    "K_P.theta": (18000.0, "pitch stiffness, N m/rad"),
    "K_D.theta": (27000.0, "pitch damping, N m s/rad"),
    "K_P.psi": (18000.0, "yaw stiffness, N m/rad"),
    "K_D.psi": (27000.0, "yaw damping, N m s/rad"),
    "drag": (50.8, "surge drag coefficient of the thrust feed-forward, N s2/m2"),
    "fin.M_stern": (-78.4, "pitch moment per stern angle and u^2, N m s2/(rad m2)"),
    "fin.N_rudder": (-222.3, "yaw moment per rudder angle and u^2, N m s2/(rad m2)"),
    "fin.speed_floor": (0.3, "lowest surge speed of the fin map, m/s"),
    "thrust_max": (1000.0, "thrust limit, N"),
    "fin_max": (math.radians(25.0), "fin angle limit, rad"),
}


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
        for name, text in INPUTS.items():
            self._declare(name, 0.0, Fmi2Causality.input, Fmi2Variability.continuous, text)
        for name, text in OUTPUTS.items():
            self._declare(name, 0.0, Fmi2Causality.output, Fmi2Variability.continuous, text)

    def _declare(self, name, start, causality, variability, description):
        """A Real variable kept in ``self.values`` (getter and setter given, so that the
        dotted names need no attributes of the same name)."""
        self.values[name] = start
        self.register_variable(Real(name, causality=causality, variability=variability, description=description,
                                    getter=lambda: self.values[name],
                                    setter=lambda value: self.values.__setitem__(name, value)))

    def exit_initialization_mode(self):
        self._command()  # the first command, from the initial measurement

    def do_step(self, current_time, step_size):
        self._command()  # from the inputs the host set for the end of this step
        return True

    def _command(self):
        self.values.update(zip(OUTPUTS, command(self.values)))


def command(v):
    """The law: (cmd.thrust, cmd.stern, cmd.rudder) in N and rad from the values ``v`` of the
    inputs and parameters by name (a plain function, so that it can be tested on its own)."""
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
    return (_clip(thrust, -v["thrust_max"], v["thrust_max"]),
            _clip(pitch_moment / (v["fin.M_stern"] * u * u), -fin_max, fin_max),
            _clip(yaw_moment / (v["fin.N_rudder"] * u * u), -fin_max, fin_max))


def _wrap(angle):
    """The angle in (-pi, pi]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


def _clip(value, low, high):
    return min(max(value, low), high)
