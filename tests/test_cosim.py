"""The fmpy master against the in-process loop, both coupling schemes, and failures (design §7)."""
import math

import numpy as np
import pytest

from auv_cosim.models.control import MBC, PID
from auv_cosim.models.trajectory import get_trajectory
from auv_cosim.engine.inprocess import LoopSetup, run
from auv_cosim.engine.master import CoSimulation, MasterError, run_system
from auv_cosim.engine.system import Component, SystemDescription, SystemError_, standard_system

STEPS = 20000  # fig4: 200 s at 0.01 s


def _max_difference(a, b):
    names = [n for n in a.names if n in b.index]
    assert len(names) == len(a.names) == len(b.names)
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in names)


@pytest.mark.parametrize("controller", ["mbc", "pid", "smc"])
def test_gauss_seidel_equals_the_in_process_loop_on_fig4(fmu_dir, fig4_runs, controller):
    result = run_system(standard_system(controller), fmu_dir, STEPS)
    assert result.failure is None
    assert result.series.rows == STEPS + 1
    assert _max_difference(fig4_runs[controller].series, result.series) <= 1e-12


def test_jacobi_equals_the_in_process_jacobi_loop(fmu_dir, model):
    steps = 6000
    result = run_system(standard_system("pid"), fmu_dir, steps, coupling="jacobi")
    ref = run(LoopSetup(plant=model, controller=PID(model=model),
                        trajectory=get_trajectory("fig4"), duration=steps * 0.01), coupling="jacobi")
    assert result.failure is None
    assert _max_difference(ref.series, result.series) <= 1e-12


def test_jacobi_command_acts_one_step_after_its_measurement(fmu_dir, model):
    steps = 3000
    s = run_system(standard_system("mbc"), fmu_dir, steps, coupling="jacobi").series
    ctrl = MBC(model=model)
    eta = s.columns("eta.")
    nu = s.columns("nu.")
    ref = [s.columns(p) for p in ("ref.", "ref_dot.", "ref_ddot.")]
    for n in range(0, steps, 97):
        # the command recorded at t_n+1 is the law evaluated at the measurement of t_n
        delayed = ctrl.command(eta[n], nu[n], ref[0][n], ref[1][n], ref[2][n]).f
        np.testing.assert_allclose(s.columns("cmd.")[n + 1], delayed, rtol=1e-12, atol=1e-12)
    # and Gauss-Seidel acts at once: its command at t_n is the law at t_n
    g = run_system(standard_system("mbc"), fmu_dir, 500).series
    n = 321
    at_once = ctrl.command(g.columns("eta.")[n], g.columns("nu.")[n], g.columns("ref.")[n],
                           g.columns("ref_dot.")[n], g.columns("ref_ddot.")[n]).f
    np.testing.assert_allclose(g.columns("cmd.")[n], at_once, rtol=1e-12, atol=1e-12)
    # the delay is visible: the two schemes differ but stay close on this smooth path
    j = s
    diff = np.max(np.abs(g["eta.x"] - j["eta.x"][:501]))
    assert 0 < diff < 0.01


def test_swapping_the_controller_changes_only_its_fmu():
    a, b = standard_system("mbc"), standard_system("smc")
    diff = [(x, y) for x, y in zip(a.components, b.components) if x != y]
    assert diff == [(a.component("controller"), b.component("controller"))]
    assert (a.component("controller").fmu, b.component("controller").fmu) == ("MBC", "SMC")


def test_connections_follow_the_naming_rule(fmu_dir):
    with CoSimulation(standard_system("mbc"), fmu_dir) as sim:
        cons = {(c.source, c.source_variable, c.target) for c in sim.system.connections}
    assert ("vehicle", "eta.theta", "controller") in cons
    assert ("vehicle", "eta.y", "guidance") in cons
    assert ("controller", "cmd.rudder", "vehicle") in cons
    assert ("current", "disturbance.N", "vehicle") in cons
    assert ("current", "current.v", "controller") in cons
    assert ("reference", "path_ref_ddot.psi", "guidance") in cons
    assert ("guidance", "ref_ddot.psi", "controller") in cons
    assert ("current", "current.w", "guidance") in cons
    # every input is fed: vehicle 12, guidance 6 + 9 + 3 + 3, controller 6 + 6 + 9 + 3
    assert len(cons) == 12 + 21 + 24


def test_a_bad_parameter_stops_the_run_at_initialisation_naming_the_fmu(fmu_dir):
    system = standard_system("mbc", controller_parameters={"K_D.psi": 0.01})
    result = run_system(system, fmu_dir, 100)
    assert result.failure is not None
    assert result.failure.component == "controller" and result.failure.time == 0.0
    assert "K_D" in result.failure.message and "0.01" in result.failure.message
    assert result.series.rows == 0


class _NaNInjection(CoSimulation):
    """Replaces the current's speed by NaN before step ``at``, as a faulty FMU would output."""

    at = 250

    def _step(self, t, h):
        if round(t / h) == self.at:
            self.Y[self.offsets["current"]] = float("nan")
        super()._step(t, h)


def test_an_injected_nan_stops_the_run_naming_fmu_time_and_reason(fmu_dir):
    with _NaNInjection(standard_system("mbc"), fmu_dir) as sim:
        result = sim.run(1000)
    f = result.failure
    assert f is not None and f.component == "vehicle"
    assert f.time == pytest.approx(2.5)
    assert "current.u = nan" in f.message
    assert result.steps_done == 250 and result.series.rows == 251
    assert np.all(np.isfinite(result.series.data))


def test_unknown_parameter_and_missing_fmu_are_refused(fmu_dir, tmp_path):
    with pytest.raises(MasterError, match="controller: MBC has no parameter 'K_Q.x'"):
        run_system(standard_system("mbc", controller_parameters={"K_Q.x": 1.0}), fmu_dir, 1)
    with pytest.raises(MasterError, match="parameter trajectory = 4 is not a String"):
        run_system(standard_system("mbc", reference={"trajectory": 4}), fmu_dir, 1)
    with pytest.raises(MasterError, match="not found"):
        run_system(standard_system("mbc"), tmp_path, 1)
    with pytest.raises(SystemError_, match="unknown controller 'lqr'"):
        standard_system("lqr")


def test_a_connection_with_mismatched_units_is_refused(fmu_dir):
    from auv_cosim.engine.system import Connection
    comps = standard_system("mbc").components
    bad = SystemDescription(comps, (Connection("vehicle", "eta.theta", "controller", "eta.x"),))
    with pytest.raises(SystemError_, match=r"\[rad\] -> controller.eta.x \[m\]: units differ"):
        CoSimulation(bad, fmu_dir)


def test_a_connection_name_with_a_newline_is_refused_in_one_line(fmu_dir):
    from auv_cosim.engine.system import Connection
    comps = standard_system("mbc").components
    bad = SystemDescription(comps, (Connection("controller", "\n", "vehicle", "cmd.thrust"),))
    with pytest.raises(SystemError_) as refused:
        CoSimulation(bad, fmu_dir)
    assert str(refused.value) == "connection source 'controller.\\n' is not an output"


def test_a_model_description_is_read_once_per_version_of_the_file(fmu_dir, tmp_path, monkeypatch):
    import os
    import shutil
    from auv_cosim.engine import master
    fmu = tmp_path / "Vehicle.fmu"
    shutil.copyfile(fmu_dir / "Vehicle.fmu", fmu)
    reads = []
    real = master._read_description
    monkeypatch.setattr(master, "_read_description", lambda f, v: reads.append(f) or real(f, v))
    md, first = master.read_variables(fmu)
    first.pop("eta.x")  # the caller's copy
    md_again, second = master.read_variables(fmu)
    assert len(reads) == 1 and md_again is md and "eta.x" in second and second["eta.x"].causality == "output"
    info = os.stat(fmu)
    os.utime(fmu, ns=(info.st_atime_ns, info.st_mtime_ns + 1))  # another version of the file
    master.read_variables(fmu)
    assert len(reads) == 2
