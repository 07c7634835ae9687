"""The guidance kernel (auv_cosim.models.kernels.guidance) against auv_cosim.models.guidance, to the bit: along
the guided runs that ship (the loop steps through the kernel; the reference replays each run
from its record), and for every law, both planes, the feedforward, the ALOS projection and
the saturated filter on the inputs of real runs."""
import dataclasses

import numpy as np
import pytest

from auv_cosim.models.guidance import Guidance, PathReference, PlaneGuidance, ReferenceFilter
from auv_cosim.models.kernels.guidance import OUTPUT_SIZE, GuidanceKernel
from auv_cosim.engine.inprocess import SIGNALS, run
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import load_scenario

GUIDED = ("fig4_guided", "table2_guided", "fig11_guided", "fig13_guided", "servo_rate_guided")
#: The runs whose inputs the variants are checked on: currents across the path (the flatfish and
#: the REMUS), and a path that climbs while it turns (theta_p and psi_p both non-zero) with a current
#: of its own added to its inputs.
INPUTS = ("fig11_guided", "fig13_guided", "fig6_guided")
_ADDED_CURRENT = (0.4, -0.3, 0.1)  # m/s
DURATION = 120.0
H = 0.01
_COL = {s.name: k for k, s in enumerate(SIGNALS)}
_ACT = ("x", "theta", "psi")
_PATH = [f"path_ref{s}.{c}" for s in ("", "_dot", "_ddot") for c in _ACT] + ["path.x", "path.y", "path.z"]
_OUT = [f"ref{s}.{c}" for s in ("", "_dot", "_ddot") for c in _ACT] + ["track.along", "track.cross",
                                                                       "track.vertical", "los.theta", "los.psi"]
_ETA = [f"eta.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
_CURRENT = ["current.u", "current.v", "current.w"]


def _bits(values):
    return np.asarray(values, dtype=float).view(np.int64)


def _cols(data, names):
    return data[:, [_COL[n] for n in names]]


@pytest.fixture(scope="module")
def records():
    """The first DURATION seconds of each guided run, in-process (through the kernels)."""
    out = {}
    for name in dict.fromkeys(GUIDED + INPUTS):
        setup = inprocess_setup(dataclasses.replace(load_scenario(name), duration=DURATION))
        result = run(setup)
        assert result.failure is None, result.failure
        out[name] = (setup, result.series.data)
    return out


def _path(row):
    return PathReference(point=row[9:12], eta_d=row[0:3], eta_d_dot=row[3:6], eta_d_ddot=row[6:9])


def _reference_output(out):
    return np.concatenate((out.eta_d, out.eta_d_dot, out.eta_d_ddot, out.errors, out.corrections))


def _replay(law, eta, path, v_c):
    """The reference law and the kernel stepped side by side over recorded inputs; yields
    (reference evaluation, kernel evaluation, reference state, kernel state) per row."""
    kernel = GuidanceKernel(law)
    state = law.initial_state(_path(path[0]), eta[0], v_c[0])
    k_state = kernel.initial_state(eta[0].tolist(), path[0].tolist(), v_c[0].tolist())
    for n in range(len(eta)):
        out = law.evaluate(state, _path(path[n]), eta[n], v_c[n])
        k_out = kernel.evaluate(k_state, eta[n].tolist(), path[n].tolist(), v_c[n].tolist())
        yield _reference_output(out), k_out, state, k_state
        state, k_state = law.advance(state, out, H), kernel.advance(k_state, k_out, H)


@pytest.mark.parametrize("name", GUIDED)
def test_a_guided_run_records_the_references_guidance_to_the_bit(records, name):
    setup, data = records[name]
    assert setup.guidance.active
    eta, path, v_c, recorded = _cols(data, _ETA), _cols(data, _PATH), _cols(data, _CURRENT), _cols(data, _OUT)
    for n, (ref, k_out, state, k_state) in enumerate(_replay(setup.guidance, eta, path, v_c)):
        assert len(k_out) == OUTPUT_SIZE
        assert (_bits(ref) == _bits(recorded[n])).all(), f"{name}: row {n}"
        assert (_bits(k_out) == _bits(ref)).all(), f"{name}: row {n}"
        assert (_bits(k_state) == _bits(state)).all(), f"{name}: state at row {n}"


_VARIANTS = [
    dict(lateral=PlaneGuidance(law=law_h), vertical=PlaneGuidance(law=law_v, plane="vertical"), current_feedforward=ff)
    for law_h in ("none", "los", "ilos", "alos") for law_v in ("none", "ilos", "alos") for ff in (False, True)
] + [
    # the ALOS projection (a small bound the estimate reaches) and a filter at its rate and acceleration limits
    dict(lateral=PlaneGuidance(law="alos", gamma=0.05, max_estimate=0.01),
         vertical=PlaneGuidance(law="alos", gamma=0.05, max_estimate=0.01, plane="vertical"),
         filter=ReferenceFilter(omega=0.7, zeta=0.8, rate_max=0.002, accel_max=0.001)),
    dict(lateral=PlaneGuidance(law="ilos", sigma=3.0, lookahead=2.0, max_correction=0.05),
         vertical=PlaneGuidance(law="los", lookahead=1.0, plane="vertical"), current_feedforward=True,
         feedforward_min_speed=1.4),
]


@pytest.mark.parametrize("variant", range(len(_VARIANTS)))
def test_every_law_plane_and_feedforward_is_the_reference_to_the_bit_on_the_inputs_of_real_runs(records, variant):
    law = Guidance(**_VARIANTS[variant])
    hits = {"projection": 0, "rate": 0, "accel": 0}
    for name in INPUTS:
        _, data = records[name]
        eta, path, v_c = _cols(data, _ETA)[::3], _cols(data, _PATH)[::3], _cols(data, _CURRENT)[::3]
        if not v_c.any():
            v_c = v_c + np.array(_ADDED_CURRENT)
        for n, (ref, k_out, state, k_state) in enumerate(_replay(law, eta, path, v_c)):
            assert (_bits(k_out) == _bits(ref)).all(), f"{name}: row {n}"
            assert (_bits(k_state) == _bits(state)).all(), f"{name}: state at row {n}"
            hits["projection"] += int(abs(state[0]) >= law.lateral.max_estimate)
            hits["rate"] += int(abs(state[3]) >= law.filter.rate_max)
            hits["accel"] += int(abs(state[4]) >= law.filter.accel_max)
    if variant == len(_VARIANTS) - 2:
        assert min(hits.values()) > 0, hits  # the bounds were reached


def test_an_inactive_guidance_passes_the_path_through_and_keeps_its_state():
    kernel = GuidanceKernel(Guidance())
    path = [10.0, 0.1, -0.2, 1.5, 0.01, 0.02, 0.0, 0.001, 0.002, 10.0, 1.0, 2.0]
    state = kernel.initial_state([9.0, 1.5, 1.0, 0.0, 0.0, 0.0], path)
    out = kernel.evaluate(state, [9.0, 1.5, 1.0, 0.0, 0.0, 0.0], path)
    assert out[0:9] == path[0:9] and out[12:14] == [0.0, 0.0]
    assert kernel.advance(state, out, H) == state and kernel.advance(state, out, H) is not state
