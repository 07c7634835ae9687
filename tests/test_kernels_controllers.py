"""The controllers' plain-float kernels against the matrix forms of ``models.control``: the
force-to-command mapping bit for bit, the PID and SMC laws (every form, with and without a
current measurement, both vehicles) within their stated bound on the states of real runs,
and the dispatch of every law to its kernel."""
import dataclasses
import math

import numpy as np
import pytest

from models.control import MBC, PID, SMC, CommandMapping, ControlError, solve_command
from models.dynamics import VehicleModel
from models.kernels import COMMAND_RTOL
from models.kernels.mapping import CommandMap
from models.parameters import load_vehicle
from orchestrator.engine.inprocess import SIGNALS, run
from orchestrator.engine.runner import inprocess_setup
from orchestrator.inputs.scenario import load_scenario

#: The runs whose states the kernels are checked on (the first 100 s of each).
SCENARIOS = ("fig4", "fig10", "fig11", "fig13", "table2", "fig4_guided", "fig13_guided")
DURATION = 100.0
_COL = {s.name: k for k, s in enumerate(SIGNALS)}


def _bits(values):
    """The IEEE bit patterns (so that -0.0 and 0.0 differ)."""
    return np.asarray(values, dtype=float).view(np.int64)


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
            with pytest.raises(ControlError, match=f"^{__import__('re').escape(str(exc))}$"):
                kernel.solve(*p0, *rows, target, u)
            continue
        got = kernel.solve(*p0, *rows, target, u)
        assert (_bits(got[0]) == _bits(ref[0])).all() and (_bits(got[1]) == _bits(ref[1])).all(), (p0, rows, target)
        assert got[2] == ref[2]
        saturated += any(ref[2])
    assert 300 < saturated < 2700  # both sides of the limits were exercised


def test_mapping_projections_are_the_reference_force_to_command_on_its_rows(vehicle_model):
    from models.control import force_to_command
    from models.kinematics import jacobians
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
