"""The controllers' plain-float kernels against the matrix forms of ``auv_cosim.models.control``: the
force-to-command mapping bit for bit, the PID and SMC laws (every form, with and without a
current measurement, both vehicles) within their stated bound on the states of real runs,
and the dispatch of every law to its kernel."""
import dataclasses
import math
import re

import numpy as np
import pytest

from auv_cosim.models.control import MBC, PID, SMC, CommandMapping, ControlError, solve_command
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.kernels import COMMAND_RTOL, MBCKernel, PIDKernel, SMCKernel, controller_kernel
from auv_cosim.models.kernels.mapping import CommandMap
from auv_cosim.models.parameters import load_vehicle
from test_kernels import SCENARIOS, runs  # noqa: F401 (the fixture: in-process runs of the scenarios, 100 s each)
from test_kernels import _bits
from test_kernels import _mbc_inputs as _inputs


@pytest.fixture(scope="module", params=("flatfish", "remus100"))
def vehicle_model(request):
    return VehicleModel.from_parameters(load_vehicle(request.param))


def _random_problem(rng, model):
    """Projected rows of a random actuated P at a random state, and a target that ranges from
    well inside the authority to far beyond it."""
    P = rng.normal(size=(3, 6))
    u = float(rng.choice([rng.uniform(-2.5, 2.5), rng.uniform(-0.2, 0.2)]))
    q = u * abs(u) if abs(u) > 0.3 else 0.09
    p0 = (P @ model.thrust_axis).tolist()
    rows = (q * (P @ model.C_all)).tolist()
    target = (rng.normal(size=3) * 10.0 ** rng.uniform(-2, 4)).tolist()
    return p0, rows, target, u


@pytest.mark.parametrize("recompute", (True, False))
def test_mapping_solve_is_the_reference_to_the_bit(vehicle_model, recompute):
    mapping = CommandMapping(recompute_thrust=recompute)
    kernel = CommandMap(vehicle_model, mapping)
    rng = np.random.default_rng(11)
    saturated = 0
    for _ in range(3000):
        p0, rows, target, u = _random_problem(rng, vehicle_model)
        try:
            ref = solve_command(p0, rows, target, u, mapping, vehicle_model.params.actuators)
        except ControlError as exc:
            with pytest.raises(ControlError, match=f"^{re.escape(str(exc))}$"):
                kernel.solve(*p0, *rows, target, u)
            continue
        got = kernel.solve(*p0, *rows, target, u)
        assert (_bits(got[0]) == _bits(ref[0])).all() and (_bits(got[1]) == _bits(ref[1])).all(), (p0, rows, target)
        assert got[2] == ref[2]
        saturated += any(ref[2])
    assert 300 < saturated < 2700  # both sides of the limits were exercised


def test_mapping_projections_are_the_reference_force_to_command_on_its_rows(vehicle_model):
    from auv_cosim.models.control import force_to_command
    from auv_cosim.models.kinematics import jacobians
    mapping = CommandMapping()
    kernel = CommandMap(vehicle_model, mapping)
    rng = np.random.default_rng(5)
    for n in range(300):
        eta = np.concatenate((rng.normal(size=3), rng.uniform(-0.6, 0.6, size=3)))
        _, Jinv, _ = jacobians(eta, np.zeros(6))
        P = Jinv.T[[0, 4, 5]]
        target = rng.normal(size=3) * 50.0
        u = float(rng.uniform(-2.0, 2.0))
        relative = bool(n % 2)
        ref = force_to_command(vehicle_model, P, target, u, mapping, relative=relative)
        rows = kernel.command_rows(P[0, :3].tolist(), P[1, 3:].tolist(), P[2, 3:].tolist(), target.tolist(), u,
                                   relative)
        full = kernel.command(P.tolist(), target.tolist(), u, relative)
        limits = np.array([vehicle_model.params.actuators.thrust_max] + [vehicle_model.params.actuators.surface_max] * 2)
        for got in (rows, full):  # P C_all in another order than BLAS: to rounding
            assert (np.abs(np.array(got[1]) - ref[1]) <= COMMAND_RTOL * limits).all()
        assert (_bits(rows[1]) == _bits(full[1])).all()  # the zero half of P adds nothing


def test_mapping_refuses_what_the_reference_refuses_with_its_message(model):
    mapping = CommandMapping()
    kernel = CommandMap(model, mapping)
    eye = ((0.0,) * 6, (1.0,) + (0.0,) * 5, (0.0, 1.0) + (0.0,) * 4)
    for p0, rows, target, message in (([0.0, 0.0, 0.0], eye, [1.0, 2.0, 3.0], r"singular at u = 1\.5 m/s"),
                                      ([1e-300, 0.0, 0.0], eye, [1e10, 1.0, 1.0], "singular at u = 1.5")):
        with pytest.raises(ControlError, match=message) as ref:
            solve_command(p0, [list(r) for r in rows], target, 1.5, mapping, model.params.actuators)
        with pytest.raises(ControlError) as got:
            kernel.solve(*p0, *rows, target, 1.5)
        assert str(got.value) == str(ref.value)


# --------------------------------------------------------------------------- PID and SMC

def _laws(model, mapping):
    """Every form of the PID and the SMC, the paper's gains and others (a large K_I, a thin
    boundary layer that the sliding variable leaves)."""
    from auv_cosim.models.control import PIDGains, SMCGains
    yield PID(model=model, mapping=mapping)
    yield PID(model=model, mapping=mapping, gains=PIDGains(K_P=(40.0, 60.0, 30.0), K_I=(5.0, 2.0, 3.0),
                                                           K_D=(80.0, 20.0, 50.0)))
    for form in ("rows", "paper"):
        yield SMC(model=model, mapping=mapping, form=form)
        yield SMC(model=model, mapping=mapping, form=form, gains=SMCGains(lam=0.8, phi=0.05, K_s=(60.0, 30.0, 90.0),
                                                                          K=(5.0, 8.0, 12.0)))


@pytest.mark.parametrize("name", SCENARIOS)
def test_pid_and_smc_kernels_agree_with_the_reference_within_the_bound(runs, name):
    setup, data = runs[name]
    eta, nu, ref, v_c = _inputs(data)
    model = setup.controller.model
    act = model.params.actuators
    limits = np.array([act.thrust_max, act.surface_max, act.surface_max])
    for law in _laws(model, setup.controller.mapping):
        kernel = PIDKernel(law) if isinstance(law, PID) else SMCKernel(law)
        for aware in (False, True):
            worst = 0.0
            z_ref, z_k = law.initial_state(), kernel.initial_state()
            for n in range(0, len(data), 41):
                current = v_c[n] if aware else None
                r = law.command(eta[n], nu[n], ref[0][n], ref[1][n], ref[2][n], z_ref, current)
                k = kernel.command(eta[n].tolist(), nu[n].tolist(), ref[0][n].tolist(), ref[1][n].tolist(),
                                   ref[2][n].tolist(), z_k, None if current is None else current.tolist())
                worst = max(worst, float((np.abs(np.array(k.f) - r.f) / limits).max()))
                at_limit = np.abs(np.abs(r.f_raw) - limits) <= COMMAND_RTOL * limits
                assert ((np.array(k.saturated) == r.saturated) | at_limit).all()
                assert (_bits(k.e) == _bits(r.e)).all()  # the errors: the same operations
                np.testing.assert_allclose(k.e_dot, r.e_dot, rtol=0, atol=1e-12)
                # the integral: the reference's Euler step on the kernel's own errors, bit for bit
                z_next = kernel.advance(z_k, k, 0.41)
                mine = dataclasses.replace(r, e=np.array(k.e))
                assert (_bits(z_next) == _bits(law.advance(np.array(z_k, dtype=float), mine, 0.41))).all()
                z_ref, z_k = law.advance(z_ref, r, 0.41), z_next
            assert worst <= COMMAND_RTOL, (law, aware, worst)


def test_pid_kernel_integral_enters_the_command_as_the_references(model):
    law = PID(model=model)
    kernel = PIDKernel(law)
    args = ([1.0, 2.0, 3.0, 0.01, 0.02, 0.5], [1.5, 0.1, 0.0, 0.01, 0.0, 0.02], [1.2, 0.0, 0.4], [1.5, 0.0, 0.0],
            [0.0, 0.0, 0.0])
    for z in ((0.0, 0.0, 0.0), (50.0, -3.0, 4.0), (-2000.0, 100.0, -900.0)):
        k = kernel.command(*args, z)
        r = law.command(*[np.array(v) for v in args], np.array(z))
        assert (_bits(k.target) == _bits(r.target)).all()
        assert (_bits(k.f) == _bits(r.f)).all()
    assert kernel.command(*args).target == kernel.command(*args, kernel.initial_state()).target


def test_every_controller_kernel_is_dispatched_and_refuses_the_pitch_limit(model):
    for law, kind in ((MBC(model=model), MBCKernel), (PID(model=model), PIDKernel), (SMC(model=model), SMCKernel),
                      (SMC(model=model, form="paper"), SMCKernel)):
        kernel = controller_kernel(law)
        assert type(kernel) is kind and kernel.law is law
        with pytest.raises(ValueError, match="pitch theta"):
            kernel.command([0.0, 0.0, 0.0, 0.0, math.radians(89.5), 0.0], [1.0] + [0.0] * 5, [0.0] * 3, [0.0] * 3,
                           [0.0] * 3, kernel.initial_state())
    assert isinstance(controller_kernel(dataclasses.replace(PID(model=model))), PIDKernel)


# --------------------------------------------------------------------------- MBC bandwidth scaling

@pytest.mark.parametrize("name", ("fig10", "fig13", "fig4_guided", "fig13_guided"))
def test_bandwidth_scale_in_floats_is_the_reference_to_the_bit_where_p_tau_has_one_term(runs, name):
    """The paper's and the rows forms: each axis' authority P_i tau has one non-zero term, so
    the scale is the reference's to the bit; the full form (dense P rows): to rounding."""
    from auv_cosim.models.control import Measurement, _bandwidth_scale
    from auv_cosim.models.dynamics import earth_frame_terms
    from auv_cosim.models.kernels.mbc import BandwidthScale
    setup, data = runs[name]
    eta, nu, ref, v_c = _inputs(data)
    model, mapping = setup.controller.model, setup.controller.mapping
    K_P, K_D = np.array(MBC(model=model).gains.K_P), np.array(MBC(model=model).gains.K_D)
    scale = BandwidthScale(model, CommandMap(model, mapping), K_P.tolist())
    scaled = 0
    for n in range(0, len(data), 53):
        for current in (None, v_c[n]):
            m = Measurement.of(eta[n], nu[n], current)
            e = np.array([ref[0][n][0] - eta[n][0], ref[0][n][1] - eta[n][4], ref[0][n][2] - eta[n][5]])
            e_dot = ref[1][n] - m.eta_dot[[0, 4, 5]]
            terms = earth_frame_terms(model, m.eta, m.nu_r, m.kin)
            JMinv = m.kin[0] @ model.M_inv
            for full, P, G in ((False, terms.J_inv.T[[0, 4, 5]], terms.M_eta[np.ix_([0, 4, 5], [0, 4, 5])]),
                               (True, JMinv[[0, 4, 5]], np.eye(3))):
                for gain in (1.0, 20.0, 400.0):  # the run's feedback and larger ones, that the scaling cuts
                    d, p = gain * K_D * e_dot, gain * K_P * e
                    target = G @ ref[2][n] + G @ (d + p)
                    expected = _bandwidth_scale(model, P, G, target, d, p, m.surge_speed, mapping,
                                                relative=current is not None, omega_n=np.sqrt(K_P))
                    got = scale.alpha(P.tolist(), G.tolist(), target.tolist(), d.tolist(), p.tolist(), m.surge_speed,
                                      current is not None)
                    scaled += bool((expected < 1.0).any())
                    if full:
                        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
                    else:
                        assert (_bits(got) == _bits(expected)).all(), (n, gain, got, expected)
    assert scaled > 200, scaled  # the scaling acted
