"""The plant kernel's written-out forms (auv_cosim.models.kernels.plant_forms): each shipped structure
has one, the checked-in module is the generator's output, and a step through a form is the
reference's step to the bit also where sums are zero (the sign of a zero), with and without
a current, a disturbance and ideal actuators; a model without a form steps through the
general kernel, to the same bits."""
import itertools
import math
import re

import numpy as np
import pytest

from auv_cosim.models import plant
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.kernels import PlantKernel
from auv_cosim.models.kernels import plant_codegen
from auv_cosim.models.kernels.plant import coefficients, is_positive_zero, structure
from auv_cosim.models.parameters import ActuatorParameters, load_vehicle

#: (parameter set, C_A(nu_r)) -> the form its kernel steps with.
SHIPPED = {("flatfish", True): "flatfish", ("flatfish", False): "flatfish",
           ("remus100", False): "remus100", ("remus100", True): "remus100"}


def _bits(values):
    return np.asarray(values, dtype=float).view(np.int64)


def _model(vehicle, with_ca, **changes):
    return VehicleModel.from_parameters(load_vehicle(vehicle).replace(added_mass_coriolis=with_ca, **changes))


def test_the_checked_in_forms_are_the_generators_output():
    assert plant_codegen.OUTPUT.read_text(encoding="utf-8") == plant_codegen.source(), \
        "run python -m auv_cosim.models.kernels.plant_codegen"
    assert plant_codegen.main(["--check"]) == 0


@pytest.mark.parametrize("key", sorted(SHIPPED))
def test_each_shipped_structure_steps_through_its_own_form(key):
    model = _model(*key)
    assert PlantKernel(model).form == SHIPPED[key]
    # another buoyancy, mass and actuators: the same structure, the same form
    other = _model(*key, m=1.3 * model.params.m, actuators=ActuatorParameters(
        thrust_max=50.0, thrust_time_constant=0.0, surface_max=0.3, surface_time_constant=0.0))
    assert PlantKernel(other).form == SHIPPED[key]


def _signed_states(rng, n):
    """States, commands, currents and disturbances drawn from signed zeros and small values,
    so that many sums of the step are exactly zero."""
    pick = (0.0, -0.0) * 6 + (1e-3, -2e-3, 0.4, -0.7, 1.5)
    for _ in range(n):
        x = [rng.choice(pick) for _ in range(15)]
        x[4] = rng.choice((0.0, -0.0, 0.3, -0.2))  # pitch within its limit
        cmd = [rng.choice(pick) * 100.0, rng.choice(pick) * 0.3, rng.choice(pick) * 0.3]
        v_c = None if rng.random() < 0.3 else [rng.choice(pick) for _ in range(3)]
        tau_d = None if rng.random() < 0.3 else [rng.choice(pick) * 10.0 for _ in range(6)]
        yield x, cmd, v_c, tau_d


def _reference_step(model, x, cmd, h, v_c, tau_d):
    return plant.step(model, np.array(x), np.array(cmd), h, None if v_c is None else np.array(v_c),
                      None if tau_d is None else np.array(tau_d))


@pytest.mark.parametrize("key", sorted(SHIPPED))
@pytest.mark.parametrize("ideal", (False, True))
def test_a_form_is_the_reference_to_the_bit_at_states_with_zero_sums(key, ideal):
    model = _model(*key)
    if ideal:
        act = model.params.actuators
        model = _model(*key, actuators=ActuatorParameters(thrust_max=act.thrust_max, thrust_time_constant=0.0,
                                                          surface_max=act.surface_max, surface_time_constant=0.0))
    kernel = PlantKernel(model)
    assert kernel.form == SHIPPED[key]
    rng = np.random.default_rng(sorted(SHIPPED).index(key))
    zeros = 0
    for x, cmd, v_c, tau_d in _signed_states(rng, 400):
        ref = _reference_step(model, x, cmd, 0.01, v_c, tau_d)
        got = kernel.step(x, cmd, 0.01, v_c, tau_d)
        assert (_bits(got) == _bits(ref)).all(), (x, cmd, v_c, tau_d, got, ref.tolist())
        zeros += int(np.sum(ref == 0.0))
    assert zeros > 400  # the draw reaches zero results


def test_a_model_of_another_structure_steps_through_the_general_kernel_to_the_same_bits():
    model = _model("flatfish", True, products={"Y_uv": -12.5, "N_uv": 3.0})
    assert structure(model) != structure(_model("flatfish", True))
    kernel = PlantKernel(model)
    assert kernel.form is None
    rng = np.random.default_rng(5)
    for x, cmd, v_c, tau_d in _signed_states(rng, 200):
        assert (_bits(kernel.step(x, cmd, 0.01, v_c, tau_d))
                == _bits(_reference_step(model, x, cmd, 0.01, v_c, tau_d))).all()


def test_a_negative_zero_coefficient_keeps_its_product():
    """A form leaves a product out only where its coefficient is +0.0: 0.0 * x and -0.0 * x differ
    in sign, so a model with -0.0 where the form drops a term does not fit it."""
    assert is_positive_zero(0.0) and not is_positive_zero(-0.0) and not is_positive_zero(1e-300)
    model = _model("flatfish", True)
    table = coefficients(model)
    zero = next(i for i, v in enumerate(table["M_inv"]) if is_positive_zero(v))
    m_inv = list(model.kernel.M_inv)
    m_inv[zero] = -0.0
    from dataclasses import replace
    signed = replace(model, kernel=replace(model.kernel, M_inv=tuple(m_inv)))
    kernel = PlantKernel(signed)
    assert kernel.form is None
    x = [0.0] * 15
    x[6] = 1.0
    for v_c, tau_d in itertools.product((None, [0.0, 0.0, 0.0]), (None, [0.0] * 6)):
        ref = plant.step(signed, np.array(x), np.zeros(3), 0.01, None if v_c is None else np.zeros(3),
                         None if tau_d is None else np.zeros(6))
        assert (_bits(kernel.step(x, [0.0, 0.0, 0.0], 0.01, v_c, tau_d)) == _bits(ref)).all()


@pytest.mark.parametrize("key", sorted(SHIPPED))
def test_a_form_refuses_what_the_reference_refuses_with_its_message(key):
    model = _model(*key)
    kernel = PlantKernel(model)
    assert kernel.form == SHIPPED[key]
    x = [0.0] * 15
    x[6] = 1.0
    x[4] = math.radians(89.5)
    with pytest.raises(ValueError, match="pitch theta"):
        kernel.step(x, [0.0, 0.0, 0.0], 0.01)
    x[4] = 0.0
    big = [model.params.actuators.thrust_max, 0.4, 0.4]
    refused = 0
    for h in (1e300, 1e100, 1e30, 1e15, 1e8, 1e4, 100.0):  # long steps leave the domain: as the reference does
        try:
            with np.errstate(all="ignore"):
                ref = _reference_step(model, x, big, h, [0.5, 0.2, 0.0], None)
        except ValueError as exc:
            refused += 1
            with pytest.raises(ValueError, match=f"^{re.escape(str(exc))}$"):
                kernel.step(x, big, h, [0.5, 0.2, 0.0], None)
        else:
            assert (_bits(kernel.step(x, big, h, [0.5, 0.2, 0.0], None)) == _bits(ref)).all()
    assert refused >= 3


def _run_chain(terms, values):
    """Evaluate the code _Writer.chain writes for ``s = terms`` with the names bound to values."""
    writer = plant_codegen._Writer({})
    writer.chain(0, "s", terms)
    scope = dict(values)
    exec("\n".join(writer.lines), {"copysign": math.copysign}, scope)  # the generator's own output, in a test only
    return scope["s"], writer.lines


def test_a_sum_with_products_left_out_is_the_full_sum_to_the_bit_also_where_it_is_zero():
    terms = [("+", None, "x0"), ("+", "a", "x1"), ("+", None, "x2"), ("-", "b", "x3")]
    zeros = (0.0, -0.0)
    seen_signs = set()
    for x0, x1, x2, x3, a, b in itertools.product(zeros + (2.0,), zeros, zeros + (-1.0,), zeros, (1.5, -0.5),
                                                  (2.0, -0.0)):
        values = {"x0": x0, "x1": x1, "x2": x2, "x3": x3, "a": a, "b": b}
        got, lines = _run_chain(terms, values)
        full = 0.0 * x0 + a * x1 + 0.0 * x2 - b * x3
        assert math.copysign(1.0, got) == math.copysign(1.0, full) and got == full, (values, lines)
        if full == 0.0:
            seen_signs.add(math.copysign(1.0, full))
    assert seen_signs == {1.0, -1.0}  # both signs of zero were met
    assert len(lines) == 3  # the short sum, the test for zero, the full sum
    _, lines = _run_chain([("+", "a", "x1"), ("+", "b", "x2")], {"a": 1.0, "b": 1.0, "x1": 1.0, "x2": 1.0})
    assert lines == ["s = a * x1 + b * x2"]  # nothing left out, no test


def test_a_shortened_sum_is_the_full_sum_to_the_bit_with_cancellations_and_signed_zeros():
    """Random sums of up to six terms, some left out (a +0.0 coefficient), the others with
    coefficients and values among signed zeros and numbers that cancel exactly."""
    rng = np.random.default_rng(5)
    values_pool, coefficients = (0.0, -0.0, 1.0, -1.0, 2.0, 0.5), (1.0, -1.0, 2.0, -0.0, 0.5)
    zero_signs = set()
    for trial in range(4000):
        n = int(rng.integers(2, 7))
        terms, values, full = [], {}, None
        for k in range(n):
            op = "+" if k == 0 or rng.random() < 0.5 else "-"
            x = float(rng.choice(values_pool))
            values[f"x{k}"] = x
            if rng.random() < 0.4:
                terms.append((op, None, f"x{k}"))
                term = 0.0 * x
            else:
                c = float(rng.choice(coefficients))
                values[f"c{k}"] = c
                terms.append((op, f"c{k}", f"x{k}"))
                term = c * x
            full = (term if op == "+" else -term) if full is None else (full + term if op == "+" else full - term)
        got, lines = _run_chain(terms, values)
        assert math.copysign(1.0, got) == math.copysign(1.0, full) and got == full, (terms, values, lines)
        if full == 0.0:
            zero_signs.add(math.copysign(1.0, full))
    assert zero_signs == {1.0, -1.0}


@pytest.mark.parametrize("key", sorted(SHIPPED))
def test_a_form_ends_as_the_reference_on_states_far_outside_the_domain(key):
    """Huge velocities and steps: infinities inside the step, where the reference's 0.0 * inf is
    nan and a form's left-out product is not there; the outcome (state bits or message) is the
    reference's."""
    model = _model(*key)
    kernel = PlantKernel(model)
    rng = np.random.default_rng(11)
    outcomes = []
    for trial in range(300):
        x = (rng.standard_normal(15) * 10.0 ** rng.integers(0, 160, 15)).tolist()
        x[3:6] = rng.uniform(-1.5, 1.5, 3).tolist()
        h = float(10.0 ** rng.uniform(-3.0, 30.0))
        cmd = rng.uniform(-1.0, 1.0, 3).tolist()
        v_c = [0.5, 0.2, 0.0] if trial % 2 else None
        try:
            with np.errstate(all="ignore"):
                ref = _reference_step(model, x, cmd, h, v_c, None)
        except ValueError as exc:
            outcomes.append(str(exc).split(":")[0])
            with pytest.raises(ValueError, match=f"^{re.escape(str(exc))}$"):
                kernel.step(x, cmd, h, v_c, None)
        else:
            assert (_bits(kernel.step(x, cmd, h, v_c, None)) == _bits(ref)).all()
    assert {"math domain error", "Euler-angle kinematics"} <= set(outcomes)
