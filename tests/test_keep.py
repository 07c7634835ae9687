"""No result is lost or silently replaced, as a user meets it on the command line: a run of
other inputs goes to a new folder and says so, an interrupted rerun keeps the complete run,
an interrupted main job keeps the complete report (and is finished with ``--resume``),
bad arguments are refused before the FMU build, and no command leaves a temporary folder."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auv_cosim.report.output import LOCK

#: Longest a command under test may take (s); a refusal must come long before a build would end.
TIMEOUT_S = 600
#: A refused command must end within this (s): the FMU build it must not start takes 1-2 min here.
REFUSAL_S = 45
#: Poll interval while waiting for a known point of a running command (s).
POLL_S = 0.05
#: The main job of these tests: one scenario, one seed, in this process (3 runs).
MAIN_JOB = ("reproduce", "--only", "fig4", "--seeds", "1", "--workers", "0")


def _cli(*args, cwd: Path | None = None, env: dict | None = None, timeout: float = TIMEOUT_S):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


def _start(*args, cwd: Path | None = None, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (but the lock) and its content."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != LOCK}


def _scenario(folder: Path, seconds: float) -> Path:
    path = folder / "keep.toml"
    path.write_text(f'[scenario]\nname = "keep"\nduration = {seconds}\n')
    return path


def _private_tmp(tmp_path: Path) -> tuple[Path, dict]:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    return tmp, {**os.environ, "TMPDIR": str(tmp)}


def _interrupt_when(proc: subprocess.Popen, ready, sig: int) -> str:
    """Send ``sig`` once ``ready()`` holds (polled), then wait; returns stderr."""
    deadline = time.monotonic() + TIMEOUT_S
    while not ready():
        assert proc.poll() is None, f"ended before the signal: {proc.returncode}\n{proc.stderr.read()}"
        assert time.monotonic() < deadline
        time.sleep(POLL_S)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=TIMEOUT_S)
    assert "Traceback" not in err, err
    return err


def _interrupt_after_line(proc: subprocess.Popen, text: str, sig: int) -> str:
    """Send ``sig`` as soon as a line of stderr holds ``text``; returns all of stderr."""
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if text in line:
            proc.send_signal(sig)
            break
    _, rest = proc.communicate(timeout=TIMEOUT_S)
    err = "".join(seen) + rest
    assert "Traceback" not in err, err
    return err


# --------------------------------------------------------------------------- runs and studies

def _other_inputs_beside(tmp_path: Path, command: tuple, other: tuple, folder: str) -> Path:
    """Run ``command`` into its default folder ``results/<folder>``, then with the options
    ``other``: the second run goes to ``results/<folder>-2`` and says so, the first stays byte
    for byte; returns the second's folder."""
    assert _cli(*command, cwd=tmp_path).returncode == 0
    first = tmp_path / "results" / folder
    before = _files(first)
    proc = _cli(*command, *other, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"results/{folder} holds the results of another run; this one goes to results/{folder}-2" in proc.stderr
    assert _files(first) == before
    return first.with_name(f"{folder}-2")


def test_a_run_of_other_inputs_goes_to_a_new_folder_and_says_so(fmu_dir, tmp_path):
    common = ("run", _scenario(tmp_path, 5.0), "--fmus", fmu_dir, "--quiet")
    second = _other_inputs_beside(tmp_path, common, ("-p", "controller.K_P.x=10"), "keep-mbc")
    assert json.loads((second / "summary.json").read_text())["start_values"] == {"controller.K_P.x": 10.0}
    again = _cli(*common, cwd=tmp_path)  # the same inputs again: their own folders
    assert again.returncode == 0 and "holds the results of another run" not in again.stderr
    again = _cli(*common, "-p", "controller.K_P.x=10", cwd=tmp_path)
    assert again.returncode == 0 and "this one goes to results/keep-mbc-2" in again.stderr
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["keep-mbc", "keep-mbc-2"]
    named = _cli(*common, "--controller", "pid", "--out", tmp_path / "results" / "keep-mbc", cwd=tmp_path)
    assert named.returncode == 2 and "holds the results of another run" in named.stderr  # a folder the user names


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_rerun_keeps_the_complete_run(fmu_dir, tmp_path, sig):
    scen = _scenario(tmp_path, 300.0)
    out = tmp_path / "o"
    command = ("run", scen, "--fmus", fmu_dir, "--out", out, "--quiet")
    assert _cli(*command).returncode == 0
    before = _files(out)
    assert json.loads(before["summary.json"])["interrupted"] is False
    tmp, env = _private_tmp(tmp_path)
    proc = _start(*command, env=env)
    err = _interrupt_when(proc, lambda: any(p.name.startswith("auv_Vehicle_") for p in tmp.iterdir()), sig)
    assert proc.returncode == 128 + sig, err
    assert f"{out} keeps the complete earlier run of the same inputs" in err
    assert _files(out) == before
    assert not list(tmp.iterdir()) and sorted(p.name for p in tmp_path.iterdir()) == ["keep.toml", "o", "tmp"]


def test_a_second_study_of_other_inputs_goes_to_a_new_folder(fmu_dir, tmp_path):
    scen = _scenario(tmp_path, 2.0)
    tune = ("tune", scen, "--controller", "pid", "--workers", "0", "--fmus", fmu_dir, "--quiet")
    second = _other_inputs_beside(tmp_path, tune, ("--levels", "paper"), "keep-tune-pid")
    assert json.loads((second / "tune.json").read_text())["levels_from"].startswith("the paper's levels")
    sweep = ("sweep", scen, "--vary", "seed=1,2", "--workers", "0", "--fmus", fmu_dir, "--quiet")
    second = _other_inputs_beside(tmp_path, sweep, ("--seeds", "2"), "keep-sweep")
    assert json.loads((second / "sweep.json").read_text())["seeds"] == 2


# --------------------------------------------------------------------------- the main job

@pytest.fixture(scope="module")
def main_job(tmp_path_factory, fmu_dir):
    """A complete main job (fig4, one seed) in ``results/`` of a folder; tests work on copies."""
    home = tmp_path_factory.mktemp("main")
    done = _cli(*MAIN_JOB, "--fmus", fmu_dir, "--quiet", cwd=home)
    assert done.returncode == 0, done.stderr
    return home


def _copy(main_job: Path, tmp_path: Path) -> Path:
    home = tmp_path / "home"
    shutil.copytree(main_job, home)
    return home


def _tables(readme: str) -> list[str]:
    """The README but its footer (the wall time and the job's history)."""
    return [line for line in readme.splitlines() if " runs (" not in line]


def test_compare_does_not_replace_the_main_jobs_folder(main_job, fmu_dir, tmp_path):
    home = _copy(main_job, tmp_path)
    before = _files(home / "results")
    proc = _cli("compare", "fig4", "--controllers", "mbc", "--stop-time", "2", "--fmus", fmu_dir, "--quiet", cwd=home)
    assert proc.returncode == 0, proc.stderr
    assert "results/fig4-compare holds the results of another run; this one goes to results/fig4-compare-2" \
        in proc.stderr
    assert {k: v for k, v in _files(home / "results").items() if not k.startswith("fig4-compare-2/")} == before
    assert (home / "results" / "fig4-compare-2" / "mbc" / "summary.json").is_file()


def test_the_main_job_refuses_another_commands_folder_before_the_build(fmu_dir, tmp_path):
    assert _cli("compare", "fig4", "--controllers", "mbc", "--stop-time", "2", "--fmus", fmu_dir, "--quiet",
                cwd=tmp_path).returncode == 0
    before = _files(tmp_path / "results")
    fresh = tmp_path / "fresh-fmus"
    proc = _cli(*MAIN_JOB, "--fmus", fresh, cwd=tmp_path, timeout=REFUSAL_S)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "results/fig4-compare holds results that are not the main job's" in proc.stderr
    assert _files(tmp_path / "results") == before and not fresh.exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_main_job_keeps_the_complete_report_and_resumes(main_job, fmu_dir, tmp_path, sig):
    home = _copy(main_job, tmp_path)
    results = home / "results"
    before = _files(results)
    proc = _start(*MAIN_JOB, "--fmus", fmu_dir, cwd=home)
    err = _interrupt_after_line(proc, "[1/3]", sig)
    assert proc.returncode == 128 + sig, err
    assert "results/README.md keeps the previous complete main job" in err
    assert _files(results) == {**before, **{k: v for k, v in _files(results).items() if k.startswith("partial/")}}
    partial = (results / "partial" / "README.md").read_text()
    assert partial.startswith("# Results of `auv-cosim reproduce`\n\n**Partial: the main job was interrupted by ")
    assert "after 1 of 3 runs" in partial and "Not run yet: fig4 (" in partial
    assert "`auv-cosim reproduce --resume --only fig4 --seeds 1` finishes the job" in partial
    first = next(p.parent for p in (results / "partial").rglob("summary.json"))
    kept = _files(first)
    resumed = _cli("reproduce", "--resume", "--only", "fig4", "--seeds", "1", "--workers", "0", "--fmus", fmu_dir,
                   cwd=home)
    assert resumed.returncode == 0, resumed.stderr
    assert "--resume: 1 of 3 runs finished before with the same inputs; 2 to run" in resumed.stderr
    assert "[2/2]" in resumed.stderr and "[3/" not in resumed.stderr
    assert not (results / "partial").exists()
    assert _files(results / first.relative_to(results / "partial")) == kept  # not run again
    readme = (results / "README.md").read_text()
    assert "Partial" not in readme and _tables(readme) == _tables(before["README.md"].decode())
    for name in ("errors.png", "path3d.png", "actuators.png", "comparison.md"):  # drawn from the kept CSV: the same
        assert (results / "fig4-compare" / name).read_bytes() == before[f"fig4-compare/{name}"], name


def test_an_interrupted_first_main_job_says_it_is_partial(fmu_dir, tmp_path):
    proc = _start(*MAIN_JOB, "--fmus", fmu_dir, cwd=tmp_path)
    err = _interrupt_after_line(proc, "[1/3]", signal.SIGTERM)
    assert proc.returncode == 128 + signal.SIGTERM, err
    readme = (tmp_path / "results" / "README.md").read_text()
    assert readme.startswith("# Results of `auv-cosim reproduce`\n\n**Partial: the main job was interrupted by "
                             "SIGTERM after 1 of 3 runs.** This report holds only the finished runs: fig4 (")
    assert readme.count("| fig4 | ") == 2  # one run in each table
    assert "results/README.md is marked partial" in err
    again = _cli(*MAIN_JOB, "--resume", "--fmus", fmu_dir, "--quiet", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    readme = (tmp_path / "results" / "README.md").read_text()
    assert "Partial" not in readme and readme.count("| fig4 | ") == 6
    assert json.loads((tmp_path / "results" / ".auv-cosim-job.json").read_text())["complete"] is True
    nothing = _cli(*MAIN_JOB, "--resume", "--fmus", fmu_dir, cwd=tmp_path, timeout=REFUSAL_S)
    assert nothing.returncode == 2 and "holds no interrupted main job" in nothing.stderr


def test_runs_that_finish_after_the_signal_are_in_the_report(fmu_dir, tmp_path):
    """On two workers a run still going when the signal comes may finish and be written: the
    report holds every run whose folder was written."""
    proc = _start("reproduce", "--only", "fig4", "--seeds", "1", "--workers", "2", "--fmus", fmu_dir, cwd=tmp_path)
    err = _interrupt_after_line(proc, "[1/3]", signal.SIGINT)
    assert proc.returncode == 130, err
    results = tmp_path / "results"
    written = sorted(p.parent.name.upper() for p in results.glob("fig4-compare/*/summary.json"))
    readme = (results / "README.md").read_text()
    listed = sorted(line.split("|")[2].strip() for line in readme.splitlines()
                    if line.startswith("| fig4 | ") and "seeds" not in line)
    assert written and listed == sorted(written * 2)  # both tables


# --------------------------------------------------------------------------- arguments before the build

def _a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a-file"
    path.write_text("not a folder")
    return path


BAD = {
    "run --out a file": lambda f: ("run", "fig4", "--out", f),
    "run -p no such parameter": lambda f: ("run", "fig4", "-p", "controller.no_such=1"),
    "run --controller-fmu a text file": lambda f: ("run", "fig4", "--controller-fmu", f),
    "compare --out below a file": lambda f: ("compare", "fig4", "--out", f / "x"),
    "tune --out a file": lambda f: ("tune", "fig4", "--controller", "pid", "--out", f),
    "sweep --out a file": lambda f: ("sweep", "fig4", "--vary", "seed=1,2", "--out", f),
    "sweep --scheduler udp": lambda f: ("sweep", "fig4", "--vary", "seed=1,2", "--scheduler", "udp://host:1"),
    "envelope --out a file": lambda f: ("envelope", "fig4", "--out", f),
    "reproduce --out a file": lambda f: ("reproduce", "--out", f),
    "reproduce --scheduler no port": lambda f: ("reproduce", "--scheduler", "tcp://host"),
    "reproduce --resume without a job": lambda f: ("reproduce", "--resume", "--out", f.with_name("none")),
    "export --ssp below a file": lambda f: ("export", "fig4", "--ssp", f / "x.ssp"),
    "export --osp a file": lambda f: ("export", "fig4", "--osp", f),
    "bench --sweep-seconds not whole": lambda f: ("bench", "--sweep-seconds", "0.005"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_arguments_are_refused_before_the_fmu_build(case, tmp_path):
    fresh = tmp_path / "fmus"
    proc = _cli(*BAD[case](_a_file(tmp_path)), "--fmus", fresh, cwd=tmp_path, timeout=REFUSAL_S)
    assert proc.returncode == 2 and proc.stderr.startswith("auv-cosim: error: "), proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert not fresh.exists()  # nothing built
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]  # nothing created


# --------------------------------------------------------------------------- temporary folders

def test_no_command_leaves_a_temporary_folder(fmu_dir, tmp_path):
    """Every command with a private TMPDIR, a fresh build among them: TMPDIR is empty after each."""
    tmp, env = _private_tmp(tmp_path)
    scen = _scenario(tmp_path, 2.0)
    work = tmp_path / "work"
    work.mkdir()
    fmus = ("--fmus", fmu_dir)
    commands = [
        ("build", "--out", tmp_path / "built", "--quiet"),
        ("run", scen, *fmus, "--quiet"),
        ("compare", scen, "--controllers", "mbc,pid", *fmus, "--quiet"),
        ("export", scen, "--ssp", tmp_path / "keep.ssp", "--osp", tmp_path / "osp", *fmus),
        ("run", tmp_path / "keep.ssp", "--quiet"),
        ("validate", tmp_path / "keep.ssp"),
        ("list", "parameters", "MBC", *fmus),
        ("host-env", *fmus),
        ("roll", "--json"),
        ("trim", "fig11"),
        ("tune", scen, "--controller", "pid", "--workers", "0", *fmus, "--quiet"),
        ("sweep", scen, "--vary", "seed=1,2", "--workers", "2", *fmus, "--quiet"),
        ("envelope", scen, "--recommended", scen, "--speeds", "0", "--directions", "0", "--from-s", "0",
         "--workers", "0", *fmus, "--quiet"),
        ("reproduce", "--only", "fig8", "--seeds", "1", "--workers", "0", *fmus, "--quiet"),
    ]
    for command in commands:
        proc = _cli(*command, cwd=work, env=env)
        assert proc.returncode == 0, (command, proc.stderr[-2000:])
        assert not list(tmp.iterdir()), (command, [p.name for p in tmp.iterdir()])


# --------------------------------------------------------------------------- the main job's folder

def test_a_commit_cut_short_is_finished_by_the_next_job(tmp_path):
    """A kill while a complete job was moved into place (one folder moved, the next one's old
    copy put aside): the next job finishes the move; another command's folder stays."""
    from auv_cosim.studies import jobfolder
    out = tmp_path / "results"
    partial = out / jobfolder.PARTIAL
    entries = ["fig4-compare", jobfolder.ROLL, jobfolder.README, jobfolder.JOB]
    for root, text in ((out, "old"), (partial, "new")):
        for name in entries[:2]:
            (root / name).mkdir(parents=True)
            (root / name / "comparison.md").write_text(text)
        (root / jobfolder.README).write_text(text)
        jobfolder.write_record(root, {"complete": True, "text": text})
    (out / "fig4-mbc").mkdir()  # a run of another command
    (partial / jobfolder.COMMIT).write_text(json.dumps({"entries": entries}))
    aside = partial / jobfolder._PREVIOUS
    aside.mkdir()
    os.rename(out / "fig4-compare", aside / "fig4-compare")
    os.rename(partial / "fig4-compare", out / "fig4-compare")
    os.rename(out / jobfolder.ROLL, aside / jobfolder.ROLL)
    assert jobfolder.finish_commit(out)
    assert not partial.exists() and (out / "fig4-mbc").is_dir()
    for name in entries[:2]:
        assert (out / name / "comparison.md").read_text() == "new", name
    assert (out / jobfolder.README).read_text() == "new" and jobfolder.read_job(out)["text"] == "new"
    assert not jobfolder.finish_commit(out)


def test_a_report_without_a_record_counts_as_complete(tmp_path):
    """A results/ of a version that kept no job record: its report is protected like a complete one."""
    from auv_cosim.studies import jobfolder
    (tmp_path / jobfolder.README).write_text("# Results")
    assert jobfolder.job_folder(tmp_path, resume=False) == tmp_path / jobfolder.PARTIAL
    jobfolder.write_record(tmp_path, {"complete": False})
    assert jobfolder.job_folder(tmp_path, resume=False) == tmp_path
    assert jobfolder.job_folder(tmp_path, resume=True) == tmp_path
