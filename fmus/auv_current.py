"""OceanCurrent FMU: current velocity and white disturbances (auv_cosim.models.current, design §4)."""
from __future__ import annotations


from auv_cosim.fmus.support import AuvSlave, Var, state_array, vector
from auv_cosim.models import current
from auv_cosim.models.current import CurrentParameters
from auv_cosim.models.kernels import CurrentKernel

_FIELDS = (("V_c", "mean current speed", "m/s"), ("alpha", "angle of attack of the current", "rad"),
           ("beta", "side-slip angle of the current", "rad"),
           ("sigma_V", "stationary std of the Gauss-Markov speed deviation", "m/s"),
           ("sigma_alpha", "stationary std of the alpha deviation", "rad"),
           ("sigma_beta", "stationary std of the beta deviation", "rad"),
           ("time_constant", "Gauss-Markov time constant", "s"),
           ("force_amplitude", "bound of each white disturbance force (uniform)", "N"),
           ("moment_amplitude", "bound of each white disturbance moment (uniform)", "N.m"),
           ("ramp_time", "the current speed ramps in over this time (raised cosine; 0: at once)", "s"))
_DEFAULT = CurrentParameters()


class OceanCurrent(AuvSlave):
    """Earth-frame current (eq. 30-31) with optional Gauss-Markov variation, and white
    body-frame disturbances drawn once per communication step from a seeded generator.

    The output after doStep(t, h) is what acts over [t + h, t + 2h]; the output at the
    start time, drawn at initialisation, acts over the first step.
    """

    description = "Ocean current (Santhakumar & Asokan eq. 30-31) and white disturbance forces"
    PARAMETERS = tuple(Var(name, "parameter", text, getattr(_DEFAULT, name), unit)
                       for name, text, unit in _FIELDS) + (
        Var("seed", "parameter", "seed of the PCG64 random generator", 0, type="Integer"),)
    INPUTS = ()
    FLOAT_INPUTS = True
    OUTPUTS = (vector("current", ("u", "v", "w"), "output", "m/s", "ocean current velocity, earth frame")
               + vector("disturbance", ("X", "Y", "Z"), "output", "N", "disturbance force, body frame")
               + vector("disturbance", ("K", "M", "N"), "output", "N.m", "disturbance moment, body frame"))

    def configure(self, p):
        self.params = CurrentParameters(**{name: float(p[name]) for name, _, _ in _FIELDS},
                                        seed=int(p["seed"]))
        self.kernel = CurrentKernel(self.params)

    _start_time = 0.0  #: s, set by setupExperiment

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def _outputs(self, t):
        return self.kernel.environment(self.deviation, self.draws, t)

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        draws = self.kernel.draw(current.make_generator(self.params))
        return self.kernel.environment(current.initial_deviation().tolist(), draws, self._start_time)

    def start(self, inputs):
        self.rng = current.make_generator(self.params)
        self.deviation = current.initial_deviation().tolist()
        self.draws = self.kernel.draw(self.rng)
        return self._outputs(self._start_time)

    def step(self, t_next, h, inputs):
        self.deviation = self.kernel.advance(self.deviation, self.draws, h)
        self.draws = self.kernel.draw(self.rng)
        return self._outputs(t_next)

    def get_state(self):
        return {"rng": self.rng.bit_generator.state, "deviation": list(self.deviation), "draws": list(self.draws)}

    def set_state(self, state):
        deviation = state_array(state, "deviation", current.initial_deviation().shape)
        draws = state_array(state, "draws", (current.N_DISTURBANCE + current.N_GAUSS_MARKOV,))
        rng = current.make_generator(self.params)
        rng.bit_generator.state = state["rng"]  # raises on a state of another generator
        self.rng, self.deviation, self.draws = rng, deviation.tolist(), draws.tolist()
