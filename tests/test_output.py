"""Result folders: claimed and locked before a run, committed at once, never a mix of two
runs (also after ``kill -9`` at a random moment), never touching files the tool did not write."""
from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auv_cosim.report import output
from auv_cosim.report.output import LOCK, OutputError, WriteError, claim, staged


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_folder(folder: Path) -> dict | None:
    """The folder's record if the folder is one complete (or marked partial) set of results,
    None if it holds no results; fails on any mix: a file the record does not list, a listed
    file missing or different, a CSV whose rows disagree with the summary."""
    entries = {p.name for p in folder.iterdir()} - {LOCK} if folder.exists() else set()
    if "summary.json" not in entries:
        assert not entries - {n for n in entries if n.startswith(".auv-cosim-probe-")}, entries
        return None
    summary = json.loads((folder / "summary.json").read_text())
    files = summary["files"]
    assert entries == set(files) | {"summary.json"}, entries ^ (set(files) | {"summary.json"})
    for name, info in files.items():
        assert (folder / name).stat().st_size == info["bytes"] and _sha(folder / name) == info["sha256"], name
    rows = (folder / "results.csv").read_text().count("\n") - 1
    assert rows == summary["steps"] + 1
    return summary


def _run(scenario: Path, out: Path, fmu_dir: Path, controller: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", str(scenario), "--controller", controller,
                             "--fmus", str(fmu_dir), "--out", str(out), "--quiet", "--force"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig, kills", [(signal.SIGKILL, 10), (signal.SIGTERM, 4)], ids=["SIGKILL", "SIGTERM"])
def test_a_kill_at_a_random_moment_never_leaves_a_mixed_folder(sig, kills, tmp_path, fmu_dir):
    """Runs of two controllers into one folder, each killed at a random moment of its life
    (start-up, run, writing, commit): the folder is each time the previous complete run,
    the new complete run, or (SIGTERM) the new run marked interrupted."""
    scenario = tmp_path / "k.toml"
    scenario.write_text('[scenario]\nname = "k"\nduration = 30.0\n')
    out = tmp_path / "out"
    start = time.monotonic()
    first = _run(scenario, out, fmu_dir, "mbc")
    assert first.wait(timeout=120) == 0, first.stderr.read()
    life = time.monotonic() - start  # how long a whole run takes here
    previous = check_folder(out)
    rng = random.Random(20240611 + sig)
    for k in range(kills):
        controller = ("pid", "mbc")[k % 2]
        proc = _run(scenario, out, fmu_dir, controller)
        time.sleep(rng.uniform(0.2, 1.4) * life)
        proc.send_signal(sig)
        code = proc.wait(timeout=120)
        err = proc.stderr.read()
        assert "Traceback" not in err, err
        now = check_folder(out)
        if now == previous:  # stopped before its commit: the previous run, whole
            assert code != 0
        else:  # the new run, complete or (a handled signal only) marked interrupted
            assert now["controller"] == controller, now
            assert sig != signal.SIGKILL or not now["interrupted"]
        previous = now
    final = _run(scenario, out, fmu_dir, "mbc")
    assert final.wait(timeout=120) == 0
    check_folder(out)
    assert not [p.name for p in tmp_path.iterdir() if "staging" in p.name]  # leftovers of killed runs removed


def _results(stage, text: str, extra: str | None = None) -> None:
    (stage.path("results.csv")).write_text(text)
    if extra:
        stage.path(extra).write_text(extra)
    stage.write_record({"scenario": "s", "controller": "mbc", "coupling": "gauss-seidel"})


def test_the_commit_swaps_the_folder_and_removes_stale_files(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _results(stage, "old", "old.png")
    inode = folder.stat().st_ino
    with staged(folder, record="summary.json") as stage:
        _results(stage, "new")
    assert folder.stat().st_ino != inode  # swapped in as a whole
    assert sorted(p.name for p in folder.iterdir()) == [LOCK, "results.csv", "summary.json"]
    assert (folder / "results.csv").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_files_the_tool_did_not_write_are_kept(tmp_path):
    """A user's file in the folder: the commit is per file then, and leaves it alone."""
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _results(stage, "old", "old.png")
    (folder / "my notes.txt").write_text("mine")
    with staged(folder, record="summary.json") as stage:
        _results(stage, "new")
    assert (folder / "my notes.txt").read_text() == "mine"
    assert not (folder / "old.png").exists() and (folder / "results.csv").read_text() == "new"


def test_without_an_atomic_swap_the_commit_is_per_file(tmp_path, monkeypatch):
    monkeypatch.setattr(output, "_exchange", lambda a, b: False)
    folder = tmp_path / "run"
    for text, extra in (("old", "old.png"), ("new", None)):
        with staged(folder, record="summary.json") as stage:
            _results(stage, text, extra)
    assert sorted(p.name for p in folder.iterdir()) == [LOCK, "results.csv", "summary.json"]
    record = json.loads((folder / "summary.json").read_text())
    assert record["files"]["results.csv"]["sha256"] == hashlib.sha256(b"new").hexdigest()


def test_a_failed_write_keeps_the_previous_results(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _results(stage, "old")
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.name != LOCK}
    with pytest.raises(WriteError, match=f"cannot write the results to {folder}: No space left on device"):
        with staged(folder, record="summary.json") as stage:
            stage.path("results.csv").write_text("half")
            raise OSError(28, "No space left on device")
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.name != LOCK} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_record_is_last_and_names_every_file(tmp_path):
    with staged(tmp_path / "run", record="summary.json") as stage:
        stage.path("results.csv").write_text("x")
        stage.write_record({"a": 1})
        with pytest.raises(RuntimeError, match="nothing may follow"):
            stage.path("late.png")
    with pytest.raises(ValueError, match="not a plain result file name"):
        with staged(tmp_path / "other", record="summary.json") as stage:
            stage.path("../escape.csv")


def test_claim_refuses_another_run_and_a_busy_folder(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _results(stage, "old")
    with pytest.raises(OutputError, match="holds the results of another run"):
        claim(folder, record="summary.json", identity={"scenario": "s", "controller": "pid"})
    with pytest.raises(OutputError, match="another kind of study"):
        claim(folder, record="tune.json", identity={"scenario": "s"})
    held = claim(folder, record="summary.json", identity={"scenario": "s", "controller": "mbc"})
    try:
        holder = subprocess.run([sys.executable, "-c", "from auv_cosim.report.output import claim; import sys; "
                                 f"claim({str(folder)!r})"], capture_output=True, text=True, timeout=60)
        assert holder.returncode == 1 and f"being written by another auv-cosim process (pid {os.getpid()})" in \
            holder.stderr
    finally:
        held.release()


# --------------------------------------------------------------------------- inputs: new folders, kept runs

def _record(stage, inputs: str, *, interrupted: bool = False, text: str = "csv") -> None:
    stage.path("results.csv").write_text(text)
    stage.write_record({"scenario": "s", "controller": "mbc", output.INPUTS: inputs, "interrupted": interrupted,
                        "failure": None})


def _ident(inputs: str) -> dict:
    return {"scenario": "s", output.INPUTS: inputs}


def test_a_default_folder_of_another_run_sends_the_run_to_a_numbered_folder(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _record(stage, "a")
    other = claim(folder, record="summary.json", identity=_ident("b"), numbered=True)
    try:
        assert other.path == tmp_path / "run-2" and other.asked == folder
        with staged(other.path, record="summary.json") as stage:
            _record(stage, "b")
    finally:
        other.release()
    for inputs, where in (("a", "run"), ("b", "run-2"), ("c", "run-3")):  # the same run's folder, or the next free
        held = claim(folder, record="summary.json", identity=_ident(inputs), numbered=True)
        held.release()
        assert held.path == tmp_path / where
    with pytest.raises(OutputError, match="holds the results of another run"):  # a folder named by the user
        claim(folder, record="summary.json", identity=_ident("b"))
    assert not (tmp_path / "run-3").exists()  # claimed and left empty: removed again


def test_a_record_without_inputs_is_another_run(tmp_path):
    """Results of a version that kept no fingerprint are never taken for the same run."""
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _results(stage, "old")
    with pytest.raises(OutputError, match="holds the results of another run"):
        claim(folder, record="summary.json", identity={"scenario": "s", output.INPUTS: "x"})


def test_a_partial_rerun_keeps_the_complete_run_and_force_replaces_it(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _record(stage, "a", text="complete")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    held = claim(folder, record="summary.json", identity=_ident("a"))
    try:
        with staged(folder, record="summary.json") as stage:
            _record(stage, "a", interrupted=True, text="partial")
        assert held.kept
    finally:
        held.release()
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # the partial run's staging folder is gone
    with staged(folder, record="summary.json") as stage:  # a complete rerun replaces it
        _record(stage, "a", text="again")
    assert (folder / "results.csv").read_text() == "again"
    forced = claim(folder, record="summary.json", identity=_ident("a"), force=True)
    try:
        with staged(folder, record="summary.json") as stage:
            _record(stage, "a", interrupted=True, text="partial")
        assert not forced.kept
    finally:
        forced.release()
    assert (folder / "results.csv").read_text() == "partial"


def test_a_partial_run_replaces_a_partial_or_failed_one(tmp_path):
    folder = tmp_path / "run"
    with staged(folder, record="summary.json") as stage:
        _record(stage, "a", interrupted=True, text="first")
    with staged(folder, record="summary.json") as stage:
        _record(stage, "a", interrupted=True, text="second")
    assert (folder / "results.csv").read_text() == "second"


def test_a_folder_without_record_keeps_its_complete_results_too(tmp_path):
    folder = tmp_path / "cmp"
    with staged(folder, about={output.INPUTS: "a", "interrupted": False}) as stage:
        stage.write_text("comparison.md", "complete")
    with staged(folder, about={output.INPUTS: "a", "interrupted": True}) as stage:
        stage.write_text("comparison.md", "partial")
    assert (folder / "comparison.md").read_text() == "complete"
    with pytest.raises(OutputError, match="holds the results of another run"):
        claim(folder, identity={output.INPUTS: "b"})


def test_the_fingerprint_tells_every_input_apart():
    from auv_cosim.inputs.scenario import load_scenario
    fig4 = load_scenario("fig4")
    assert output.fingerprint(fig4) == output.fingerprint(load_scenario("fig4"))
    assert output.fingerprint(fig4) != output.fingerprint(fig4.with_controller("pid"))
    assert output.fingerprint({"K_P.x": 10}) != output.fingerprint({"K_P.x": 10.0})  # an Integer is not a Real
    assert output.fingerprint(0.1 + 0.2) != output.fingerprint(0.3)
    with pytest.raises(TypeError, match="no fingerprint of a object"):
        output.fingerprint(object())


def test_an_output_path_is_checked_without_creating_anything(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is not a folder"):
        output.check_target(tmp_path / "file" / "x.ssp", folder=False)
    with pytest.raises(OutputError, match="exists and is not a folder"):
        output.check_target(tmp_path / "file", folder=True)
    with pytest.raises(OutputError, match="exists and is not a file"):
        output.check_target(tmp_path, folder=False)
    output.check_target(tmp_path / "new" / "deeper", folder=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
