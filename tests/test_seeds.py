"""Scenarios with random parts judged over seeds: which scenarios are random, the statistics,
and ``run --seeds`` through the FMUs (the statistics of a seed equal a run of that seed alone;
a deterministic scenario runs once, with a note)."""
import json
import math
import subprocess
import sys

import pytest

from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.studies import reproduce
from auv_cosim.studies.seeds import SeedError, extra_seed_specs, is_random, seed_statistics, seeds_of


def test_the_random_scenarios_are_those_with_disturbances():
    random = {name for name in ("fig4", "fig11", "fig11_guided", "fig13", "fig13_guided", "table2_guided",
                                "fig13_still") if is_random(load_scenario(name))}
    assert random == {"fig11", "fig11_guided", "fig13", "fig13_guided"}
    fig4 = load_scenario("fig4")
    varied = fig4.system().with_parameters("current", {"sigma_V": 0.05})
    assert is_random(fig4, varied) and not is_random(fig4)


def test_seeds_start_at_the_scenarios_own_and_stay_within_the_bound():
    fig11 = load_scenario("fig11_guided")
    assert seeds_of(fig11, 3) == [fig11.seed, fig11.seed + 1, fig11.seed + 2]
    specs = extra_seed_specs(fig11, 3, "f")
    assert [s.scenario.seed for s in specs] == [fig11.seed + 1, fig11.seed + 2] and specs[0].label.endswith("seed 2")
    with pytest.raises(SeedError, match="beyond the largest seed"):
        seeds_of(fig11.with_parameters(seed=2**31 - 2), 3)


def _summary(y, theta, sae, clean, settled=50.0):
    per = {d: {"max_abs": 0.1, "sae": 1.0} for d in ("x", "z", "phi", "psi")}
    per.update(y={"max_abs": y}, theta={"max_abs": theta})
    return {"window_metrics": per, "total_sae": sae, "within_limits": y <= 2.0, "clean": clean,
            "clean_reasons": [] if clean else ["stern at its limit 7.3 % of the window"],
            "settling_time_s": {d: settled for d in ("x", "y", "z", "theta", "psi")}, "failure": None}


def test_statistics_give_the_median_the_worst_and_the_counts():
    runs = [_summary(1.0, 0.02, 100.0, True), _summary(3.0, 0.05, 300.0, False, settled=None),
            _summary(1.5, 0.03, 150.0, True, settled=70.0), None]
    stats = seed_statistics([1, 2, 3, 4], runs)
    assert (stats["runs"], stats["within_limits"], stats["clean"]) == (4, 2, 2)
    assert stats["median"]["window_max_abs"]["y"] == pytest.approx(2.25)        # median of 1, 1.5, 3, inf
    assert stats["worst"]["window_max_abs"]["y"] is None                       # the seed without a result
    assert stats["median"]["total_sae"] == pytest.approx(225.0)
    assert stats["worst"]["settled_s"] is None and stats["median"]["settled_s"] is None  # two of four never settle
    assert stats["per_seed"][3] == {"seed": 4, "within_limits": False, "clean": False, "clean_reasons": ["no result"],
                                    "total_sae": None, "settled_s": None, "failure": "no result",
                                    "window_max_abs": {d: None for d in ("x", "y", "z", "phi", "theta", "psi")}}
    three = seed_statistics([1, 2, 3], runs[:3])
    assert three["worst"]["window_max_abs"]["y"] == 3.0 and three["worst"]["total_sae"] == 300.0
    assert three["median"]["settled_s"] == 70.0 and three["worst"]["settled_s"] is None
    json.dumps(stats, allow_nan=False)                                          # JSON-ready


def test_the_main_job_runs_the_other_seeds_of_random_scenarios_only(tmp_path):
    jobs, _ = reproduce.plan(["fig4_guided", "fig11_guided"], tmp_path, tmp_path, decimate=10, fmt="png", seeds=4)
    seeds = [(j.scenario, j.controller, j.seed) for j in jobs if j.seed is not None]
    assert len(seeds) == 3 * 3 and {s[0] for s in seeds} == {"fig11_guided"}
    assert sorted(s[2] for s in seeds if s[1] == "mbc") == [2, 3, 4]
    assert all(not j.run.write for j in jobs if j.seed is not None)
    assert all(j.run.write for j in jobs if j.seed is None and j.run is not None)
    assert len(reproduce.plan(["fig11_guided"], tmp_path, tmp_path, decimate=10, fmt="png", seeds=1)[0]) == 3


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_run_with_seeds_equals_each_seed_run_alone(fmu_dir, tmp_path):
    common = ("--fmus", str(fmu_dir), "--stop-time", "65", "--quiet")
    proc = _cli("run", "fig11_guided", "--seeds", "3", "--out", str(tmp_path / "s"), *common)
    assert proc.returncode == 0, proc.stderr
    stats = json.loads((tmp_path / "s" / "summary.json").read_text())["seed_statistics"]
    assert stats["seeds"] == [1, 2, 3] and stats["runs"] == 3
    proc = _cli("run", "fig11_guided", "-p", "current.seed=3", "--out", str(tmp_path / "3"), *common)
    assert proc.returncode == 0, proc.stderr
    alone = json.loads((tmp_path / "3" / "summary.json").read_text())
    third = stats["per_seed"][2]
    assert third["total_sae"] == alone["total_sae"] and third["clean"] == alone["clean"]
    assert third["window_max_abs"] == {d: m["max_abs"] for d, m in alone["window_metrics"].items()}
    assert len({p["total_sae"] for p in stats["per_seed"]}) == 3              # the seeds do change the run
    assert stats["worst"]["total_sae"] == max(p["total_sae"] for p in stats["per_seed"])


def test_seeds_of_a_deterministic_scenario_run_it_once_with_a_note(fmu_dir, tmp_path):
    proc = _cli("run", "fig4_guided", "--seeds", "5", "--fmus", str(fmu_dir), "--stop-time", "2",
                "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    assert "note: fig4_guided has nothing random" in proc.stderr and "so it ran once" in proc.stderr
    assert "seed_statistics" not in json.loads((tmp_path / "o" / "summary.json").read_text())
    assert "seeds: median" not in proc.stdout and "| MBC |" in proc.stdout
    assert not math.isnan(json.loads((tmp_path / "o" / "summary.json").read_text())["total_sae"])
