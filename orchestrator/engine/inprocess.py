"""The closed loop stepped in-process, without FMI: the reference for the co-simulation.

Timing (the sampled-data loop that the Gauss-Seidel co-simulation reproduces exactly):
at every communication point t_n = n h, with the plant state x_n,

1. the environment gives the current and disturbance held over [t_n, t_n+1];
2. the path reference is evaluated at t_n (time only);
3. the guidance corrects it from the measured eta_n and its state g_n (in path following
   it replaces it by the path reference at the projection of eta_n, with the speed law
   of t_n);
4. the controller computes the command c_n from the measurement (eta_n, nu_n), the
   guided reference of t_n, its state z_n and (if it measures the current) the current
   of step 1;
5. the plant integrates [t_n, t_n+1] with c_n held (RK4); the guidance and controller
   states advance with the errors of t_n.

So each command is computed from the measurement and the reference of the same
instant, and acts at once: no step of delay between measurement and actuation.
Row n of the record holds x_n, the references, the command and the environment of
t_n; the last row (t_N) holds the command the controller would apply next.

The loop is written in the order of the FMU calls (values of t_0 first, as in
Initialization Mode; then per step Vehicle, OceanCurrent, Reference, Guidance,
controller), so that the co-simulation reproduces it to the last bit, in either
coupling scheme. In Jacobi every component steps on the values of t_n, so each
component on a path adds one step of delay: the command acts one step after its
measurement, and the guided reference reaches the controller two steps after the path
reference it corrects.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from auv_cosim.models import plant
from auv_cosim.models.kernels import CurrentKernel, GuidanceKernel, PlantKernel, controller_kernel, floats
from auv_cosim.models.control import TrackingController
from auv_cosim.models.current import CurrentParameters, initial_deviation, make_generator
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.errors import ModelError, ParameterError, number_text
from auv_cosim.models.guidance import Guidance
from auv_cosim.models.trajectory import Trajectory, reference_floats

from .timeseries import Signal, TimeSeries

#: Communication step of the paper and of every run (s).
STEP_SIZE = 0.01

_DOF = ("x", "y", "z", "phi", "theta", "psi")
_VEL = ("u", "v", "w", "p", "q", "r")
_CMD = ("thrust", "stern", "rudder")
_ACT_UNITS = ("N", "rad", "rad")
_LIN_ANG = ("m", "m", "m", "rad", "rad", "rad")
_ACTUATED = ("x", "theta", "psi")
_REF_UNITS = (("m", "rad", "rad"), ("m/s", "rad/s", "rad/s"), ("m/s2", "rad/s2", "rad/s2"))


def _actuated(prefix: str) -> tuple[Signal, ...]:
    return tuple(Signal(f"{prefix}{suffix}.{d}", u) for suffix, units in zip(("", "_dot", "_ddot"), _REF_UNITS)
                 for d, u in zip(_ACTUATED, units))


#: Recorded signals, named as the FMU variables that carry them, in the order of the
#: co-simulation's record (Vehicle, OceanCurrent, Reference, Guidance, controller).
SIGNALS: tuple[Signal, ...] = (
    (Signal("time", "s"),)
    + tuple(Signal(f"eta.{d}", u) for d, u in zip(_DOF, _LIN_ANG))
    + tuple(Signal(f"nu.{v}", u + "/s") for v, u in zip(_VEL, _LIN_ANG))
    + tuple(Signal(f"eta_dot.{d}", u + "/s") for d, u in zip(_DOF, _LIN_ANG))
    + tuple(Signal(f"act.{c}", u) for c, u in zip(_CMD, _ACT_UNITS))
    + tuple(Signal(f"current.{d}", "m/s") for d in ("u", "v", "w"))
    + tuple(Signal(f"disturbance.{d}", u) for d, u in zip("XYZKMN", ("N",) * 3 + ("N.m",) * 3))
    + _actuated("path_ref")
    + tuple(Signal(f"path.{d}", "m") for d in ("x", "y", "z"))
    + _actuated("ref")
    + tuple(Signal(f"track.{d}", "m") for d in ("along", "cross", "vertical"))
    + tuple(Signal(f"los.{d}", "rad") for d in ("theta", "psi"))
    + (Signal("track.lag", "m"),)
    + tuple(Signal(f"point.{d}", u) for d, u in zip(("x", "y", "z", "theta", "psi"), ("m",) * 3 + ("rad",) * 2))
    + tuple(Signal(f"cmd.{c}", u) for c, u in zip(_CMD, _ACT_UNITS))
    + tuple(Signal(f"saturation.{c}", "") for c in _CMD)
)


@dataclass(frozen=True)
class Failure:
    """Why a run stopped early: the component, the time and the message."""

    component: str
    time: float
    message: str

    def __str__(self) -> str:
        return f"{self.component} failed at t = {self.time:.2f} s: {self.message}"


@dataclass(frozen=True, eq=False)
class LoopSetup:
    """Everything one closed-loop run needs."""

    plant: VehicleModel
    controller: TrackingController
    trajectory: Trajectory
    guidance: Guidance = field(default_factory=Guidance)
    current: CurrentParameters = field(default_factory=CurrentParameters)
    current_aware: bool = False            #: the controller measures the current
    eta0: tuple[float, ...] = (0.0,) * 6   #: initial eta (m, rad)
    nu0: tuple[float, ...] = (0.0,) * 6    #: initial nu (m/s, rad/s)
    duration: float | None = None          #: s; default: the trajectory's duration
    step_size: float = STEP_SIZE           #: s

    def steps(self) -> int:
        """Number of communication steps N (duration = N h exactly)."""
        duration = self.trajectory.speed.duration if self.duration is None else self.duration
        if not (math.isfinite(duration) and duration > 0):
            raise ParameterError(f"duration = {number_text(duration)}: must be a positive number of seconds")
        if not (math.isfinite(self.step_size) and self.step_size > 0):
            raise ParameterError(f"step_size = {number_text(self.step_size)}: must be positive")
        n = round(duration / self.step_size)
        if n < 1 or abs(n * self.step_size - duration) > 1e-9 * max(1.0, duration):
            raise ParameterError(f"duration = {number_text(duration)} s is not a whole number of "
                                 f"{self.step_size} s steps")
        return n


@dataclass(frozen=True, eq=False)
class LoopResult:
    """The record of a run, and how it ended."""

    series: TimeSeries
    steps: int                    #: communication steps requested
    steps_done: int               #: steps completed
    wall_s: float                 #: wall-clock time of the loop (s)
    failure: Failure | None = None


COUPLINGS = ("gauss-seidel", "jacobi")


def run(setup: LoopSetup, *, coupling: str = "gauss-seidel", record_every: int = 1,
        progress: Callable[[int, int], None] | None = None, progress_every: int = 500) -> LoopResult:
    """Run the closed loop; a failing component ends the run and is reported, not raised.

    ``coupling="jacobi"`` reproduces the Jacobi co-simulation exactly: every component
    steps on the values of t_n (see the module docstring).
    """
    if coupling not in COUPLINGS:
        raise ParameterError(f"coupling = {coupling!r}: must be one of {', '.join(COUPLINGS)}")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ParameterError(f"record_every = {record_every!r}: must be a positive integer")
    N = setup.steps()
    h = setup.step_size
    gauss_seidel = coupling == "gauss-seidel"
    model, ctrl, traj, guid = setup.plant, setup.controller, setup.trajectory, setup.guidance
    vehicle, law = PlantKernel(model), controller_kernel(ctrl)  # what the FMUs step with
    guide = GuidanceKernel(guid)
    ocean = CurrentKernel(setup.current)
    x = plant.initial_state(np.asarray(setup.eta0, dtype=float), np.asarray(setup.nu0, dtype=float)).tolist()
    p_env = setup.current
    rng = make_generator(p_env)
    series = TimeSeries(SIGNALS, N // record_every + 1)
    row = np.empty(len(SIGNALS))
    failure = None
    done = 0

    def record(t: float) -> None:
        row[0] = t
        row[1:22] = vehicle.outputs(x)
        row[22:31] = env
        row[31:43] = path  # [eta_d, eta_d_dot, eta_d_ddot, p_d]
        row[43:63] = ref  # the Guidance's outputs (auv_cosim.models.kernels.guidance.OUTPUTS)
        row[63:66] = out.f
        row[66:69] = out.saturated
        series.append(row)

    def command(xm, r, e, z):
        return law.command(xm[0:6], xm[6:12], r[0:3], r[3:6], r[6:9], z, e[0:3] if setup.current_aware else None)

    start = time.perf_counter()
    stage = "OceanCurrent"
    try:  # the values of t_0, as the FMUs calculate them in Initialization Mode
        deviation = initial_deviation().tolist()
        draws = ocean.draw(rng)
        env = ocean.environment(deviation, draws, 0.0)  # [v_c_e (3), tau_d (6)]
        stage = "Reference"
        path = reference_floats(traj, 0.0)
        stage = "Guidance"
        g, ref = guide.start(x[0:6], path, env[0:3], 0.0)
        stage = ctrl.name.upper()
        z = law.initial_state()
        out = command(x, ref, env, z)
    except ModelError as exc:
        failure = Failure(stage, 0.0, str(exc))
    if failure is None:
        record(0.0)
        for n in range(N):
            t_next = (n + 1) * h
            try:
                stage = "Vehicle"
                x_next = vehicle.step(x, floats(out.f), h, env[0:3], env[3:9])
                stage = "OceanCurrent"
                deviation = ocean.advance(deviation, draws, h)
                draws = ocean.draw(rng)
                env_next = ocean.environment(deviation, draws, t_next)
                stage = "Reference"
                path_next = reference_floats(traj, t_next)
                measured, path_seen, env_seen = (x_next, path_next, env_next) if gauss_seidel else (x, path, env)
                stage = "Guidance"
                g, ref_next = guide.step(g, ref, h, measured[0:6], path_seen, env_seen[0:3], t_next)
                stage = ctrl.name.upper()
                z = law.advance(z, out, h)
                out = command(measured, ref_next if gauss_seidel else ref, env_seen, z)
            except ModelError as exc:
                failure = Failure(stage, n * h, str(exc))
                break
            x, env, path, ref = x_next, env_next, path_next, ref_next
            done = n + 1
            if done % record_every == 0:
                record(t_next)
            if progress is not None and done % progress_every == 0:
                progress(done, N)
    wall = time.perf_counter() - start
    if progress is not None and failure is None:
        progress(N, N)
    return LoopResult(series=series, steps=N, steps_done=done, wall_s=wall, failure=failure)
