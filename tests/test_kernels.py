"""The plain-float kernels against the matrix forms of ``models`` on the states of real runs:
the plant step and the environment bit for bit, the plant's eta_dot output and the MBC's
command within their stated bounds (every form, both damping velocities, with and without a current measurement,
with and without bandwidth scaling, both vehicles)."""
import dataclasses
import itertools
import math
import re

import numpy as np
import pytest

from auv_cosim.models import plant
from auv_cosim.models.control import MBC
from auv_cosim.models.kernels import COMMAND_RTOL, ETA_DOT_ULPS, MBCKernel, PlantKernel, ReferenceLaw, controller_kernel
from auv_cosim.models.kernels.mbc import KernelOutput
from auv_cosim.models.kinematics import J
from auv_cosim.engine.inprocess import SIGNALS, run
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import load_scenario

#: The runs whose states the kernels are checked on (the first 100 s of each).
SCENARIOS = ("fig4", "fig10", "fig11", "fig13", "table2", "fig4_guided", "fig13_guided")
DURATION = 100.0
_COL = {s.name: k for k, s in enumerate(SIGNALS)}


def _cols(data, *names):
    return data[:, [_COL[n] for n in names]]


def _bits(values):
    """The IEEE bit patterns (so that -0.0 and 0.0 differ)."""
    return np.asarray(values, dtype=float).view(np.int64)


@pytest.fixture(scope="module")
def runs():
    """In-process runs (through the kernels) of the scenarios with their MBC."""
    out = {}
    for name in SCENARIOS:
        scenario = dataclasses.replace(load_scenario(name), duration=DURATION)
        setup = inprocess_setup(scenario)
        result = run(setup)
        assert result.failure is None, result.failure
        out[name] = (setup, result.series.data)
    return out


def _step_inputs(data):
    x = _cols(data, *[f"eta.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")],
              *[f"nu.{c}" for c in "uvwpqr"], "act.thrust", "act.stern", "act.rudder")
    cmd = _cols(data, "cmd.thrust", "cmd.stern", "cmd.rudder")
    v_c = _cols(data, "current.u", "current.v", "current.w")
    tau_d = _cols(data, *[f"disturbance.{c}" for c in "XYZKMN"])
    return x, cmd, v_c, tau_d


@pytest.mark.parametrize("name", SCENARIOS)
def test_plant_kernel_steps_every_state_of_a_run_to_the_bit_of_the_reference(runs, name):
    setup, data = runs[name]
    x, cmd, v_c, tau_d = _step_inputs(data)
    kernel = PlantKernel(setup.plant)
    for n in range(0, len(data) - 1, 3):
        ref = plant.step(setup.plant, x[n], cmd[n], 0.01, v_c[n], tau_d[n])
        assert (_bits(ref) == _bits(x[n + 1])).all(), f"{name}: the run's state at row {n + 1}"
        assert (_bits(kernel.step(x[n].tolist(), cmd[n].tolist(), 0.01, v_c[n].tolist(), tau_d[n].tolist()))
                == _bits(ref)).all(), f"{name}: row {n}"
        if n % 300 == 0:  # without a current and a disturbance, and with sub-steps
            assert (_bits(kernel.step(x[n].tolist(), cmd[n].tolist(), 0.004))
                    == _bits(plant.step(setup.plant, x[n], cmd[n], 0.004))).all()


def test_plant_kernel_refuses_what_the_reference_refuses(model):
    kernel = PlantKernel(model)
    x = plant.initial_state(np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0]))
    for args, message in ((([1.0, math.nan, 0.0], 0.01), r"command\[1\] = nan"),
                          (([1.0, 0.0, 0.0], 0.01, [0.0, math.inf, 0.0]), r"current velocity\[1\] = inf"),
                          (([1.0, 0.0, 0.0], 0.01, None, [0.0] * 5 + [-math.inf]), r"disturbance\[5\] = -inf")):
        with pytest.raises(ValueError, match=message):
            plant.step(model, x, *[None if a is None else np.array(a) if isinstance(a, list) else a for a in args])
        with pytest.raises(ValueError, match=message):
            kernel.step(x.tolist(), *args)
    steep = x.copy()
    steep[4] = math.radians(89.5)
    with pytest.raises(ValueError, match="pitch theta"):
        kernel.step(steep.tolist(), [0.0, 0.0, 0.0], 0.01)
    for h in (1e300, 1e30):  # a state that leaves the domain: the same error either way
        with pytest.raises(ValueError) as ref, np.errstate(all="ignore"):
            plant.step(model, x, np.array([1000.0, 0.4, 0.4]), h)
        with pytest.raises(ValueError, match=f"^{re.escape(str(ref.value))}$"):
            kernel.step(x.tolist(), [1000.0, 0.4, 0.4], h)


@pytest.mark.parametrize("name", ("fig4", "fig13", "fig4_guided"))
def test_eta_dot_output_is_within_its_ulp_bound(runs, name):
    setup, data = runs[name]
    x, *_ = _step_inputs(data)
    eta_dot = _cols(data, *[f"eta_dot.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")])
    kernel = PlantKernel(setup.plant)
    for n in range(0, len(data), 7):
        ref = plant.outputs_eta_dot(x[n])
        terms = np.abs(J(x[n, :6]) * x[n, 6:12]).sum(axis=1)
        assert (np.abs(np.array(kernel.eta_dot(x[n].tolist())) - ref) <= ETA_DOT_ULPS * np.spacing(terms)).all()
        assert (_bits(eta_dot[n]) == _bits(kernel.eta_dot(x[n].tolist()))).all()  # the run records the kernel's


def _mbc_inputs(data):
    eta = _cols(data, *[f"eta.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")])
    nu = _cols(data, *[f"nu.{c}" for c in "uvwpqr"])
    ref = [_cols(data, *[f"ref{s}.{c}" for c in ("x", "theta", "psi")]) for s in ("", "_dot", "_ddot")]
    v_c = _cols(data, "current.u", "current.v", "current.w")
    return eta, nu, ref, v_c


_FORMS = list(itertools.product(("paper", "rows", "full"), ("measured", "desired"), (False, True), (False, True)))


@pytest.mark.parametrize("name", ("fig4", "fig10", "fig13", "fig4_guided"))
def test_mbc_kernel_agrees_with_the_reference_within_its_bound_in_every_form(runs, name):
    setup, data = runs[name]
    eta, nu, ref, v_c = _mbc_inputs(data)
    model = setup.controller.model
    act = model.params.actuators
    limits = np.array([act.thrust_max, act.surface_max, act.surface_max])
    for form, velocity, scaling, aware in _FORMS:
        law = MBC(model=model, mapping=setup.controller.mapping, form=form, damping_velocity=velocity,
                  bandwidth_scaling=scaling)
        kernel = MBCKernel(law)
        worst = 0.0
        for n in range(0, len(data), 97):
            current = v_c[n] if aware else None
            r = law.command(eta[n], nu[n], ref[0][n], ref[1][n], ref[2][n], None, current)
            k = kernel.command(eta[n].tolist(), nu[n].tolist(), ref[0][n].tolist(), ref[1][n].tolist(),
                               ref[2][n].tolist(), None, None if current is None else current.tolist())
            worst = max(worst, float((np.abs(np.array(k.f) - r.f) / limits).max()))
            at_limit = np.abs(np.abs(r.f_raw) - limits) <= COMMAND_RTOL * limits
            assert ((np.array(k.saturated) == r.saturated) | at_limit).all()
            np.testing.assert_allclose(k.e, r.e, rtol=0, atol=1e-12)
            np.testing.assert_allclose(k.e_dot, r.e_dot, rtol=0, atol=1e-12)
        assert worst <= COMMAND_RTOL, (form, velocity, scaling, aware, worst)


def test_the_loop_and_the_fmus_use_the_kernels_and_the_reference_for_a_law_without_one(model):
    from auv_cosim.models.control import PID, SMC
    from auv_cosim.models.kernels import PIDKernel, SMCKernel

    @dataclasses.dataclass(frozen=True, eq=False)
    class Custom(PID):  # a law of its own: no kernel
        pass
    for law, kind in ((MBC(model=model), MBCKernel), (PID(model=model), PIDKernel), (SMC(model=model), SMCKernel)):
        assert isinstance(controller_kernel(law), kind)
    law = Custom(model=model)
    k = controller_kernel(law)
    assert isinstance(k, ReferenceLaw)
    args = ([1.0, 2.0, 3.0, 0.01, 0.02, 0.5], [1.5, 0.1, 0.0, 0.01, 0.0, 0.02], [1.2, 0.0, 0.4],
            [1.5, 0.0, 0.0], [0.0, 0.0, 0.0])
    state = law.initial_state()
    a, b = k.command(*args, state), law.command(*[np.array(v) for v in args], state)
    assert (_bits(a.f) == _bits(b.f)).all()
    assert (_bits(k.advance(state, a, 0.01)) == _bits(law.advance(state, b, 0.01))).all()


def test_kernel_output_has_the_fields_of_the_reference_output():
    from auv_cosim.models.control import ControlOutput
    assert KernelOutput._fields == tuple(f.name for f in dataclasses.fields(ControlOutput))


@pytest.mark.parametrize("name", ("fig11", "fig13", "fig4_guided"))
def test_the_runs_environment_is_the_references_to_the_bit(runs, name):
    from auv_cosim.models import current
    setup, data = runs[name]
    recorded = _cols(data, "current.u", "current.v", "current.w", *[f"disturbance.{c}" for c in "XYZKMN"])
    p = setup.current
    rng, deviation = current.make_generator(p), current.initial_deviation()
    draws = current.draw(rng)
    for n in range(len(data)):
        env = current.environment(p, deviation, draws, n * 0.01)
        assert (_bits(np.concatenate((env.v_c_e, env.tau_d))) == _bits(recorded[n])).all(), f"{name}: row {n}"
        deviation = current.advance(p, deviation, draws, 0.01)
        draws = current.draw(rng)


def test_current_kernel_with_gauss_markov_variation_and_ramp_is_the_reference_to_the_bit():
    from auv_cosim.models import current
    from auv_cosim.models.kernels.current import CurrentKernel
    p = current.CurrentParameters(V_c=0.8, alpha=0.5, beta=-0.4, sigma_V=0.1, sigma_alpha=0.05, sigma_beta=0.05,
                                  time_constant=20.0, force_amplitude=5.0, moment_amplitude=3.0, seed=7,
                                  ramp_time=10.0)
    kernel = CurrentKernel(p)
    rng_ref, rng_k = current.make_generator(p), current.make_generator(p)
    dev_ref, dev_k = current.initial_deviation(), current.initial_deviation().tolist()
    draws_ref, draws_k = current.draw(rng_ref), kernel.draw(rng_k)
    for n in range(3000):
        env = current.environment(p, dev_ref, draws_ref, n * 0.01)
        expected = np.concatenate((env.v_c_e, env.tau_d))
        assert (_bits(expected) == _bits(kernel.environment(dev_k, draws_k, n * 0.01))).all()
        dev_ref, dev_k = current.advance(p, dev_ref, draws_ref, 0.01), kernel.advance(dev_k, draws_k, 0.01)
        assert (_bits(dev_ref) == _bits(dev_k)).all()
        draws_ref, draws_k = current.draw(rng_ref), kernel.draw(rng_k)
