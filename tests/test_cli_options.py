"""Options that FMI users expect, the main job's options, sweep statistics, tune warnings and
the messages of the command line."""
import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.models.errors import number_text
from auv_cosim.cli import main
from auv_cosim.engine.timeseries import Signal, TimeSeries
from auv_cosim.inputs.scenario import load_scenario


def _cli(*args, cwd=None, **kwargs):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, **kwargs)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    path.write_text('[scenario]\nname = "short"\ntrajectory = "fig4"\nduration = 30.0\n')
    return path


# --------------------------------------------------------------------------- FMI habits

def test_version_names_the_fmi_layers():
    proc = _cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.startswith("auv-cosim 0.") and "fmpy" in proc.stdout and "PythonFMU" in proc.stdout


def test_list_shows_the_catalogue_and_each_fmus_parameters(fmu_dir, capsys):
    assert main(["list", "--json"]) == 0
    catalogue = json.loads(capsys.readouterr().out)
    assert {"fig4", "fig10_scaled"} <= set(catalogue["scenarios"])
    assert set(catalogue["vehicles"]) == {"flatfish", "remus100"}
    assert set(catalogue["controllers"]) == {"mbc", "pid", "smc"} and "fig4" in catalogue["trajectories"]
    assert main(["list", "parameters", "MBC", "Vehicle", "--fmus", str(fmu_dir), "--json"]) == 0
    params = json.loads(capsys.readouterr().out)["parameters"]
    assert set(params) == {"MBC", "Vehicle"}
    kp = next(p for p in params["MBC"] if p["name"] == "K_P.x")
    assert kp["type"] == "Real" and kp["unit"] == "1/s2" and float(kp["start"]) == 16.0 and kp["description"]
    assert any(p["name"] == "eta0.x" and p["unit"] == "m" for p in params["Vehicle"])
    assert not any(p["name"] == "eta.x" for p in params["Vehicle"])          # outputs are not parameters
    assert main(["list", "parameters", "Autopilot", "--fmus", str(fmu_dir)]) == 2
    assert "unknown FMU 'Autopilot'" in capsys.readouterr().err
    assert main(["list", "parameters", "Guidance", "--fmus", str(fmu_dir)]) == 0
    text = capsys.readouterr().out
    assert "lateral.max_estimate" in text and "start 0.610865238198 [rad] (35 deg)" in text  # no float noise
    assert "filter.rate_max" in text and "(3 deg/s)" in text and "start 0.5 [rad/s] " in text


def test_stop_time_and_start_values_reach_the_fmus(fmu_dir, short, tmp_path, capsys):
    base = ["run", str(short), "--fmus", str(fmu_dir), "--stop-time", "3", "--json", "--quiet"]
    assert main(base + ["--out", str(tmp_path / "plain")]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["steps"] == 300 and plain["duration_s"] == pytest.approx(3.0) and "start_values" not in plain
    assert main(base + ["--out", str(tmp_path / "set"), "-p", "vehicle.eta0.x=5", "--start-value",
                        "controller.K_P.x=10", "-p", "controller.bandwidth_scaling=true"]) == 0
    changed = json.loads(capsys.readouterr().out)
    assert changed["start_values"] == {"vehicle.eta0.x": 5.0, "controller.K_P.x": 10.0,
                                       "controller.bandwidth_scaling": True}
    import pandas as pd
    frame = pd.read_csv(tmp_path / "set" / "results.csv")
    assert frame["vehicle.eta.x"][0] == 5.0 and pd.read_csv(tmp_path / "plain" / "results.csv")["vehicle.eta.x"][0] == 0
    assert changed["total_sae"] != plain["total_sae"]


@pytest.mark.parametrize("item, message", [
    ("nav.K_P.x=1", "no component 'nav' in the system (components: vehicle, current, reference, "),
    ("controller.K_Q.x=1", "MBC (controller) has no variable 'K_Q.x'"),
    ("vehicle.eta.x=1", "eta.x of Vehicle is an output, not a parameter"),
    ("controller.K_P.x=fast", "'fast' is not a finite number (the parameter is a Real)"),
    ("controller.bandwidth_scaling=maybe", "'maybe' is not true or false"),
    ("controller.K_P.x", "must be COMPONENT.NAME=VALUE"),
])
def test_a_bad_start_value_is_one_line_and_nothing_is_written(fmu_dir, short, tmp_path, item, message):
    out = tmp_path / "out"
    proc = _cli("run", str(short), "--fmus", str(fmu_dir), "--out", str(out), "-p", item)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not out.exists()


def test_an_ssp_run_writes_figures_and_names_scenario_and_controller(fmu_dir, short, tmp_path, capsys):
    ssp = tmp_path / "short.ssp"
    assert main(["export", str(short), "--controller", "pid", "--ssp", str(ssp), "--fmus", str(fmu_dir)]) == 0
    capsys.readouterr()
    out = tmp_path / "ssp"
    assert main(["run", str(ssp), "--out", str(out), "--stop-time", "2", "--json", "--quiet", "--format", "svg"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["scenario"], summary["controller"], summary["steps"]) == ("short", "pid", 200)
    assert summary["ssp"] == str(ssp) and "metrics" in summary
    for figure in ("errors.svg", "path3d.svg", "actuators.svg"):
        assert (out / figure).read_bytes().startswith(b"<?xml")


def test_default_folders_name_the_coupling_and_figures_follow_format(fmu_dir, short, tmp_path):
    for coupling, folder in (("jacobi", "short-mbc-jacobi"), ("gauss-seidel", "short-mbc")):
        proc = _cli("run", str(short), "--fmus", str(fmu_dir), "--stop-time", "1", "--coupling", coupling,
                    "--quiet", "--format", "pdf", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        run = tmp_path / "results" / folder
        assert json.loads((run / "summary.json").read_text())["coupling"] == coupling
        assert (run / "errors.pdf").read_bytes().startswith(b"%PDF") and not (run / "errors.png").exists()


def test_columns_are_qualified_by_instance_and_short_names_stay_readable():
    one = TimeSeries([Signal("time", "s"), Signal("eta.x", "m", "vehicle"), Signal("cmd.thrust", "N", "controller")], 2)
    one.append(np.array([0.0, 1.0, 2.0]))
    assert one.names == ("time", "vehicle.eta.x", "controller.cmd.thrust")
    assert one["eta.x"][0] == one["vehicle.eta.x"][0] == 1.0 and "cmd.thrust" in one
    two = TimeSeries([Signal("time", "s"), Signal("eta.x", "m", "auv1"), Signal("eta.x", "m", "auv2")], 1)
    two.append(np.array([0.0, 1.0, 2.0]))
    assert two["auv1.eta.x"][0] == 1.0 and two["auv2.eta.x"][0] == 2.0
    assert "eta.x" not in two                                 # ambiguous: only the qualified names
    with pytest.raises(ValueError, match="duplicate"):
        TimeSeries([Signal("eta.x", "m", "auv1"), Signal("eta.x", "m", "auv1")], 1)


# --------------------------------------------------------------------------- the main job

def _shortened(seconds):
    def load(name):
        return dataclasses.replace(load_scenario(name), duration=seconds)
    return load


def _tree(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def test_reproduce_on_two_workers_equals_serial_and_skips_identical_runs(fmu_dir, tmp_path, capsys):
    from auv_cosim.studies.reproduce import Table, reproduce
    tables = (Table("initial errors", ("fig10", "fig10_scaled")),)
    common = {"fmu_dir": fmu_dir, "tables": tables, "load": _shortened(6.0), "decimate": 1}
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    assert reproduce(serial, workers=0, **common) == 0
    err = capsys.readouterr().err
    assert "fig10_scaled pid: the same system as fig10 pid; not run again" in err
    assert "[1/4] " in err and "[4/4] " in err and "left about" in err
    assert f"results in {serial}" in err.splitlines()[-1]
    assert reproduce(parallel, workers=2, quiet=True, **common) == 0
    assert _tree(serial) == _tree(parallel)
    csvs = [p for p in _tree(serial) if p.endswith("results.csv")]
    assert len(csvs) == 4 and not (serial / "fig10_scaled-compare" / "pid").exists()
    for rel in csvs:                                          # bit for bit
        assert (serial / rel).read_bytes() == (parallel / rel).read_bytes(), rel
    for rel in (p for p in _tree(serial) if p.endswith("summary.json")):
        a, b = (json.loads((root / rel).read_text()) for root in (serial, parallel))
        for timing in ("wall_s", "realtime_factor"):
            a.pop(timing), b.pop(timing)
        assert a == b, rel
    readme = (serial / "README.md").read_text()
    assert "## initial errors" in readme and "| fig10_scaled | PID (= fig10 PID) |" in readme
    links = [line.split("](")[1].rstrip(")") for line in readme.splitlines() if line.startswith("![")]
    assert len(links) == 2 * 3 + 6 * 3 + 2                    # comparisons, per controller, roll
    assert all((serial / link).is_file() for link in links) and not any(link.startswith("/") for link in links)
    assert "fig10_scaled-compare/errors.png" in links and "fig10-compare/pid/errors.png" in links


def test_reproduce_decimates_the_csv_but_not_the_summaries(fmu_dir, tmp_path):
    from auv_cosim.studies.reproduce import Table, reproduce
    common = {"fmu_dir": fmu_dir, "tables": (Table("t", ("fig8", "fig4")),), "load": _shortened(4.0),
              "workers": 0, "quiet": True, "only": ["fig8"]}
    assert reproduce(tmp_path / "full", decimate=1, **common) == 0
    assert reproduce(tmp_path / "thin", decimate=8, **common) == 0
    assert not (tmp_path / "full" / "fig4-compare").exists()  # --only
    full, thin = (tmp_path / k / "fig8-compare" / "mbc" for k in ("full", "thin"))
    assert len((full / "results.csv").read_text().splitlines()) == 1 + 401
    assert len((thin / "results.csv").read_text().splitlines()) == 1 + 51
    a, b = (json.loads((f / "summary.json").read_text()) for f in (full, thin))
    assert a["metrics"] == b["metrics"] and a["total_sae"] == b["total_sae"]


def test_reproduce_options_reach_the_main_job(monkeypatch, tmp_path):
    import auv_cosim.studies.reproduce as job
    seen = {}
    monkeypatch.setattr(job, "reproduce", lambda out, **kwargs: seen.update(out=out, **kwargs) or 0)
    assert main(["reproduce", "--out", str(tmp_path), "--workers", "3", "--only", "fig4", "fig8", "--decimate", "5",
                 "--format", "svg", "--quiet"]) == 0
    assert (seen["workers"], seen["only"], seen["decimate"], seen["fmt"], seen["scheduler"]) == (
        3, ["fig4", "fig8"], 5, "svg", None)
    assert main(["reproduce", "--out", str(tmp_path), "--scheduler", "tcp://host:8786"]) == 0
    assert (seen["workers"], seen["scheduler"], seen["decimate"], seen["fmt"]) == (None, "tcp://host:8786", 10, "png")
    with pytest.raises(SystemExit):                            # one or the other
        main(["reproduce", "--workers", "2", "--scheduler", "tcp://host:8786"])


def test_reproduce_refuses_an_unknown_scenario_before_writing(tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["reproduce", "--only", "fig99", "--out", str(out), "--fmus", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert "--only 'fig99': not a scenario of the main job" in err and err.count("\n") == 1
    assert not out.exists() and not (tmp_path / "f").exists()


# --------------------------------------------------------------------------- sweep and tune

def test_sweep_statistics_per_combination():
    from auv_cosim.studies.sweep import statistics
    rows = [{"V_c": v, "seed": s, "total_sae": sae, "within_limits": ok, "diverged": bad, "error": err,
             **{f"window_max_{d}": 0.1 * s for d in ("x", "y", "z", "phi", "theta", "psi")}}
            for v, s, sae, ok, bad, err in ((0.2, 0, 10.0, True, False, ""), (0.2, 1, 14.0, True, False, ""),
                                            (0.5, 0, 30.0, False, True, ""), (0.5, 1, None, None, None, "boom"))]
    stats = statistics(rows, ["V_c"])
    assert [s["V_c"] for s in stats] == [0.2, 0.5]
    first, second = stats
    assert (first["runs"], first["failed"], first["within_limits"]) == (2, 0, 2)
    assert first["total_sae_mean"] == 12.0 and first["total_sae_std"] == pytest.approx(math.sqrt(8.0))
    assert (first["total_sae_min"], first["total_sae_max"]) == (10.0, 14.0)
    assert (second["failed"], second["diverged"]) == (1, 1)
    assert (second["total_sae_mean"], second["total_sae_std"]) == (30.0, None)


def test_sweep_writes_a_column_per_factor_statistics_and_a_plot(fmu_dir, tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text('[scenario]\nname = "s"\nduration = 3.0\n[current]\nforce_amplitude = 20.0\n')
    out = tmp_path / "sweep"
    proc = _cli("sweep", str(scen), "--vary", "current.V_c=0.2,0.4", "--vary", "controller=mbc,pid", "--seeds", "2",
                "--workers", "0", "--fmus", str(fmu_dir), "--out", str(out), "--format", "svg")
    assert proc.returncode == 0, proc.stderr
    import pandas as pd
    runs = pd.read_csv(out / "sweep.csv")
    assert {"current.V_c", "controller", "seed", "total_sae", "diverged"} <= set(runs.columns) and len(runs) == 8
    assert sorted(runs["seed"].unique()) == [0, 1]
    stats = pd.read_csv(out / "sweep_stats.csv")
    assert len(stats) == 4 and set(stats["runs"]) == {2}
    group = runs[(runs["current.V_c"] == 0.4) & (runs["controller"] == "pid")]["total_sae"]
    row = stats[(stats["current.V_c"] == 0.4) & (stats["controller"] == "pid")].iloc[0]
    assert row["total_sae_mean"] == pytest.approx(group.mean()) and row["total_sae_std"] == pytest.approx(group.std())
    assert (row["total_sae_min"], row["total_sae_max"]) == (group.min(), group.max())
    assert (out / "sweep.svg").read_bytes().startswith(b"<?xml") and not (out / "sweep.png").exists()
    assert "total SAE: mean" in proc.stdout


def _tune_result(outcomes, responses, confirmation, predicted):
    from auv_cosim.studies import taguchi
    from auv_cosim.studies.tune import PAPER_FACTORS, TuneResult
    factors = PAPER_FACTORS["pid"]
    design = taguchi.design("L9", 3)
    analysis = taguchi.analyze(design, responses, goal="smaller", factor_names=[f.name for f in factors])
    return TuneResult(array="L9", factors=factors, design=design, outcomes=tuple((o,) for o in outcomes),
                      responses=tuple((r,) for r in responses), analysis=analysis, best_values={}, predicted_sn=0.0,
                      predicted_response=predicted, confirmation=(outcomes[0],), confirmation_responses=(confirmation,),
                      scenarios=("fig4",), controller="pid")


def test_tune_warns_at_range_edges_diverged_runs_and_a_far_prediction():
    from auv_cosim.studies.sweep import RunOutcome
    from auv_cosim.studies import taguchi
    ok = {"diverged": False}
    gone = {"diverged": True}                                          # e.g. turned round
    design = taguchi.design("L9", 3)
    # kp best at its middle level, kd and ki at the edges of their ranges
    responses = [10.0 + 5 * abs(int(r[0]) - 2) + int(r[1]) + (3 - int(r[2])) for r in design]
    clean = [RunOutcome(f"run {k}", ok, None, 0.0) for k in range(9)]
    calm = _tune_result(clean, responses, confirmation=12.0, predicted=11.0)
    assert [w.split(":")[0] for w in calm.warnings] == ["kd", "ki"]
    assert "kd: the best level 250 is at the bottom of its range 250 to 750" in calm.warnings[0]
    assert "ki: the best level 0.15 is at the top of its range 0.05 to 0.15" in calm.warnings[1]
    bad = [RunOutcome("run 1", None, "vehicle failed", 0.0), RunOutcome("run 2", gone, None, 0.0)] + clean[2:]
    doubtful = _tune_result(bad, responses, confirmation=147.7, predicted=0.16)
    assert any(w.startswith("2 of 9 array runs diverged or failed (runs 1, 2)") for w in doubtful.warnings)
    assert any("the additive prediction (0.16) is far from the confirmation run (147.7)" in w
               for w in doubtful.warnings)
    assert doubtful.to_dict()["warnings"] == doubtful.warnings and doubtful.to_dict()["diverged_runs"] == [1, 2]


# --------------------------------------------------------------------------- messages

def test_numbers_in_messages_carry_no_float_noise():
    assert number_text(math.degrees(math.radians(120.0))) == "120"
    assert number_text(np.float64(0.0)) == "0" and number_text(np.int64(3)) == "3"
    assert number_text(-1.0) == "-1" and number_text(0.6829999999999963) == "0.683"
    assert number_text(float("nan")) == "nan" and number_text("x") == "'x'" and number_text(True) == "True"


@pytest.mark.parametrize("text, message", [
    ("", "empty.toml: no [scenario] table; a scenario file needs at least [scenario]"),
    ('[scenario]\n[vehicle_parameters]\nnu0.q = 0.05\n',
     "vehicle_parameters.nu0: a table must be { value = ..., unit = ... }; for the FMU parameter 'nu0.q' quote the "
     'name: "nu0.q" = ...'),
    ('[scenario]\n[initial]\ntheta_deg = 120\n', "initial.theta_deg = 120: must stay below 89 deg"),
])
def test_scenario_messages(tmp_path, text, message):
    path = tmp_path / "empty.toml"
    path.write_text(text)
    proc = _cli("run", str(path), "--fmus", str(tmp_path / "f"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and message in proc.stderr and proc.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_a_bad_gain_is_one_clean_line(fmu_dir, tmp_path):
    path = tmp_path / "gain.toml"
    path.write_text('[scenario]\nname = "gain"\nduration = 1.0\n[controller_parameters.mbc]\n"K_P.x" = -1\n')
    proc = _cli("run", str(path), "--fmus", str(fmu_dir), "--out", str(tmp_path / "o"), "--quiet")
    assert proc.returncode != 0 and proc.stderr.count("\n") == 1, proc.stderr
    assert "MBC K_P[x] = -1: must be finite and positive" in proc.stderr
    assert "controller: controller" not in proc.stderr
    assert "controller failed at t = 0.00 s: controller:" not in proc.stderr


def test_a_closed_pipe_ends_quietly():
    read, write = os.pipe()
    os.close(read)                                            # the reader has gone (| head)
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "list"], stdout=write, stderr=subprocess.PIPE,
                          text=True)
    os.close(write)
    assert proc.returncode == 141 and proc.stderr == ""


def test_roll_says_marginally_stable(capsys):
    assert main(["roll", "--vehicle", "remus100"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "verdict: marginally stable at every speed (eigenvalues on " \
                                                      "the imaginary axis)"
    assert main(["roll", "--paper-values"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == ("verdict: marginally stable at U = 0 m/s; asymptotically "
                                                      "stable at U = 0.1 to 1.5 m/s")
    assert main(["roll", "--vehicle", "remus100", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"].startswith("marginally stable")


def test_a_users_ctrl_c_is_called_an_interruption():
    from auv_cosim.cli import _failure_line
    from auv_cosim.engine.inprocess import Failure
    line = _failure_line("fig4 with mbc", Failure("master", 12.34, "interrupted by the user (Ctrl-C)"), Path("r"))
    assert line == "auv-cosim: fig4 with mbc: interrupted by the user (Ctrl-C) at t = 12.34 s; results up to then in r"
    assert "failed" not in line
