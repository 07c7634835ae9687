"""A user's own controller FMU (docs/examples/own_controller/own_pd.py, documented in
docs/guide/own-controller.md), built with ``pythonfmu build`` and swapped in for the
controller of fig4 with ``--controller-fmu``, as a user does; and the option's checks."""
import ast
import csv
import importlib.util
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "own_controller" / "own_pd.py"
#: The console script next to this Python (the command a user types).
AUV_COSIM = Path(sys.executable).with_name("auv-cosim")


def _auv_cosim(*args, cwd):
    command = [str(AUV_COSIM)] if AUV_COSIM.is_file() else [sys.executable, "-m", "auv_cosim.cli"]
    return subprocess.run([*command, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def own_fmu(tmp_path_factory):
    """OwnPD.fmu, built from the example by PythonFMU's own command into a temp folder."""
    out = tmp_path_factory.mktemp("own_controller")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(EXAMPLE), "-d", str(out)],
                          capture_output=True, text=True, cwd=out, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    fmu = out / "OwnPD.fmu"
    assert fmu.is_file()
    return fmu


@pytest.fixture(scope="module")
def fig4_own(own_fmu, fmu_dir, tmp_path_factory):
    """fig4 with OwnPD in the controller's place: the folder and the command's output."""
    work = tmp_path_factory.mktemp("fig4_own")
    proc = _auv_cosim("run", "fig4", "--controller-fmu", str(own_fmu), "--fmus", str(fmu_dir),
                      "--out", str(work / "out"), "--json", cwd=work)
    assert proc.returncode == 0, proc.stderr
    return work / "out", json.loads(proc.stdout)


def _law():
    spec = importlib.util.spec_from_file_location("own_pd_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_example_imports_nothing_of_the_project():
    tree = ast.parse(EXAMPLE.read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported == {"math", "pythonfmu"}


def test_the_users_fmu_runs_fig4_to_the_end_and_tracks_within_what_was_measured(fig4_own):
    folder, summary = fig4_own
    assert summary["controller"] == "OwnPD" and summary["controller_fmu"].endswith("OwnPD.fmu")
    assert summary["failure"] is None and not summary["interrupted"]
    assert summary["steps"] == 20000 and summary["duration_s"] == pytest.approx(200.0)
    assert summary["saturation_percent"] == {"thrust": None, "stern": None, "rudder": None}  # no such outputs
    # measured on 2026-12-20 (docs/guide/own-controller.md): 0.115, 0.166, 0.152 m, 0.58 and 1.11 deg,
    # total SAE 397.9; the bounds leave a margin of about a third
    w = summary["window_metrics"]
    assert w["x"]["max_abs"] < 0.15 and w["y"]["max_abs"] < 0.22 and w["z"]["max_abs"] < 0.2
    assert np.degrees(w["theta"]["max_abs"]) < 0.8 and np.degrees(w["psi"]["max_abs"]) < 1.5
    assert summary["total_sae"] < 450.0
    assert summary["within_limits"] and not summary["diverged"]
    # the figures are drawn for it like for any run
    assert {"errors.png", "path3d.png", "actuators.png", "results.csv", "units.json"} <= {
        p.name for p in folder.iterdir()}


def test_the_commands_are_the_users_law_on_the_recorded_inputs(fig4_own):
    folder, _ = fig4_own
    with open(folder / "results.csv", newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        data = np.array([[float(v) for v in row] for row in rows])
    column = {name: k for k, name in enumerate(header)}
    assert not any(name.startswith("controller.saturation") for name in header)  # not the project's MBC
    law = _law()
    defaults = {name: start for name, (start, _) in law.PARAMETERS.items()}
    sources = {"eta": "vehicle", "eta_dot": "vehicle", "nu": "vehicle", "ref": "guidance", "ref_dot": "guidance"}
    expected = []
    for row in data:
        values = dict(defaults)
        for name in law.INPUTS:
            values[name] = row[column[f"{sources[name.split('.')[0]]}.{name}"]]
        expected.append(law.command(values))
    recorded = data[:, [column[f"controller.{name}"] for name in law.OUTPUTS]]
    assert np.abs(recorded - np.array(expected)).max() < 1e-9
    assert np.abs(recorded[:, 1:]).max() > 0.1  # the fins did work


def test_start_values_reach_the_users_fmu(own_fmu, fmu_dir, tmp_path):
    proc = _auv_cosim("run", "fig4", "--controller-fmu", str(own_fmu), "-p", "controller.fin_max=0.2",
                      "--stop-time", "60", "--fmus", str(fmu_dir), "--out", str(tmp_path / "run"), "--json",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["start_values"] == {"controller.fin_max": 0.2}
    with open(tmp_path / "run" / "results.csv", newline="") as f:
        rudder = np.array([float(row["controller.cmd.rudder"]) for row in csv.DictReader(f)])
    assert np.abs(rudder).max() == pytest.approx(0.2)  # the rudder saturates at the limit given (25 deg without)


def test_compare_runs_the_users_fmu_beside_the_mbc(own_fmu, fmu_dir, tmp_path):
    proc = _auv_cosim("compare", "fig4", "--controllers", "mbc", "--controller-fmu", str(own_fmu),
                      "--stop-time", "60", "--fmus", str(fmu_dir), "--out", str(tmp_path / "cmp"), "--json",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert [run["controller"] for run in json.loads(proc.stdout)["runs"]] == ["mbc", "OwnPD"]
    assert {"mbc", "OwnPD", "comparison.md", "errors.png"} <= {p.name for p in (tmp_path / "cmp").iterdir()}
    comparison = (tmp_path / "cmp" / "comparison.md").read_text()
    assert "| MBC |" in comparison and "| OWNPD |" in comparison


def _edited(fmu: Path, target: Path, old: bytes, new: bytes) -> Path:
    """A copy of the FMU with ``old`` replaced by ``new`` in its model description."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                assert old in data
                data = data.replace(old, new)
            out.writestr(item, data)
    return target


@pytest.mark.parametrize("make, message", [
    (lambda fmu, d: _edited(fmu, d / "NoRudder.fmu", b'name="cmd.rudder"', b'name="cmd.rudder_angle"'),
     "no Real output cmd.rudder; a controller FMU must have the outputs cmd.thrust [N], cmd.stern [rad], "
     "cmd.rudder [rad]"),
    (lambda fmu, d: _edited(fmu, d / "Yaw.fmu", b'name="eta.psi"', b'name="eta.yaw"'),
     "input eta.yaw is not an output of the other components (vehicle, current, reference, guidance)"),
    (lambda fmu, d: _edited(fmu, d / "Blind.fmu", b'name="eta.', b'name="pose.'),
     "no input eta.*; a controller needs the measured pose"),
    (lambda fmu, d: shutil.copy(fmu, d / "MBC.fmu"), "MBC is the name of one of this project's FMUs"),
    (lambda fmu, d: d / "Missing.fmu", "not found"),
    (lambda fmu, d: (d / "Text.fmu").write_text("not an FMU") and d / "Text.fmu", "invalid model description"),
])
def test_an_unusable_controller_fmu_is_one_line_naming_it_and_nothing_is_written(own_fmu, fmu_dir, tmp_path,
                                                                                 make, message):
    path = Path(make(own_fmu, tmp_path))
    proc = _auv_cosim("run", "fig4", "--controller-fmu", str(path), "--fmus", str(fmu_dir),
                      "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"auv-cosim: error: --controller-fmu '{path}': ") and message in lines[0]
    assert not (tmp_path / "out").exists()


def test_controller_fmu_does_not_mix_with_controller_twice_or_with_an_ssp(own_fmu, fmu_dir, tmp_path):
    proc = _auv_cosim("run", "fig4", "--controller", "pid", "--controller-fmu", str(own_fmu), cwd=tmp_path)
    assert proc.returncode == 2 and "give --controller or --controller-fmu, not both" in proc.stderr
    proc = _auv_cosim("compare", "fig4", "--controller-fmu", str(own_fmu), "--controller-fmu", str(own_fmu),
                      "--fmus", str(fmu_dir), cwd=tmp_path)
    assert proc.returncode == 2 and "two runs named 'OwnPD'" in proc.stderr
    (tmp_path / "x.ssp").write_bytes(b"")
    proc = _auv_cosim("run", "x.ssp", "--controller-fmu", str(own_fmu), cwd=tmp_path)
    assert proc.returncode == 2 and "--controller-fmu does not apply to an .ssp file" in proc.stderr
    assert not (tmp_path / "results").exists()
