"""`auv-cosim run` and `compare` through the FMUs: files, summary, exit codes (design §7, §11)."""
import json
import subprocess
import sys

import pytest

from auv_cosim.cli import main


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    path.write_text('[scenario]\nname = "short"\ntrajectory = "fig4"\nduration = 30.0\n'
                    '[current]\nV_c = 0.3\nforce_amplitude = 10.0\n')
    return path


def test_run_writes_csv_units_summary_and_plots(fmu_dir, short_scenario, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(short_scenario), "--fmus", str(fmu_dir), "--out", str(out), "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("scenario", "controller", "coupling", "duration_s", "steps", "wall_s", "realtime_factor",
                "metrics", "window_metrics", "within_limits", "saturation_percent", "total_sae",
                "settling_time_s", "window_oscillation", "window", "diverged", "units"):
        assert key in summary, key
    assert summary["steps"] == 3000 and summary["duration_s"] == pytest.approx(30.0)
    assert set(summary["metrics"]) == {"x", "y", "z", "phi", "theta", "psi"}
    assert set(summary["metrics"]["x"]) == {"sae", "rms", "max_abs", "final"}
    assert summary["total_sae"] == pytest.approx(sum(summary["metrics"][d]["sae"] for d in ("x", "theta", "psi")))
    import pandas as pd  # noqa: PLC0415 - optional reader check
    frame = pd.read_csv(out / "results.csv")
    # columns qualified by the instance that produced them, units in the side file by column
    assert len(frame) == 3001 and "vehicle.eta.theta" in frame.columns and "controller.cmd.rudder" in frame.columns
    units = json.loads((out / "units.json").read_text())
    assert units["vehicle.eta.theta"] == "rad" and units["current.disturbance.K"] == "N.m"
    assert set(units) == set(frame.columns)
    assert json.loads((out / "summary.json").read_text())["steps"] == 3000
    for plot in ("errors.png", "path3d.png", "actuators.png"):
        assert (out / plot).stat().st_size > 5000


def test_csv_is_readable_by_fmpy(fmu_dir, short_scenario, tmp_path):
    from fmpy.util import read_csv
    out = tmp_path / "r"
    assert main(["run", str(short_scenario), "--fmus", str(fmu_dir), "--out", str(out), "--quiet",
                 "--decimate", "10"]) == 0
    data = read_csv(str(out / "results.csv"))
    assert len(data) == 301 and data["time"][-1] == pytest.approx(30.0)


def test_compare_writes_one_table_and_figures(fmu_dir, short_scenario, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(short_scenario), "--controllers", "mbc,smc", "--fmus", str(fmu_dir),
                 "--out", str(out), "--json", "--quiet"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scenario"] == "short" and [r["controller"] for r in result["runs"]] == ["mbc", "smc"]
    table = (out / "comparison.md").read_text()
    assert "| MBC |" in table and "| SMC |" in table
    assert (out / "errors.png").is_file() and (out / "mbc" / "results.csv").is_file()


def test_a_failing_fmu_exits_non_zero_and_keeps_the_csv(fmu_dir, tmp_path):
    scen = tmp_path / "diverge.toml"
    # pitched up near the Euler limit and rising: the Vehicle refuses to step past 89 deg
    scen.write_text('[scenario]\nname = "diverge"\nduration = 20.0\n[initial]\ntheta_deg = -88.0\n'
                    '[vehicle_parameters]\n"nu0.q" = 0.05\n')
    out = tmp_path / "d"
    proc = _cli("run", str(scen), "--fmus", str(fmu_dir), "--out", str(out), "--quiet")
    assert proc.returncode == 1, proc.stderr
    assert "vehicle failed at t = " in proc.stderr and "pitch theta" in proc.stderr
    assert "Traceback" not in proc.stderr
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) > 3 and lines[0].startswith("time,")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failure"]["component"] == "vehicle"


@pytest.mark.parametrize("args, message", [
    (["run", "fig99"], "unknown scenario 'fig99'"),
    (["run", "/nonexistent/s.toml"], "not found"),
    (["run", "fig4", "--controller", "lqr"], "invalid choice"),
    (["compare", "fig4", "--controllers", "mbc,lqr"], "unknown controller 'lqr'"),
    (["run", "fig4", "--decimate", "0"], "must be at least 1"),
])
def test_bad_run_requests_give_one_line_and_exit_code_2(args, message, tmp_path):
    proc = _cli(*args, "--fmus", str(tmp_path / "f"))
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_bad_scenario_content_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nduration = -3\n')
    proc = _cli("run", str(bad))
    assert proc.returncode == 2
    assert proc.stderr.strip() == "auv-cosim: error: bad.toml: scenario.duration = -3: must be positive"
