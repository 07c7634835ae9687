"""Taguchi tuning by co-simulation and sweeps on Dask (design §8, §9)."""
import json
import math
import subprocess
import sys

import pytest

from auv_cosim.inputs.scenario import load_scenario, parse_scenario
from auv_cosim.studies.sweep import (RunOutcome, SweepError, parse_vary, run_batch, sweep_specs,
                                vary_scenario)
from auv_cosim.studies.tune import PAPER_FACTORS, Factor, TuneError, choose_array, load_levels, response, tune


@pytest.fixture(scope="module")
def short():
    # the fig4 path over its first 25 s: the speed ramp and the start of the cruise
    return parse_scenario({"scenario": {"name": "short", "trajectory": "fig4", "duration": 25.0,
                                        "controller": "pid"}}, origin="short.toml")


def test_paper_factors_pick_the_paper_arrays():
    assert choose_array(PAPER_FACTORS["mbc"]) == "L25"
    assert choose_array(PAPER_FACTORS["pid"]) == "L9"
    with pytest.raises(TuneError, match="no orthogonal array"):
        choose_array([Factor("a", ("K_P.x",), (1.0, 2.0))] * 2)


def test_tuning_on_a_local_cluster_equals_the_serial_tuning(short, fmu_dir, monkeypatch):
    from contextlib import contextmanager
    from auv_cosim.studies import cluster
    real, clients, batches = cluster.batch_client, [], []

    @contextmanager
    def counting(*args, **kwargs):  # the cluster a tuning opens, and the batches sent to it
        with real(*args, **kwargs) as client:
            clients.append(client)
            real_map = client.map
            client.map = lambda *a, **k: batches.append(len(a[1])) or real_map(*a, **k)
            yield client

    monkeypatch.setattr(cluster, "batch_client", counting)
    parallel = tune(short, PAPER_FACTORS["pid"], fmu_dir, workers=2)
    assert len(clients) == 1 and batches == [9, 1]  # the array and the confirmation on one cluster
    serial = tune(short, PAPER_FACTORS["pid"], fmu_dir, workers=0)
    assert parallel.table() == serial.table()
    assert len(parallel.table()) == 9 and all(not row["failure"] for row in parallel.table())
    assert parallel.analysis.best_levels == serial.analysis.best_levels
    assert parallel.confirmation_response == serial.confirmation_response is not None
    report = parallel.to_dict()
    best = report["best_array_run"]
    assert best["response"] == min(r["response"] for r in report["runs"])
    assert all(r["response"] == r["response short"] for r in report["runs"])  # one scenario: its own response
    assert math.isclose(report["predicted_response"], 10 ** (-report["predicted_sn_dB"] / 20))
    assert report["objective"] == "sae" and report["scenarios"] == ["short"]


def test_a_sweep_with_a_refused_parameter_keeps_the_other_runs(short, fmu_dir):
    specs = sweep_specs(short, parse_vary(["vehicle.actuators.thrust_max=1000,-5,150"]), 1, fmu_dir)
    outcomes = run_batch(specs, workers=2)
    assert [o.label for o in outcomes] == [s.label for s in specs]
    bad = outcomes[1]
    assert not bad.ok and "actuators.thrust_max = -5:" in bad.error
    assert outcomes[0].ok and outcomes[2].ok
    assert outcomes[0].summary["total_sae"] != outcomes[2].summary["total_sae"]


def test_one_pool_keeps_its_workers_and_what_they_prepared_across_batches(short, fmu_dir):
    """Two batches on one BatchPool: the same worker processes, the FMUs received and
    extracted once per worker, the results of a serial batch; a signal between two
    batches stops the next one with no result."""
    import os
    import signal

    import dask
    from auv_cosim.engine import master
    from auv_cosim.studies import cluster
    from auv_cosim.studies import fmu_cache
    from auv_cosim.studies.sweep import BatchInterrupted, BatchPool
    specs = sweep_specs(short.with_parameters(current={"force_amplitude": 20.0}), parse_vary(["seed=1,2,3"]), 1,
                        fmu_dir)
    serial = run_batch(specs, workers=0)
    with BatchPool(2, quiet=True) as pool:
        first = pool.run(specs)
        client = pool._client
        pids, extracted = client.run(os.getpid), client.run(lambda: len(master._EXTRACTED))
        timers = client.run(lambda: [dask.config.get(key) for key in cluster.BATCH_CONFIG])
        assert all(t == list(cluster.BATCH_CONFIG.values()) for t in timers.values()) and len(timers) == 2
        second = pool.run(specs[::-1])[::-1]
        assert client.run(os.getpid) == pids
        assert client.run(lambda: len(master._EXTRACTED)) == extracted
        assert all(sorted(r) == sorted(set(r)) and len(r) == len(fmu_cache.shipped_names())
                   for r in client.run(fmu_cache.received).values())
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(BatchInterrupted) as stopped:
            pool.run(specs)
        assert stopped.value.signum == signal.SIGINT and stopped.value.outcomes == [None] * 3
    for outcomes in (first, second):
        assert [o.summary["total_sae"] for o in outcomes] == [o.summary["total_sae"] for o in serial]
        assert [o.summary["metrics"] for o in outcomes] == [o.summary["metrics"] for o in serial]


def test_sweep_seeds_and_factorial(short, tmp_path):
    base = short.with_parameters(current={"force_amplitude": 10.0})
    specs = sweep_specs(base, parse_vary(["current.V_c=0.2,0.4", "controller=mbc,pid"]), 2, tmp_path)
    assert len(specs) == 8
    assert {s.scenario.seed for s in specs} == {0, 1}
    assert specs[0].scenario.current["V_c"] == 0.2 and specs[0].scenario.controller == "mbc"


@pytest.mark.parametrize("items, message", [
    (["V_c"], "must be key=v1,v2"),
    (["current.V_c="], "no values"),
])
def test_bad_vary_is_refused(items, message):
    with pytest.raises(SweepError, match=message):
        parse_vary(items)


def test_unknown_vary_keys_are_refused(short):
    with pytest.raises(SweepError, match="unknown current key"):
        vary_scenario(short, "current.speed", 1.0)
    with pytest.raises(SweepError, match="unknown section 'ocean'"):
        vary_scenario(short, "ocean.V_c", 1.0)
    with pytest.raises(SweepError, match="seed = -2"):
        vary_scenario(short, "seed", -2)


def test_a_failed_run_is_penalised_with_its_last_errors_held():
    summary = {"steps": 100, "total_sae": 10.0,
               "metrics": {"x": {"final": 0.5}, "theta": {"final": -0.1}, "psi": {"final": 0.2}}}
    ok = RunOutcome("a", summary, None, 0.0)
    failed = RunOutcome("b", summary, "vehicle failed", 0.0)
    assert response(ok, 200) == 10.0
    assert response(failed, 200) == pytest.approx(10.0 + 100 * 0.8)
    assert response(RunOutcome("c", None, "boom", 0.0), 200) == math.inf


def test_levels_file(tmp_path):
    good = tmp_path / "levels.toml"
    good.write_text('[[factor]]\nname = "kp"\nparameters = ["K_P.x"]\nlevels = [1, 2, 3]\n'
                    '[[factor]]\nname = "kd"\nparameters = ["K_D.x"]\nlevels = [4, 5, 6]\n')
    factors = load_levels(good)
    assert [f.name for f in factors] == ["kp", "kd"] and factors[1].levels == (4.0, 5.0, 6.0)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[factor]]\nname = "kp"\nparameters = ["K_P.x"]\nlevels = [1, "x"]\n')
    with pytest.raises(TuneError, match="kp.*levels must be a list of numbers"):
        load_levels(bad)
    with pytest.raises(TuneError, match="not found"):
        load_levels(tmp_path / "none.toml")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True)


def test_tune_and_sweep_commands(tmp_path, fmu_dir):
    scen = tmp_path / "short.toml"
    scen.write_text('[scenario]\nname = "short"\nduration = 10.0\n')
    proc = _cli("tune", str(scen), "--controller", "pid", "--levels", "paper", "--workers", "0", "--fmus",
                str(fmu_dir), "--out", str(tmp_path / "t"), "--json", "--quiet", "--format", "pdf")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["array"] == "L9" and len(report["runs"]) == 9 and set(report["best_levels"]) == {"kp", "kd", "ki"}
    assert (tmp_path / "t" / "tune_runs.csv").is_file() and (tmp_path / "t" / "main_effects.pdf").read_bytes().startswith(b"%PDF")
    proc = _cli("sweep", str(scen), "--vary", "controller.K_P.x=0,16", "--workers", "0", "--fmus", str(fmu_dir),
                "--out", str(tmp_path / "s"), "--quiet")
    assert proc.returncode == 2  # a refused value is bad input: found before any run, nothing created
    assert "K_P.x=0" in proc.stderr and "MBC K_P[x] = 0:" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s").exists()
    proc = _cli("sweep", str(scen), "--vary", "controller.K_P.x=8,16", "--workers", "0", "--fmus", str(fmu_dir),
                "--out", str(tmp_path / "s"), "--quiet")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((tmp_path / "s" / "sweep.json").read_text())["runs"]
    assert not rows[0]["error"] and not rows[1]["error"] and rows[0]["total_sae"] != rows[1]["total_sae"]
    proc = _cli("tune", str(scen), "--controller", "smc", "--levels", "paper", "--workers", "0", "--fmus", str(fmu_dir))
    assert proc.returncode == 2 and "no Taguchi levels for smc" in proc.stderr


def test_default_levels_are_multipliers_of_the_scenarios_own_gains():
    from auv_cosim.studies.tune import AROUND_LEVELS, around_factors
    pid = around_factors(load_scenario("fig4_guided").with_controller("pid"))
    assert [f.name for f in pid] == ["kp_att", "kd_att", "kp_x", "kd_x"] and choose_array(pid) == "L9"
    assert pid[0].values(1) == {"K_P.theta": 9000.0, "K_P.psi": 9000.0}      # the scenario's 18000 N m/rad x 0.5
    assert pid[3].values(3) == {"K_D.x": 48600.0}
    mbc = around_factors(load_scenario("fig4").with_controller("mbc"))        # no overrides: the paper's gains
    assert choose_array(mbc) == "L25" and mbc[4].parameters == ("K_D.theta",) and mbc[4].base == (2.0,)
    assert mbc[1].values(5) == {"K_P.theta": 40.0} and mbc[1].levels == AROUND_LEVELS[5]
    smc = around_factors(load_scenario("table2_guided").with_controller("smc"))
    assert smc[1].values(2) == {"lambda": 1.2} and smc[3].values(3) == {"K.x": 200.0, "K.theta": 200.0, "K.psi": 200.0}


def test_the_effort_objective_counts_the_window_sae_the_travel_and_the_time_at_the_limit():
    from auv_cosim.studies.tune import row_response
    actuators = {"thrust": {"limit": 1000.0, "total_variation": 2000.0, "command_at_limit_percent": 0.0},
                 "stern": {"limit": 0.5, "total_variation": 5.0, "command_at_limit_percent": 10.0},
                 "rudder": {"limit": 0.5, "total_variation": 1.0, "command_at_limit_percent": 0.0}}
    summary = {"metrics": {}, "total_sae": 999.0, "window": {"from_s": 60.0, "to_s": 160.0},
               "window_metrics": {"x": {"sae": 1.0}, "theta": {"sae": 2.0}, "psi": {"sae": 3.0}, "y": {"sae": 50.0}},
               "control_quality": {"actuators": actuators}}
    ok = RunOutcome("r", summary, None, 0.0)
    # 6 + (2 + 10 + 2) + 10 % of 100 s
    assert response(ok, 100, "sae+effort") == pytest.approx(6.0 + 14.0 + 10.0)
    assert response(ok, 100, "sae") == 999.0
    assert response(RunOutcome("r", summary, "Vehicle failed", 0.0), 100, "sae+effort") == math.inf
    assert row_response([10.0, 1000.0]) == pytest.approx(100.0)                # geometric: each scenario weighs the same
    # path following: the lag (x) is not an error, the cross- and vertical-track distances are
    path = {**summary, "total_sae_dofs": ["y", "z", "theta", "psi"],
            "window_metrics": {**summary["window_metrics"], "z": {"sae": 4.0}}}
    assert response(RunOutcome("p", path, None, 0.0), 100, "sae+effort") == pytest.approx(59.0 + 14.0 + 10.0)
    held = {"steps": 100, "total_sae": 10.0, "total_sae_dofs": ["y", "z", "theta", "psi"],
            "metrics": {"x": {"final": 30.0}, "y": {"final": 0.5}, "z": {"final": 0.1}, "theta": {"final": -0.1},
                        "psi": {"final": 0.2}}}
    assert response(RunOutcome("q", held, "vehicle failed", 0.0), 200) == pytest.approx(10.0 + 100 * 0.9)


def test_tuning_on_two_scenarios_runs_every_row_on_each(short, fmu_dir):
    from auv_cosim.studies.tune import around_factors
    other = parse_scenario({"scenario": {"name": "other", "trajectory": "depth", "duration": 25.0, "controller": "pid"}},
                           origin="other.toml")
    result = tune([short, other], around_factors(short), fmu_dir, workers=0, objective="sae+effort",
                  levels_from="around")
    assert result.scenarios == ("short", "other") and len(result.outcomes) == 9
    assert all(len(row) == 2 for row in result.outcomes) and len(result.confirmation) == 2
    table = result.table()
    assert all(r["response"] == pytest.approx(math.sqrt(r["response short"] * r["response other"])) for r in table)
    assert table[0]["response short"] != table[0]["response other"]
    report = result.to_dict()
    assert set(report["confirmation"]["per_scenario"]) == {"short", "other"}
    assert report["best_parameters"] == {p: v for f in result.factors
                                         for p, v in f.values(result.analysis.best_levels[f.name]).items()}


def test_tune_says_where_its_levels_come_from(tmp_path, fmu_dir):
    scen = tmp_path / "short.toml"
    scen.write_text('[scenario]\nname = "short"\nduration = 5.0\n')  # the reference is still speeding up
    proc = _cli("tune", str(scen), "--controller", "pid", "--workers", "0", "--fmus", str(fmu_dir),
                "--out", str(tmp_path / "t"), "--objective", "sae+effort")
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "every run of the array failed on short: run 1: no evaluation window" in proc.stderr
    scen.write_text('[scenario]\nname = "short"\nduration = 25.0\n')  # at cruise speed around 12-13 s
    proc = _cli("tune", str(scen), "--controller", "pid", "--workers", "0", "--fmus", str(fmu_dir),
                "--out", str(tmp_path / "t"), "--objective", "sae+effort", "--force")
    assert proc.returncode == 0, proc.stderr
    assert "levels: multipliers (0.5, 1, 2) of the gains of short" in proc.stderr
    assert "objective: SAE (x + theta + psi) + actuator effort" in proc.stderr
    assert "best gains: K_P.theta = " in proc.stdout
    record = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert record["objective"] == "sae+effort" and record["levels_from"].startswith("multipliers")
    assert record["factors"][0] == {"name": "kp_att", "parameters": ["K_P.theta", "K_P.psi"],
                                    "levels": [0.5, 1.0, 2.0], "base": [250.0, 250.0]}
