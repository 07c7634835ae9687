"""Where the main job writes, and how an interrupted one is finished (``reproduce --resume``).

The main job's results under ``--out`` (``results/``) are a folder per scenario
(``<scenario>-compare/``), ``roll/``, ``README.md`` and the job's record
``.auv-cosim-job.json`` (complete or not, the runs it holds). Other commands' results may
live in the same folder; the job never touches them, and it refuses to start (unless
``force``) where a folder it would write holds results of another command.

* Where ``--out`` holds no complete main job, the job writes there directly. Interrupted,
  its README says at its top that it is partial, which runs it holds and how to resume.
* Where it holds one, the new job writes into ``--out/partial/``, and only a complete job
  is moved into place (:func:`commit`): folder by folder, the README and the record last.
  A commit cut short (``kill -9`` in those milliseconds) is finished by the next
  ``reproduce`` (:func:`finish_commit`). Interrupted, the previous complete job stays as it
  was and the partial one waits in ``partial/`` (its own README says so).
* Every finished run is noted in the job's journal (``.auv-cosim-journal.jsonl``, one JSON
  line per run: its label, the fingerprint of its inputs and, for the runs of other seeds,
  which write no files, its summary). ``--resume`` takes a finished run from its folder (a
  record of the same inputs that is not interrupted) or from the journal instead of running
  it again; a run whose inputs differ runs again.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..engine import signals
from ..report.output import INPUTS, OutputError, held_record, write_file

#: The main job's record in its folder.
JOB = ".auv-cosim-job.json"
#: The job's journal of finished runs.
JOURNAL = ".auv-cosim-journal.jsonl"
#: The folder under ``--out`` where a job runs while ``--out`` holds a complete one.
PARTIAL = "partial"
#: The list of entries being moved into place (present only during a commit).
COMMIT = ".auv-cosim-commit.json"
#: Where a commit puts the previous job's entries (removed with the staging folder).
_PREVIOUS = ".previous"
#: What the main job's folders say of themselves (their hidden list of files, ``job``).
MADE_BY = "reproduce"
#: The folder of the roll analysis.
ROLL = "roll"
README = "README.md"
#: Where the main job's time went (written by the job beside its README).
TIMING = "timing.json"


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_job(folder: Path) -> dict | None:
    """The job record of a folder (None: none)."""
    record = _read_json(Path(folder) / JOB)
    return record if isinstance(record, dict) else None


def holds_complete_job(out: Path) -> bool:
    """Whether ``out`` holds a complete main job: a README and a record that says complete, or
    a README of a version that kept no record."""
    if not (out / README).is_file():
        return False
    job = read_job(out)
    return job is None or job.get("complete") is True


def job_folder(out: Path, resume: bool) -> Path:
    """Where the job writes: ``out``, or ``out/partial`` while ``out`` holds a complete job
    (with ``resume``: where the interrupted job is; none is an :class:`OutputError`)."""
    out, partial = Path(out), Path(out) / PARTIAL
    if resume:
        for folder in (partial, out):
            job = read_job(folder)
            if job is not None and job.get("complete") is False:
                return folder
        raise OutputError(f"--resume: {out} holds no interrupted main job (start one without --resume)")
    return partial if holds_complete_job(out) else out


def _made_by_job(out: Path, name: str) -> bool:
    """Whether the entry ``name`` of ``out`` is the main job's (or absent)."""
    entry = out / name
    if not os.path.lexists(entry):
        return True
    if not entry.is_dir() or entry.is_symlink():
        return False
    about = held_record(entry)
    if about is not None and about.get("job") == MADE_BY:
        return True
    if about is not None and (INPUTS in about or "job" in about):  # another command's results
        return False
    # no list of its own (the job's folder before its comparison is written) or one of a
    # version that kept none: the job's where --out holds a job
    return read_job(out) is not None or (out / README).is_file()


def check_entries(out: Path, target: Path, names: Iterable[str], force: bool) -> None:
    """Refuse (unless ``force``) where a folder the job writes holds results of another
    command; a ``partial/`` that is not a job's is refused even so (the job would remove it)."""
    if target.name == PARTIAL and target.is_dir() and read_job(target) is None and any(target.iterdir()):
        raise OutputError(f"{target} holds files that are not the main job's; the main job works there while "
                          f"{out} holds a complete one: move them or choose another --out")
    for name in [f"{n}-compare" for n in names] + [ROLL]:
        if not force and not _made_by_job(Path(out), name):
            raise OutputError(f"{Path(out) / name} holds results that are not the main job's (another command "
                              "wrote them); move them, choose another --out, or add --force")


def start(target: Path, *, fresh: bool, record: Mapping[str, Any]) -> dict | None:
    """Prepare the job's folder: a fresh job drops an earlier partial job there (its
    journal; in ``partial/`` all of it); then the record, marked not complete. Returns the
    record of the partial job dropped (None: none)."""
    dropped = None
    if fresh:
        earlier = read_job(target)
        dropped = earlier if earlier is not None and earlier.get("complete") is False else None
        if target.name == PARTIAL and target.is_dir():
            shutil.rmtree(target)
        (target / JOURNAL).unlink(missing_ok=True)
    target.mkdir(parents=True, exist_ok=True)
    write_record(target, {**record, "complete": False})
    return dropped


def write_record(target: Path, record: Mapping[str, Any]) -> None:
    """The job's record in its folder (written atomically)."""
    write_file(target, JOB, json.dumps(dict(record), indent=1) + "\n")


class Journal:
    """The job's journal of finished runs (append-only; a cut last line is ignored)."""

    def __init__(self, target: Path) -> None:
        self.path = Path(target) / JOURNAL

    def note(self, label: str, inputs: str, summary: Mapping[str, Any] | None) -> None:
        """A run finished (``summary``: kept for runs that write no files)."""
        line = json.dumps({"label": label, INPUTS: inputs, "summary": summary}) + "\n"
        with signals.deferred(), open(self.path, "a") as fh:
            fh.write(line)

    def finished(self) -> dict[tuple[str, str], dict | None]:
        """The finished runs by (label, inputs): their summaries (None: not kept)."""
        out: dict[tuple[str, str], dict | None] = {}
        try:
            lines = self.path.read_text().splitlines()
        except OSError:
            return out
        for line in lines:
            try:
                entry = json.loads(line)
                out[(str(entry["label"]), str(entry[INPUTS]))] = entry.get("summary")
            except (ValueError, KeyError, TypeError):
                continue
        return out


def finished_run(folder: Path, inputs: str) -> dict | None:
    """The summary of a run folder that holds a finished run of these inputs (not
    interrupted), without its list of files; None otherwise."""
    record = held_record(folder, "summary.json")
    if not record or record.get(INPUTS) != inputs or record.get("interrupted") is not False:
        return None
    return {k: v for k, v in record.items() if k != "files"}


def failure_text(summary: Mapping[str, Any]) -> str | None:
    """A summary's failure as the run reported it (None: none)."""
    f = summary.get("failure")
    return None if not f else f"{f['component']} failed at t = {float(f['time_s']):.2f} s: {f['message']}"


def _entries(target: Path, names: Sequence[str]) -> list[str]:
    """What a commit moves, in order: the scenarios' folders, roll, the timing, the README, the record."""
    wanted = [f"{n}-compare" for n in names] + [ROLL, TIMING, README, JOB]
    return [name for name in wanted if os.path.lexists(target / name)]


def commit(out: Path, target: Path, names: Sequence[str]) -> None:
    """Move a complete job from ``partial/`` into ``out`` (see the module docstring)."""
    write_file(target, COMMIT, json.dumps({"entries": _entries(target, names)}) + "\n")
    finish_commit(out)


def finish_commit(out: Path) -> bool:
    """Finish a commit (also one cut short by a kill); False: there was none."""
    partial = Path(out) / PARTIAL
    data = _read_json(partial / COMMIT)
    if not isinstance(data, dict):
        return False
    previous = partial / _PREVIOUS
    with signals.deferred():
        previous.mkdir(exist_ok=True)
        for name in data.get("entries", []):
            new, old, there = partial / name, previous / name, Path(out) / name
            if not os.path.lexists(new):  # moved already
                continue
            if os.path.lexists(there):
                if os.path.lexists(old):  # left by a commit cut short before: the one in place is older
                    _remove(old)
                os.rename(there, old)
            os.rename(new, there)
        shutil.rmtree(partial)  # the previous job's entries, the journal, the commit's list
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


def resume_command(options: Mapping[str, Any], defaults: Mapping[str, Any]) -> str:
    """The command that finishes the job: ``auv-cosim reproduce --resume`` with the options
    that differ from their defaults (``--only`` as given)."""
    parts = ["auv-cosim reproduce --resume"]
    for option, value in options.items():
        if value is None or value == defaults.get(option):
            continue
        text = " ".join(value) if isinstance(value, (list, tuple)) else str(value)
        parts.append(f"--{option} {text}")
    return " ".join(parts)


def banner(signal_name: str, done: int, total: int, held: Mapping[str, Sequence[str]],
           missing: Mapping[str, Sequence[str]], seeds_done: int, seeds_total: int, command: str) -> str:
    """The paragraph at the top of a partial job's README: that it is partial, which runs it
    holds, which it lacks, and how to finish it."""
    def listed(runs: Mapping[str, Sequence[str]]) -> str:
        return "; ".join(f"{name} ({', '.join(c.upper() for c in ctrls)})" for name, ctrls in runs.items()) or "none"
    seeds = (f" Of the runs of other seeds (for the seed statistics) {seeds_done} of {seeds_total} are done."
             if seeds_total else "")
    return (f"**Partial: the main job was interrupted by {signal_name} after {done} of {total} runs.** "
            f"This report holds only the finished runs: {listed(held)}. Not run yet: {listed(missing)}.{seeds} "
            f"`{command}` finishes the job without running the finished runs again.")


__all__ = ["JOB", "JOURNAL", "PARTIAL", "COMMIT", "MADE_BY", "ROLL", "README", "TIMING", "read_job", "holds_complete_job",
           "job_folder", "check_entries", "start", "write_record", "Journal", "finished_run", "failure_text",
           "commit", "finish_commit", "resume_command", "banner"]
