"""The Python API (auv_cosim.run, compare, sweep, ...): a cheap import, the command line's results
bit for bit, its refusals as one base class with its messages, scenarios changed in code, result
folders only when asked, and the worked notebook executed with its figure written."""
import dataclasses
import fcntl
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import auv_cosim
from auv_cosim.report.output import LOCK

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "examples" / "current_sweep.ipynb"
#: Keys of a summary that measure the host, not the run (and the record's list of files, and the
#: command line's fingerprint of its inputs, which the API's runs do not record).
HOST_KEYS = {"wall_s", "realtime_factor", "files", "inputs"}
#: The modules that ``import auv_cosim`` must not import (the heavy ones).
HEAVY = ("numpy", "pandas", "matplotlib", "fmpy", "scipy", "distributed")
#: Longest run of the notebook (s).
NOTEBOOK_TIMEOUT_S = 900


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True, cwd=cwd)


#: A 20 s scenario with white disturbances (random: its seeds differ).
SHORT = """
[scenario]
name = "short"
trajectory = "fig4"
duration = 20.0
seed = 4
[current]
V_c = 0.3
force_amplitude = 10.0
"""


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    path.write_text(SHORT)
    return path


def test_import_in_a_fresh_process_is_cheap_and_offers_the_api(tmp_path):
    script = textwrap.dedent(f"""
        import json, sys
        import auv_cosim
        heavy = sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})
        names = {{n: callable(getattr(auv_cosim, n)) for n in ("run", "compare", "sweep", "tune", "envelope",
                                                               "trim", "build", "validate", "load_scenario")}}
        print(json.dumps({{"heavy": heavy, "names": names, "error": auv_cosim.AuvCosimError.__name__,
                           "all": sorted(auv_cosim.__all__), "dir": "run" in dir(auv_cosim)}}))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["heavy"] == []
    assert all(out["names"].values()) and out["error"] == "AuvCosimError" and out["dir"]
    from auv_cosim import api
    assert out["all"] == sorted(api.__all__)
    with pytest.raises(AttributeError, match="no attribute 'simulate'"):
        auv_cosim.simulate  # noqa: B018 - the attribute access is the test


def test_run_fig4_is_the_command_lines_run_bit_for_bit(fmu_dir, tmp_path):
    out = tmp_path / "cli"
    proc = _cli("run", "fig4", "--fmus", str(fmu_dir), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    run = auv_cosim.run("fig4", fmus=fmu_dir)
    summary = json.loads((out / "summary.json").read_text())
    assert run.total_sae == summary["total_sae"] and run.total_sae is not None
    assert {k: v for k, v in run.summary.items() if k not in HOST_KEYS} == \
        {k: v for k, v in summary.items() if k not in HOST_KEYS}
    header = (out / "results.csv").read_text().split("\n", 1)[0].split(",")
    csv = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)  # 17 significant digits: exact
    assert list(run.series.columns) == header
    assert run.series.shape == csv.shape == (20001, len(header))
    assert np.array_equal(run.series.to_numpy(), csv)
    assert run.series.attrs["units"] == json.loads((out / "units.json").read_text()) == run.units
    assert run.folder is None and run.name == "mbc"


def _cli_error(proc) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("auv-cosim: error: "), proc.stderr
    return lines[0][len("auv-cosim: error: "):]


@pytest.fixture(scope="module")
def bad_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("bad") / "bad.toml"
    path.write_text('[scenario]\nduration = -3\n')
    return path


#: A refusal of the API and the command line's arguments for the same request ({fmus}, {tmp},
#: {bad} and {short} are filled in).
REFUSALS = [
    (lambda a: auv_cosim.run("fig99", fmus=a["fmus"]), ["run", "fig99", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run(a["bad"], fmus=a["fmus"]), ["run", "{bad}", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run("fig4", stop_time=0.005, fmus=a["fmus"]), ["run", "fig4", "--stop-time", "0.005",
                                                                        "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run("fig4", controller="pid", controller_fmu="own.fmu", fmus=a["fmus"]),
     ["run", "fig4", "--controller", "pid", "--controller-fmu", "own.fmu", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run("fig4", controller_fmu=a["tmp"] / "missing.fmu", fmus=a["fmus"]),
     ["run", "fig4", "--controller-fmu", "{tmp}/missing.fmu", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run(a["short"], parameters={"controller.K_Q.x": 1.0}, fmus=a["fmus"],
                             out=a["tmp"] / "o"),
     ["run", "{short}", "-p", "controller.K_Q.x=1.0", "--fmus", "{fmus}", "--out", "{tmp}/o"]),
    (lambda a: auv_cosim.run(a["short"], parameters={"controller.K_P.x": "fast"}, fmus=a["fmus"]),
     ["run", "{short}", "-p", "controller.K_P.x=fast", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run(a["short"], parameters={"controller.K_P.x": -1.0}, fmus=a["fmus"]),
     ["run", "{short}", "-p", "controller.K_P.x=-1.0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run(a["short"], parameters={"current.seed": 2**31 - 1}, seeds=2, fmus=a["fmus"]),
     ["run", "{short}", "-p", f"current.seed={2**31 - 1}", "--seeds", "2", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.run(a["short"], fmus=a["fmus"], out=a["short"]),
     ["run", "{short}", "--fmus", "{fmus}", "--out", "{short}"]),
    (lambda a: auv_cosim.compare("fig4", "mbc,lqr", fmus=a["fmus"]),
     ["compare", "fig4", "--controllers", "mbc,lqr", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.compare("fig4", [], fmus=a["fmus"]), ["compare", "fig4", "--controllers", "",
                                                               "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.sweep(a["short"], {"current.V_c": [20.0]}, workers=0, fmus=a["fmus"]),
     ["sweep", "{short}", "--vary", "current.V_c=20.0", "--workers", "0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.sweep(a["short"], ["speed=1"], workers=0, fmus=a["fmus"]),
     ["sweep", "{short}", "--vary", "speed=1", "--workers", "0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.tune("fig4", "smc", levels="paper", workers=0, fmus=a["fmus"]),
     ["tune", "fig4", "--controller", "smc", "--levels", "paper", "--workers", "0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.envelope("fig4", from_s=-1.0, workers=0, fmus=a["fmus"]),
     ["envelope", "fig4", "--from-s", "-1.0", "--workers", "0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.envelope("fig4", speeds="0,fast", workers=0, fmus=a["fmus"]),
     ["envelope", "fig4", "--speeds", "0,fast", "--workers", "0", "--fmus", "{fmus}"]),
    (lambda a: auv_cosim.trim("fig99"), ["trim", "fig99"]),
    (lambda a: auv_cosim.validate(a["tmp"] / "nothing"), ["validate", "{tmp}/nothing"]),
]


@pytest.mark.parametrize("call, args", REFUSALS, ids=[" ".join(a[:2]) + f" {k}" for k, (_, a) in enumerate(REFUSALS)])
def test_a_refusal_raises_the_base_class_with_the_command_lines_message(call, args, fmu_dir, short, bad_file,
                                                                       tmp_path):
    given = {"fmus": fmu_dir, "tmp": tmp_path, "bad": bad_file, "short": short}
    message = _cli_error(_cli(*[a.format(**{k: str(v) for k, v in given.items()}) for a in args], cwd=tmp_path))
    with pytest.raises(auv_cosim.AuvCosimError) as caught:
        call(given)
    assert str(caught.value) == message
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_api_only_refusals_name_the_argument(fmu_dir):
    for call, text in [(lambda: auv_cosim.run("fig4", seeds=0, fmus=fmu_dir), "--seeds 0: must be at least 1"),
                       (lambda: auv_cosim.run("fig4", coupling="async", fmus=fmu_dir), "--coupling 'async'"),
                       (lambda: auv_cosim.run("fig4", fmt="jpg", fmus=fmu_dir), "--format 'jpg'"),
                       (lambda: auv_cosim.run("fig4", stop_time=-1.0, fmus=fmu_dir), "--stop-time -1.0"),
                       (lambda: auv_cosim.run(42, fmus=fmu_dir), "scenario 42"),
                       (lambda: auv_cosim.run("x.ssp", fmus=fmu_dir), "'x.ssp': an .ssp file runs with"),
                       (lambda: auv_cosim.run("fig4", parameters={"controller.K_P.x": [1]}, fmus=fmu_dir),
                        "parameter 'controller.K_P.x' = [1]"),
                       (lambda: auv_cosim.sweep("fig4", workers=-1, fmus=fmu_dir), "--workers -1: must not be"),
                       (lambda: auv_cosim.tune("fig4", "mbc", objective="speed", fmus=fmu_dir), "--objective 'speed'")]:
        with pytest.raises(auv_cosim.RequestError, match=None) as caught:
            call()
        assert str(caught.value).startswith(text), str(caught.value)
        assert isinstance(caught.value, (auv_cosim.AuvCosimError, ValueError))


def test_scenarios_changed_in_code_equal_their_files():
    fig4 = auv_cosim.load_scenario("fig4")
    fig11 = auv_cosim.load_scenario("fig11")
    current = fig4.with_current(V_c=1.0, alpha=math.radians(30.0), beta=math.radians(30.0), force_amplitude=50.0,
                                moment_amplitude=50.0)
    assert dict(current.current) == dict(fig11.current)
    guided = auv_cosim.load_scenario("fig4_guided")
    los = fig4.with_guidance(law="los", lookahead=20.0, current_feedforward=True)
    assert dict(los.guidance) == dict(guided.guidance)
    gains = dict(guided.controller_parameters["mbc"])
    assert dict(fig4.with_gains(gains).controller_parameters["mbc"]) == gains
    doc = {"scenario": {"name": "mine", "trajectory": "fig4", "duration": 10.0}, "current": {"beta_deg": 90.0}}
    mine = auv_cosim.scenario_from_dict(doc)
    assert mine.name == "mine" and mine.current["beta"] == math.radians(90.0) and mine.steps() == 1000
    assert "fig4" in auv_cosim.scenarios() and fig4.with_current().current == fig4.current
    for bad, text in [(lambda: fig4.with_current(V_c=-1.0), "fig4: current.V_c = -1: must be at least 0"),
                      (lambda: fig4.with_current(speed=1.0), "fig4: current.speed: unknown key"),
                      (lambda: fig4.with_guidance(law="pure"), "fig4: guidance.law = 'pure': unknown"),
                      (lambda: fig4.with_guidance(vertical={"lookahead": 0.0}),
                       "fig4: guidance.vertical.lookahead = 0: must be positive"),
                      (lambda: fig4.with_gains({"K_P.x": 1e12}),
                       "fig4: controller_parameters.mbc.K_P.x = 1e+12: must be at most 1000000000"),
                      (lambda: auv_cosim.scenario_from_dict({"scenario": {"duration": -1}}, "mine"),
                       "mine: scenario.duration = -1: must be positive")]:
        with pytest.raises(auv_cosim.AuvCosimError, match=None) as caught:
            bad()
        assert str(caught.value).startswith(text), str(caught.value)


def _lock_is_free(folder: Path) -> bool:
    fd = os.open(folder / LOCK, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def test_a_run_writes_only_when_asked_and_then_as_the_command_line(fmu_dir, short, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    plain = auv_cosim.run(short, fmus=fmu_dir, parameters={"controller.K_P.x": 10.0}, seeds=2)
    assert sorted(os.listdir(tmp_path)) == []
    assert plain.summary["start_values"] == {"controller.K_P.x": 10.0}
    assert plain.seed_statistics["seeds"] == [4, 5] and plain.notes == ()
    out = tmp_path / "api"
    written = auv_cosim.run(short, fmus=fmu_dir, parameters=["controller.K_P.x=10"], seeds=2, out=out, fmt="svg")
    assert written.folder == out and _lock_is_free(out)  # released when the call returns
    assert {k: v for k, v in json.loads((out / "summary.json").read_text()).items() if k not in HOST_KEYS} == \
        {k: v for k, v in plain.summary.items() if k not in HOST_KEYS}
    assert {p.name for p in out.iterdir()} >= {"results.csv", "units.json", "summary.json", "errors.svg",
                                               "path3d.svg", "actuators.svg"}
    saved = plain.save(tmp_path / "saved")
    assert json.loads((saved / "summary.json").read_text())["total_sae"] == plain.total_sae
    assert _lock_is_free(saved)
    assert "| MBC, seed 4 |" in plain.table() and "| MBC, 2 seeds: worst |" in plain.table()
    fig = plain.figure("actuators", tmp_path / "act.pdf")
    assert (tmp_path / "act.pdf").read_bytes().startswith(b"%PDF") and len(fig.axes) >= 3
    with pytest.raises(auv_cosim.AuvCosimError, match="figure 'speed': unknown"):
        plain.figure("speed")
    still = auv_cosim.run(short, fmus=fmu_dir, parameters={"current.force_amplitude": 0.0, "current.V_c": 0.0},
                          seeds=3, stop_time=1.0)
    assert still.seed_statistics is None and "has nothing random" in still.notes[0]


def test_a_failing_run_is_a_result_not_an_exception(fmu_dir, tmp_path):
    # pitched up near the Euler limit and rising: the Vehicle refuses to step past 89 deg
    scen = auv_cosim.scenario_from_dict({"scenario": {"name": "diverge", "duration": 20.0},
                                         "initial": {"theta_deg": -88.0}, "vehicle_parameters": {"nu0.q": 0.05}})
    run = auv_cosim.run(scen, fmus=fmu_dir)
    assert run.failure["component"] == "vehicle" and "pitch theta" in run.failure["message"]
    assert 1 < len(run.series) < 2001 and run.interrupted_by is None


def test_compare_and_sweep_return_their_runs(fmu_dir, short, tmp_path):
    seen = []
    comparison = auv_cosim.compare(short, ["mbc", "smc"], stop_time=10.0, fmus=fmu_dir, out=tmp_path / "cmp",
                                   each=lambda r: seen.append(r.name))
    assert seen == ["mbc", "smc"] == list(comparison.runs)
    assert list(comparison.metrics.index) == ["mbc", "smc"]
    assert comparison.metrics.loc["smc", "total_sae"] == comparison.runs["smc"].total_sae
    assert comparison.table() == (tmp_path / "cmp" / "comparison.md").read_text()
    assert (tmp_path / "cmp" / "smc" / "results.csv").is_file() and _lock_is_free(tmp_path / "cmp")
    comparison.figure("path", tmp_path / "path.png")
    assert (tmp_path / "path.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    sweep = auv_cosim.sweep(dataclasses.replace(auv_cosim.load_scenario(short), duration=5.0),
                            {"current.V_c": [0.0, 0.5]}, workers=0, fmus=fmu_dir)
    assert list(sweep.runs["current.V_c"]) == [0.0, 0.5] and sweep.failed == []
    assert len(sweep.statistics) == 2 and sweep.interrupted_by is None and sweep.folder is None
    assert sweep.runs["total_sae"].iloc[1] != sweep.runs["total_sae"].iloc[0]
    assert len(sweep.figure().axes) == 1


def test_trim_and_validate(fmu_dir):
    report = auv_cosim.trim("table2", pitch=[math.radians(-10.0)])
    assert report["scenario"] == "table2" and report["at_pitch"][0]["pitch"] == math.radians(-10.0)
    assert set(report["at_pitch"][0]) == {"pitch", "thrust", "stern", "rudder", "vertical_speed", "within_limits"}
    findings = auv_cosim.validate(fmu_dir)
    assert len(findings) == 7 and all(f.ok for f in findings)


def test_the_worked_notebook_runs_and_writes_its_figure(fmu_dir, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    from nbclient import NotebookClient
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    parameters = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(parameters) == 1 and 'FMUS = "build/fmus"' in parameters[0].source
    parameters[0].source = (f"FMUS = {str(fmu_dir)!r}\nOUT = {str(tmp_path / 'out')!r}\n"
                            "SPEEDS = [0.0, 0.5, 1.0]\nWORKERS = 0")
    NotebookClient(notebook, timeout=NOTEBOOK_TIMEOUT_S, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert errors == []
    figure = tmp_path / "out" / "current_sweep.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 20_000
    text = "".join(o.get("text", "") for c in notebook.cells if c.cell_type == "code" for o in c.outputs)
    assert "fig4_guided" in text and f"written: {figure}" in text
