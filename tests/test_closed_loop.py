"""The in-process closed loop on the paper's Fig. 4 trajectory (design §6-7)."""
import math

import numpy as np
import pytest

from auv_cosim.models.control import MBC, PID, SMC
from auv_cosim.models.current import CurrentParameters
from auv_cosim.models.trajectory import get_trajectory
from auv_cosim.engine.inprocess import STEP_SIZE, LoopSetup, run
from auv_cosim.report.metrics import ATTITUDE_LIMIT, POSITION_LIMIT, summarize, tracking_errors


def test_time_grid_is_the_step_index_times_h(fig4_runs):
    t = fig4_runs["mbc"].series["time"]
    assert t.size == 20001
    np.testing.assert_array_equal(t, np.arange(20001) * STEP_SIZE)


def test_mbc_stays_within_the_table2_limits_at_cruise(fig4_runs):
    result = fig4_runs["mbc"]
    assert result.failure is None
    series = result.series
    cruise = series["ref_dot.x"] > 1.0
    errors = tracking_errors(series)
    for dof in ("x", "y", "z"):
        assert np.max(np.abs(errors[dof][cruise])) <= POSITION_LIMIT, dof
    for dof in ("phi", "theta", "psi"):
        assert np.max(np.abs(errors[dof][cruise])) <= ATTITUDE_LIMIT, dof
    summary = summarize(series)
    assert summary["within_limits"] is True
    # surge is tracked far inside the limit (measured 0.02 m)
    assert summary["window_metrics"]["x"]["max_abs"] < 0.1


def test_paper_pid_and_smc_gains_are_run_and_reported(fig4_runs):
    # Measured: with the paper's gains the PID and the SMC in the paper's literal block form
    # leave the Table 2 limits on fig4 in the 6-DOF plant: the yaw loop (stiffness ~250-570
    # N m/rad against a directionally unstable sway-yaw mode, eigenvalue +0.055 1/s at
    # 1.5 m/s, and for the block SMC ~3,100 N m/rad of positive feedback) oscillates with
    # growing amplitude and the vehicle turns round. The SMC with the full actuated rows (the
    # default form) keeps the same gains within the limits. Nothing is retuned here.
    summaries = {name: summarize(r.series) for name, r in fig4_runs.items()}
    for name in ("pid", "smc_paper"):
        assert fig4_runs[name].failure is None
        assert summaries[name]["within_limits"] is False and summaries[name]["diverged"] is True
        assert summaries[name]["window_metrics"]["psi"]["max_abs"] > math.radians(90)
    assert summaries["smc"]["within_limits"] is True and summaries["smc"]["diverged"] is False
    assert summaries["mbc"]["total_sae"] < min(summaries[n]["total_sae"] for n in ("pid", "smc", "smc_paper"))


def test_recorded_commands_stay_within_the_actuator_limits(fig4_runs, model):
    act = model.params.actuators
    for result in fig4_runs.values():
        s = result.series
        assert np.max(np.abs(s["cmd.thrust"])) <= act.thrust_max
        assert np.max(np.abs(s["act.stern"])) <= act.surface_max + 1e-12
        assert np.max(np.abs(s["act.rudder"])) <= act.surface_max + 1e-12


def test_same_seed_gives_identical_runs_and_another_seed_does_not(model):
    traj = get_trajectory("depth")
    def once(seed):
        setup = LoopSetup(plant=model, controller=MBC(model=model), trajectory=traj, duration=10.0,
                          current=CurrentParameters(V_c=0.5, force_amplitude=50, moment_amplitude=50,
                                                    seed=seed))
        return run(setup).series.data
    a, b, c = once(7), once(7), once(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_failing_plant_stops_the_run_and_keeps_the_record(model):
    # start pitched at 88.5 deg, rising: the Euler-angle singularity is reached within the run
    setup = LoopSetup(plant=model, controller=PID(model=model), trajectory=get_trajectory("fig4"),
                      eta0=(0, 0, 0, 0, math.radians(88.5), 0), nu0=(0, 0, 0, 0, 0.5, 0), duration=5.0)
    result = run(setup)
    assert result.failure is not None
    assert "singular" in result.failure.message and "pitch theta" in result.failure.message
    assert 0 < result.failure.time < 1.0
    assert result.series.rows == result.steps_done + 1
    assert np.all(np.isfinite(result.series.data))


def test_bad_duration_is_refused(model):
    from auv_cosim.models.errors import ParameterError
    setup = LoopSetup(plant=model, controller=MBC(model=model), trajectory=get_trajectory("fig4"),
                      duration=1.005)
    with pytest.raises(ParameterError, match="not a whole number"):
        run(setup)
    with pytest.raises(ParameterError, match="duration = -1:"):
        run(LoopSetup(plant=model, controller=MBC(model=model), trajectory=get_trajectory("fig4"),
                      duration=-1.0))


def test_fig10_limit_cycle_and_the_bandwidth_scaling_remedy(model):
    # fig10 (initial errors): with the paper's gains the saturated yaw loop oscillates
    # (+/-16 deg in the first minute, growing to divergence later); scaling each axis'
    # bandwidth to its actuator's authority makes it converge.
    import dataclasses
    from auv_cosim.engine.runner import inprocess_setup
    from auv_cosim.inputs.scenario import load_scenario
    base = dataclasses.replace(inprocess_setup(load_scenario("fig10")), duration=60.0)
    worst = {}
    for scaling in (False, True):
        setup = dataclasses.replace(base, controller=MBC(model=model, bandwidth_scaling=scaling))
        s = run(setup).series
        late = s["time"] >= 30.0
        worst[scaling] = math.degrees(np.max(np.abs(tracking_errors(s)["psi"][late])))
    assert worst[False] > 10.0   # measured 16 deg
    assert worst[True] < 6.0     # measured 4.5 deg
