"""The main job on defaults: build the FMUs, run the paper's scenarios with the three
controllers through the co-simulation, and write results, tables and figures.

What runs is data: :data:`TABLES`, each a heading and its scenarios; every scenario of
every table runs with :data:`CONTROLLERS` once, however many tables list it. A run whose
system (FMUs, parameter values, steps) equals an earlier run's is not run again: its
results are that run's (``fig10_scaled`` changes only a parameter of the MBC, so its PID
and SMC runs are fig10's). Runs go to a local Dask cluster (``workers`` processes), or
run one after the other with ``workers=0``; the results are the same bit for bit.

Writes under the output folder ``<scenario>-compare/`` per scenario (``comparison.md``,
the comparison figures, and one folder per controller with ``results.csv`` (every
``decimate``-th step), ``units.json``, ``summary.json`` (computed from every step) and
that controller's figures), ``roll/`` with the zero-dynamics analysis (Fig. 3), and
``README.md``: every table, each followed by its figures (relative links). Where the output
folder holds a complete job, the new one runs in ``partial/`` and replaces it only when it is
complete; an interrupted job is finished with ``resume`` (:mod:`auv_cosim.studies.jobfolder`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

from auv_cosim.models.parameters import load_vehicle
from auv_cosim.models.roll import PAPER_BUOYANCY_EXCESS_MASS, roll_report

from ..engine import signals
from ..engine.build import build_all, intended_hash
from ..engine.master import run_system
from ..engine.timeseries import TimeSeries
from ..inputs.scenario import Scenario, ScenarioError, load_scenario
from ..report.metrics import format_table
from ..report.quality import ROLL_LIMIT, SATURATION_LIMIT_PERCENT, format_quality_table, verdict_notes
from ..report.output import INPUTS, claim, fingerprint, staged, write_file
from ..report.authority import (authority_sentence, run_authority, run_trim, scenario_trim, trim_matters,
                                trim_sentence)
from ..report.plots import plot_roll_locus
from ..report.results import summary_of, write_comparison, write_run
from . import jobfolder
from .costs import CostModel, RunShape, Stopwatch, costs_sentence, time_left
from .seeds import MAIN_JOB_SEEDS, extra_seed_specs, is_random, seed_statistics
from .sweep import BatchInterrupted, RunOutcome, RunSpec, run_batch


@dataclass(frozen=True)
class Table:
    """One table of the main job's README: a heading, its scenarios, a note under it."""

    title: str
    scenarios: tuple[str, ...]
    note: str = ""


#: The tables of the main job, in the paper's order; adding a table is adding a line.
TABLES: tuple[Table, ...] = (
    Table("The paper's scenarios", ("fig4", "fig6", "fig8", "fig10", "fig10_scaled", "fig11", "fig13_still",
                                    "fig13", "table2", "servo_rate")),
    Table("Recommended configurations", ("fig4_guided", "fig6_guided", "fig8_guided", "fig10_guided",
                                         "servo_rate_guided", "table2_guided", "fig11_guided", "fig13_still_guided",
                                         "fig13_guided", "fig13_path"),
          "The same paths, currents and vehicles with what this project recommends: adaptive or integral "
          "line-of-sight guidance through the Guidance FMU (y and z fed back, the heading and pitch commands "
          "rate- and acceleration-limited), current-aware controllers (an ideal current measurement; the model "
          "terms and the fin mapping at the water-relative velocity), a start that drifts with the current, the "
          "MBC's exact model inverse (`form = \"full\"`) with bandwidth scaling, the SMC's full actuated rows, "
          "and PID and SMC gains tuned with `auv-cosim tune` (levels in `orchestrator/levels/`). `fig13_path` is "
          "fig13_guided in path following: the Fig. 4 path followed at 2.5 m/s over ground, a speed at which "
          "`auv-cosim trim fig13_path` finds a steady flight within the fins' limits along every tangent of the "
          "path, instead of the trajectory's 1.5 m/s, at which the stern would need -25 deg; there x is the "
          "along-track lag (marked `lag`, not judged) and y, z are the cross- and vertical-track distances. Each "
          "scenario file says what it sets and why."),
)
CONTROLLERS = ("mbc", "pid", "smc")
#: What the tables of results/README.md show.
README_INTRO = (
    "Maximum |error| over each run's evaluation window (the cruise part, reference speed >= 1 m/s, from the "
    "scenario's `evaluation.from_s` where it has one; in `summary.json` as `window`), m and deg: x, y, z against "
    "the path point, theta and psi against the attitude the controller is commanded (the guidance's, or the path "
    "tangent without guidance), roll against level; in path following x is the along-track lag behind the speed "
    "law's point (marked `lag`, reported, not judged) and y, z are the cross- and vertical-track distances. Total "
    "SAE = SAE_x + SAE_theta + SAE_psi (path following: SAE_y + SAE_z + SAE_theta + SAE_psi) over every 0.01 s step "
    "(m, rad). Settled: the time from which x, y, z, theta and psi all stay within their Table 2 limits to the end "
    "of the window. Within Table 2: x, y, z within 2 m and theta, psi within 5 deg over the window. Clean: within "
    f"Table 2, the roll within {math.degrees(ROLL_LIMIT):.0f} deg (this project's limit; the paper gives none for "
    f"roll), no actuator command at its limit for more than {SATURATION_LIMIT_PERCENT:g} % of the window, and no "
    "sustained oscillation of a command or an attitude error (at least three periods of swings of at least half "
    "the actuator's limit, or of 2.5 deg, each swing under 10 s); the notes under a table say why a run is not "
    "clean. A scenario with random disturbances is run with several seeds (`--seeds`, 20 by default): its row of the shipped seed is followed by "
    "the median and the worst over the seeds, with how many seeds are within Table 2 and clean. A run marked "
    "\"= NAME\" has the same system as that run (the scenario changes nothing for its controller) and was not "
    "run again.",
    "",
    "The control-quality tables: the share of the window each command is at its limit; the travel (total "
    "variation) of each command; the sustained oscillations; the largest pitch and heading errors against the "
    "path tangent itself (not the guidance's command), and of the flight-path angle and the ground course; the "
    "mean crab angles (pitch minus flight-path angle, heading minus course: what a current needs); the largest "
    "roll.",
)
#: Default decimation of the CSV files (every 10th step: 0.1 s); the summaries use every step.
DEFAULT_DECIMATE = 10
#: Points of a run kept for the comparison figures at most (they are drawn in this process).
COMPARISON_POINTS = 5000


def scenario_names(tables: Sequence[Table] = TABLES) -> list[str]:
    """Every scenario of the tables, once, in the order first listed."""
    return list(dict.fromkeys(name for table in tables for name in table.scenarios))


def default_workers() -> int:
    """All cores this process may use (0: serial, when there is only one)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return cores if cores > 1 else 0


@dataclass(frozen=True)
class ReproduceRun(RunSpec):
    """One run of the main job: where it writes, and how; ``write`` False: a run of another
    seed, for the statistics only (its summary, no files, no authority bound)."""

    folder: str = ""
    decimate: int = 1
    fmt: str = "png"
    write: bool = True
    inputs: str = ""   #: the fingerprint of the run's inputs (:func:`run_inputs`)


@dataclass(frozen=True)
class ReproduceOutcome(RunOutcome):
    """A run's outcome, its record thinned for the comparison figures, and where its time
    went (:meth:`~auv_cosim.studies.costs.Stopwatch.as_dict`)."""

    series: TimeSeries | None = None
    costs: dict | None = None


def run_inputs(spec: ReproduceRun, build: str) -> str:
    """The fingerprint of a main-job run's inputs: the scenario, its system, the coupling,
    the FMUs' build (``build``: their source hash) and, for a run that writes files, the
    CSV's decimation and the figures' format."""
    return fingerprint("reproduce", spec.scenario, spec.scenario.system(), spec.coupling,
                       spec.decimate if spec.write else None, spec.fmt if spec.write else None, build)


def _with_inputs(spec: ReproduceRun, build: str) -> ReproduceRun:
    return dataclasses.replace(spec, inputs=run_inputs(spec, build))


def comparison_series(series: TimeSeries) -> TimeSeries:
    """A run's record thinned for the comparison figures (at most :data:`COMPARISON_POINTS`
    points), from the rows its CSV keeps: a resumed job draws the same figures from the CSV."""
    return series.every(max(1, math.ceil(series.rows / COMPARISON_POINTS)))


def run_and_write(spec: ReproduceRun) -> ReproduceOutcome:
    """Run one scenario and write its folder (CSV, units, summary, figures); in a worker
    or in this process. Never raises: an error comes back in the outcome. A run a signal
    cut short writes nothing (it is no result; the job's batch drops it)."""
    start = time.perf_counter()
    watch = Stopwatch()
    try:
        # the FMUs were built by the client (a worker runs them from its cache, never builds)
        with watch("runs"):
            result = run_system(spec.scenario.system(), Path(spec.fmu_dir), spec.scenario.steps(),
                                coupling=spec.coupling)
            summary = summary_of(spec.scenario, result)
        error = None if result.failure is None else str(result.failure)
        if not spec.write or result.interrupted_by is not None:
            return ReproduceOutcome(spec.label, summary, error, time.perf_counter() - start, costs=watch.as_dict())
        with watch("authority"):
            trim = run_trim(spec.scenario, result, summary)  # could any controller hold the path, its flight?
            authority = None if trim is None else run_authority(spec.scenario, result, summary, trim)
        extra = {INPUTS: spec.inputs, **{key: value for key, value in (("trim", trim), ("authority", authority))
                                         if value is not None}}
        with watch("files"):
            summary = write_run(Path(spec.folder), spec.scenario, result, fmt=spec.fmt, csv_every=spec.decimate,
                                summary=summary, extra=extra, timer=watch)
            series = comparison_series(result.series.every(spec.decimate))
        return ReproduceOutcome(spec.label, summary, error, time.perf_counter() - start, series, watch.as_dict())
    except Exception as exc:  # noqa: BLE001 - a task reports, never raises
        return ReproduceOutcome(spec.label, None, f"{type(exc).__name__}: {exc}", time.perf_counter() - start,
                                costs=watch.as_dict())


@dataclass(frozen=True)
class _Job:
    scenario: str
    controller: str
    run: ReproduceRun | None      #: None: the same system as ``same_as``, not run again
    same_as: tuple[str, str] | None = None
    seed: int | None = None       #: a run of another seed, for the statistics only


def plan(names: Sequence[str], out: Path, fmu_dir: Path, *, decimate: int, fmt: str,
         load: Callable[[str], Scenario] = load_scenario, seeds: int = MAIN_JOB_SEEDS, build: str = ""
         ) -> tuple[list[_Job], dict[str, Scenario]]:
    """The runs of the scenarios with every controller; a run whose system equals an
    earlier one's points to it instead. A random scenario's run (:func:`~auv_cosim.
    studies.seeds.is_random`) is followed by the runs of its next ``seeds - 1`` seeds.
    ``build``: the FMUs' source hash, part of every run's inputs."""
    jobs, bases, seen = [], {}, []
    for name in names:
        base = bases[name] = load(name)
        for ctrl in CONTROLLERS:
            scenario = base.with_controller(ctrl)
            key = (scenario.system(), scenario.steps())
            same = next((first for k, first in seen if k == key), None)
            if same is not None:
                jobs.append(_Job(name, ctrl, None, same))
                continue
            seen.append((key, (name, ctrl)))
            jobs.append(_Job(name, ctrl, _with_inputs(ReproduceRun(f"{name} {ctrl}", scenario, str(fmu_dir),
                                                                   folder=str(out / f"{name}-compare" / ctrl),
                                                                   decimate=decimate, fmt=fmt), build)))
            if seeds > 1 and is_random(scenario):
                jobs += [_Job(name, ctrl, _with_inputs(ReproduceRun(spec.label, spec.scenario, spec.fmu_dir,
                                                                    write=False), build),
                              seed=spec.scenario.seed) for spec in extra_seed_specs(scenario, seeds, fmu_dir)]
    return jobs, bases


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 \
        else f"{seconds // 60}:{seconds % 60:02d}"


class Counter:
    """The overall counter: runs done of all, elapsed time and an estimate of the rest from
    a cost model of each kind of work (:class:`~auv_cosim.studies.costs.CostModel`: the
    steps of each run, whether it writes files and figures, whether it may need the
    authority bound), learnt from the runs done so far. ``history`` keeps (elapsed, left)
    at each run done (s)."""

    def __init__(self, shapes: Sequence[RunShape], say: Callable[[str], None]) -> None:
        self.shapes, self.say = list(shapes), say
        self.model = CostModel()
        self.finished: set[int] = set()
        self.done = 0
        self.history: list[tuple[float, float]] = []
        self.start = time.perf_counter()

    def __call__(self, k: int, label: str, outcome: RunOutcome) -> None:
        self.done += 1
        self.finished.add(k)
        costs = getattr(outcome, "costs", None)
        if costs:
            self.model.observe(self.shapes[k], costs["wall_s"])
        elapsed = time.perf_counter() - self.start
        left = time_left(self.model, [self.shapes[i] for i in self.finished],
                         [shape for i, shape in enumerate(self.shapes) if i not in self.finished], elapsed)
        self.history.append((elapsed, left))
        status = f"FAILED: {outcome.error}" if outcome.error else f"{outcome.wall_s:.1f} s"
        width = len(str(len(self.shapes)))
        self.say(f"[{self.done:{width}d}/{len(self.shapes)}] {label}: {status}; elapsed {_clock(elapsed)}, "
                 f"left about {_clock(left)}")


def _folder_size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _roll(out: Path, fmt: str, watch: Stopwatch) -> list[tuple[str, Path]]:
    figures = []
    with staged(out / jobfolder.ROLL, about={"job": jobfolder.MADE_BY}) as stage:
        for vehicle, stem, title in (("flatfish", "roll", "flat-fish, the paper's values, Fig. 3"),
                                     ("remus100", "remus100", "REMUS 100")):
            params = load_vehicle(vehicle)
            if vehicle == "flatfish":
                params = params.with_buoyancy_excess(PAPER_BUOYANCY_EXCESS_MASS)
            report, locus = roll_report(params)
            name = f"{stem}_locus.{fmt}"
            with watch("files"):
                stage.write_text(f"{stem}.json", json.dumps(report, indent=1) + "\n")
            with watch("figures"):
                plot_roll_locus(locus, stage.path(name), title=f"Roll zero dynamics ({title})")
            figures.append((f"Roll zero dynamics ({title})", out / jobfolder.ROLL / name))
    return figures


def run_shapes(runs: Sequence[_Job], bases: Mapping[str, Scenario], watch: Stopwatch
               ) -> tuple[list[RunShape], dict[str, dict]]:
    """What each run's cost depends on (:class:`~auv_cosim.studies.costs.RunShape`), and the
    steady trim of every scenario with a run that writes (:func:`scenario_trim`, timed as
    authority work): a run may need the authority bound where that trim says something."""
    with watch("authority"):
        trims = {name: scenario_trim(bases[name]) for name in dict.fromkeys(j.scenario for j in runs if j.run.write)}
    shapes = [RunShape(j.run.scenario.steps(), j.controller, j.run.write,
                       j.run.write and trim_matters(trims[j.scenario])) for j in runs]
    return shapes, trims


def _figure_links(out: Path, title: str, paths: Sequence[Path]) -> list[str]:
    """Markdown that shows each figure (PNG, SVG) or links to it (PDF), relative to ``out``."""
    lines = []
    for path in paths:
        rel = path.relative_to(out).as_posix()
        name = f"{title}: {path.stem}"
        lines.append(f"[{name}]({rel})" if path.suffix == ".pdf" else f"![{name}]({rel})")
    return lines


def _scenario_table(rows: Sequence[tuple[str, str, dict]], stats: Mapping[tuple[str, str], dict] | None = None,
                    quality: bool = False) -> str:
    """One Markdown table of (scenario, run label, summary) rows with a scenario column in
    front: :func:`format_table` (with the seed statistics ``stats`` by (scenario, label)), or
    with ``quality`` :func:`format_quality_table`."""
    summaries = {f"{scen} | {label}": s for scen, label, s in rows}
    if quality:
        table = format_quality_table(summaries)
    else:
        table = format_table(summaries, {f"{scen} | {label}": stats[(scen, label)] for scen, label, _ in rows
                                         if stats and (scen, label) in stats})
    head, rule, *body = table.splitlines()
    return "\n".join(["| scenario " + head, "|---" + rule, *body])


def write_readme(out: Path, tables: Sequence[Table], bases: dict[str, Scenario], jobs: Sequence[_Job],
                 summaries: dict[tuple[str, str], dict], fmt: str, roll_figures: Sequence[tuple[str, Path]],
                 footer: str, statistics: Mapping[tuple[str, str], dict] | None = None,
                 trims: Mapping[str, Mapping[str, object]] | None = None, banner: str = "") -> Path:
    """results/README.md: every table, each followed by the figures of its scenarios;
    ``statistics``: the seed statistics of the random scenarios' runs by (scenario, controller);
    ``trims``: scenario trims solved already (:func:`scenario_trim`, by scenario); ``banner``: a
    paragraph at the top (that the report is partial)."""
    by_key = {(j.scenario, j.controller): j for j in jobs if j.seed is None}
    statistics = statistics or {}
    text = ["# Results of `auv-cosim reproduce`", "", *([banner, ""] if banner else []), *README_INTRO, ""]
    for table in tables:
        present = [name for name in table.scenarios if name in bases]
        rows, notes, stats = [], [], {}
        for name in present:
            for ctrl in CONTROLLERS:
                job = by_key[(name, ctrl)]
                source = job.same_as or (name, ctrl)
                s = summaries.get(source)
                if s is None:
                    continue
                label = ctrl.upper() + (f" (= {source[0]} {source[1].upper()})" if job.same_as else "")
                if "metrics" in s:
                    rows.append((name, label, s))
                    if source in statistics:
                        stats[(name, label)] = statistics[source]
                    notes += verdict_notes(f"{name} {label}", s, statistics.get(source))
                if s.get("failure"):
                    f = s["failure"]
                    notes.append(f"- {name} {label}: {f['component']} failed at t = {f['time_s']:.2f} s: "
                                 f"{f['message']}")
        if not rows:
            continue
        for name in present:  # could any controller hold the path there? (a steady trim)
            if any(s.get("within_limits") is False for scen, _, s in rows if scen == name):
                trim = next((s["trim"] for scen, _, s in rows if scen == name and s.get("trim")), None) \
                    or (trims or {}).get(name) or scenario_trim(bases[name])  # the runs' workers solved it
                if trim_matters(trim):
                    notes.append(f"- {name}: {trim_sentence(trim)} (`auv-cosim trim {name}`)")
            notes += [f"- {name} {label}: {authority_sentence(s['authority'])}"
                      for scen, label, s in rows if scen == name and s.get("authority")]
        text += [f"## {table.title}", "", _scenario_table(rows, stats), ""]
        text += notes + ([""] if notes else []) + ([table.note, ""] if table.note else [])
        text += ["Control quality over the same windows (what the actuators did, and the flight against the path):",
                 "", _scenario_table(rows, quality=True), ""]
        for name in present:
            folder = out / f"{name}-compare"
            text += [f"### {name}: {bases[name].description}", "",
                     f"Table and failures: [{name}-compare/comparison.md]({name}-compare/comparison.md)", ""]
            text += _figure_links(out, name, [folder / f"{kind}.{fmt}" for kind in ("errors", "path3d", "actuators")
                                              if (folder / f"{kind}.{fmt}").is_file()])
            for ctrl in CONTROLLERS:
                job = by_key[(name, ctrl)]
                source = job.same_as or (name, ctrl)
                sub = out / f"{source[0]}-compare" / source[1]
                figures = [sub / f"{kind}.{fmt}" for kind in ("errors", "path3d", "actuators")
                           if (sub / f"{kind}.{fmt}").is_file()]
                if figures:
                    text += ["", f"{name} with the {ctrl.upper()} alone"
                             + (f" (the run of {source[0]})" if job.same_as else "") + ":", ""]
                    text += _figure_links(out, f"{name} {ctrl.upper()}", figures)
            text.append("")
    if roll_figures:
        text += ["## Roll zero dynamics (the paper's Fig. 3)", ""]
        for title, path in roll_figures:
            text += _figure_links(out, title, [path]) + [""]
    text += [footer, ""]
    return write_file(out, "README.md", "\n".join(text))


def job_timing(watch: Stopwatch, task_costs: Stopwatch, process_cpu_s: float, wall_s: float, where: str, *,
               in_process: bool, eta: Sequence[tuple[float, float]]) -> dict[str, object]:
    """timing.json: per kind the CPU seconds (``cpu_s``) and the busy wall seconds (``busy_s``)
    of this process (``watch``) and of the runs (``task_costs``) summed; ``other_cpu_s``, the
    CPU time of this process outside them (the runs count in it where they ran here,
    ``in_process``); the job's wall time; ``eta``: (elapsed, estimated time left) in s at
    each run done."""
    total = Stopwatch()
    total.add(watch.as_dict())
    total.add(task_costs.as_dict())
    measured_here = sum((total if in_process else watch).cpu_s.values())
    return {"wall_s": wall_s, "where": where, "cpu_s": total.cpu_s, "busy_s": total.wall_s,
            "other_cpu_s": process_cpu_s - measured_here, "eta": [list(pair) for pair in eta]}


def reproduce(out: Path, *, fmu_dir: Path, quiet: bool = False, workers: int | None = None,
              scheduler: str | None = None, only: Sequence[str] | None = None,
              decimate: int = DEFAULT_DECIMATE, fmt: str = "png", tables: Sequence[Table] = TABLES,
              load: Callable[[str], Scenario] = load_scenario, seeds: int = MAIN_JOB_SEEDS, resume: bool = False,
              force: bool = False) -> int:
    """Run everything; returns 0, 1 if a run failed (its results are still written), or 128 +
    the signal number after SIGINT, SIGTERM or SIGHUP (the results so far are written, and
    a complete earlier job stays in place: :mod:`~auv_cosim.studies.jobfolder`).
    ``only`` restricts the job to these scenarios; ``workers`` None means
    :func:`default_workers`; a random scenario's runs are judged over ``seeds`` seeds;
    ``resume`` finishes an interrupted job (its finished runs of the same inputs are not run
    again); ``force`` writes over folders of ``out`` that hold other commands' results."""
    def say(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    names = scenario_names(tables)
    if only:
        unknown = [n for n in only if n not in names]
        if unknown:
            raise ScenarioError(f"--only {unknown[0]!r}: not a scenario of the main job (its scenarios: "
                                f"{', '.join(names)})")
        names = [n for n in names if n in only]
    workers = default_workers() if workers is None else workers
    start, cpu_start = time.perf_counter(), time.process_time()
    watch = Stopwatch()  # this process's work; the runs report theirs
    home = Path(out)  # --out; ``out`` below: where this job writes (``home``, or its partial/)
    build = intended_hash(fmu_dir)

    def planned() -> tuple[Path, list[_Job], dict[str, Scenario], list[_Job]]:
        target = jobfolder.job_folder(home, resume)
        jobs, bases = plan(names, target, fmu_dir, decimate=decimate, fmt=fmt, load=load, seeds=seeds, build=build)
        # longest first, so that no worker is left with a long run at the end (the order of the
        # results does not depend on it)
        return target, jobs, bases, sorted((j for j in jobs if j.run is not None), key=lambda j: -j.run.scenario.steps())

    out, jobs, bases, runs = planned()  # bad input: before any file
    claim(home)  # created, writable and locked before anything runs
    if jobfolder.finish_commit(home):
        say(f"finished moving the complete main job from {home / jobfolder.PARTIAL} into place (a kill had cut the "
            "move short)")
        out, jobs, bases, runs = planned()
    jobfolder.check_entries(home, out, names, force)
    options = {"out": str(home), "only": list(only) if only else None, "seeds": seeds, "decimate": decimate,
               "format": fmt}
    command = jobfolder.resume_command(options, {"out": "results", "seeds": MAIN_JOB_SEEDS,
                                                 "decimate": DEFAULT_DECIMATE, "format": "png"})
    dropped = jobfolder.start(out, fresh=not resume, record={"runs_total": len(runs), "options": options})
    if dropped is not None:
        say(f"note: the interrupted job in {out} ({dropped.get('runs_done')} of {dropped.get('runs_total')} runs) is "
            "dropped for this new one (--resume finishes an interrupted job)")
    with watch("build"):
        build_all(fmu_dir, log=say)
    roll_figures = _roll(out, fmt, watch)
    for j in jobs:
        if j.same_as:
            say(f"{j.scenario} {j.controller}: the same system as {' '.join(j.same_as)}; not run again")
    where = f"the Dask scheduler {scheduler}" if scheduler else (
        f"{workers} worker processes" if workers else "one process (serial)")
    extra = sum(j.seed is not None for j in runs)
    say(f"{len(runs)} runs of {len(names)} scenarios on {where}"
        + (f" ({extra} of them other seeds of the random scenarios, for their statistics)" if extra else ""))
    journal = jobfolder.Journal(out)
    restored = _restore(runs, range(len(runs)), journal) if resume else {}
    if resume:
        say(f"--resume: {len(restored)} of {len(runs)} runs finished before with the same inputs; "
            f"{len(runs) - len(restored)} to run")
    todo = [k for k in range(len(runs)) if k not in restored]
    shapes, trims = run_shapes(runs, bases, watch)
    counter = Counter([shapes[k] for k in todo], say)
    task_costs = Stopwatch()  # the runs' own, summed over the workers
    summaries: dict[tuple[str, str], dict] = {}
    series: dict[tuple[str, str], TimeSeries] = {}
    seed_runs: dict[tuple[str, str], dict[int, dict | None]] = {}
    statistics: dict[tuple[str, str], dict] = {}
    wanted = {}  # (scenario, controller) -> the seeds of its statistics
    for j in jobs:
        if j.seed is not None:
            wanted.setdefault((j.scenario, j.controller), [bases[j.scenario].seed]).append(j.seed)
    failed = False

    def statistics_when_complete(key: tuple[str, str]) -> None:
        if key in wanted and key in summaries and len(seed_runs.get(key, {})) == len(wanted[key]) - 1:
            runs_of = [summaries[key]] + [seed_runs[key][seed] for seed in wanted[key][1:]]
            statistics[key] = seed_statistics(wanted[key], runs_of)
            with watch("files"):
                write_file(out / f"{key[0]}-compare" / key[1], "seeds.json",
                           json.dumps(statistics[key], indent=1) + "\n")

    def compare_when_complete(name: str) -> None:
        members = [j for j in jobs if j.scenario == name and j.seed is None]
        sources = {j.controller: j.same_as or (name, j.controller) for j in members}
        if all(src in summaries and (src not in wanted or src in statistics) for src in sources.values()):
            members_inputs = [by_key[src].run.inputs for src in sources.values()]
            with watch("files"):
                text = write_comparison(out / f"{name}-compare", bases[name],
                                        {c: series[src] for c, src in sources.items() if src in series},
                                        {c: summaries[src] for c, src in sources.items()}, fmt=fmt, timer=watch,
                                        statistics={c: statistics[src] for c, src in sources.items()
                                                    if src in statistics},
                                        about={"job": jobfolder.MADE_BY, INPUTS: fingerprint(name, members_inputs),
                                               "interrupted": False})
            if not quiet:
                print(text, flush=True)

    by_key = {(j.scenario, j.controller): j for j in jobs if j.run is not None and j.seed is None}

    def on_result(i: int, outcome: RunOutcome) -> None:  # the i-th run of the batch
        counter(i, runs[todo[i]].run.label, outcome)
        journal.note(runs[todo[i]].run.label, runs[todo[i]].run.inputs,
                     outcome.summary if not runs[todo[i]].run.write else None)
        record(todo[i], outcome)

    def record(k: int, outcome: RunOutcome) -> None:  # the k-th run of the job, run now or before
        nonlocal failed
        job = runs[k]
        finished.add(k)
        task_costs.add(getattr(outcome, "costs", None) or {})
        key = (job.scenario, job.controller)
        failed |= outcome.error is not None
        if job.seed is not None:
            seed_runs.setdefault(key, {})[job.seed] = outcome.summary
        else:
            summaries[key] = outcome.summary or {"failure": {"component": "task", "time_s": 0.0,
                                                             "message": outcome.error}}
            if getattr(outcome, "series", None) is not None:
                series[key] = outcome.series
        statistics_when_complete(key)
        for name in dict.fromkeys(j.scenario for j in jobs if key in (j.same_as, (j.scenario, j.controller))):
            compare_when_complete(name)

    finished: set[int] = set()
    for k, outcome in restored.items():
        record(k, outcome)
    stopped_by = None
    try:
        run_batch([runs[k].run for k in todo], workers=workers, scheduler=scheduler, task=run_and_write,
                  on_result=on_result, quiet=quiet)
    except BatchInterrupted as exc:  # the runs that finished are written; the table shows them
        stopped_by = exc.signum
        for k, outcome in _restore(runs, [k for k in todo if k not in finished], journal).items():
            record(k, outcome)  # runs that a worker finished and wrote after the signal
    wall = time.perf_counter() - start
    size = _folder_size(out)
    done = len(finished)
    footer = (f"{done} of {len(runs)} runs ({len(jobs) - len(runs)} identical runs not repeated"
              + (f"; {len(restored)} finished before the job was resumed" if restored else "") + f") in "
              f"{_clock(wall)} (wall) on {where}; CSV files keep one step in {decimate}. Disk use of the "
              f"results: {size / 1e6:.1f} MB.")
    banner = "" if stopped_by is None else _partial_banner(stopped_by, jobs, runs, finished, summaries, command)
    with watch("files"):
        readme = write_readme(out, tables, bases, jobs, summaries, fmt, roll_figures, footer, statistics, trims,
                              banner)
    timing = job_timing(watch, task_costs, time.process_time() - cpu_start, time.perf_counter() - start,
                        where, in_process=not (workers or scheduler), eta=counter.history)
    write_file(out, jobfolder.TIMING, json.dumps(timing, indent=1) + "\n")
    jobfolder.write_record(out, {"complete": stopped_by is None, "runs_done": done, "runs_total": len(runs),
                                 "signal": None if stopped_by is None else signals.name(stopped_by),
                                 "options": options})
    if stopped_by is None:
        (out / jobfolder.JOURNAL).unlink(missing_ok=True)
        if out != home:  # the complete job replaces the previous one
            jobfolder.commit(home, out, names)
            readme = home / jobfolder.README
    state = "done" if stopped_by is None else f"interrupted by {signals.describe(stopped_by)}"
    if not quiet:  # where the time went, then the last line: where the results are
        print(costs_sentence(timing["cpu_s"], timing["other_cpu_s"], timing["wall_s"], where), file=sys.stderr,
              flush=True)
        print(f"{state}: {done} of {len(runs)} runs in {_clock(wall)}; results in {home if stopped_by is None else out} "
              f"({size / 1e6:.1f} MB; tables and figures: {readme})", file=sys.stderr, flush=True)
    if stopped_by is not None:
        kept = (f"{home / jobfolder.README} keeps the previous complete main job; this job's finished runs are in "
                f"{out} (its README.md says which)" if out != home else f"{out / jobfolder.README} is marked partial")
        print(f"auv-cosim: {kept}; `{command}` finishes the job", file=sys.stderr, flush=True)
        return signals.exit_code(stopped_by)
    return 1 if failed else 0


def _restore(runs: Sequence[_Job], indices: Sequence[int], journal: jobfolder.Journal) -> dict[int, ReproduceOutcome]:
    """The outcomes of the runs (by index) that finished before with the same inputs: from
    their folders (the comparison figures' points from their CSV), or for the runs of other
    seeds from the job's journal."""
    noted = journal.finished()
    out: dict[int, ReproduceOutcome] = {}
    for k in indices:
        spec = runs[k].run
        if spec.write:
            summary = jobfolder.finished_run(Path(spec.folder), spec.inputs)
            if summary is None:
                continue
            folder = Path(spec.folder)
            units = json.loads((folder / "units.json").read_text())
            series = comparison_series(TimeSeries.read_csv(folder / "results.csv", units))
        else:
            summary, series = noted.get((spec.label, spec.inputs)), None
            if summary is None:
                continue
        out[k] = ReproduceOutcome(spec.label, summary, jobfolder.failure_text(summary),
                                  float(summary.get("wall_s") or 0.0), series)
    return out


def _partial_banner(signum: int, jobs: Sequence[_Job], runs: Sequence[_Job], finished: set[int],
                    summaries: Mapping[tuple[str, str], dict], command: str) -> str:
    """The top of an interrupted job's README: the runs it holds and lacks, how to finish it."""
    held: dict[str, list[str]] = {}
    missing: dict[str, list[str]] = {}
    for j in jobs:
        if j.seed is None:
            source = j.same_as or (j.scenario, j.controller)
            (held if source in summaries else missing).setdefault(j.scenario, []).append(j.controller)
    seeds = [k for k, j in enumerate(runs) if j.seed is not None]
    return jobfolder.banner(signals.describe(signum), len(finished), len(runs), held, missing,
                            sum(k in finished for k in seeds), len(seeds), command)


__all__ = ["TABLES", "Table", "CONTROLLERS", "DEFAULT_DECIMATE", "reproduce", "plan", "run_and_write",
           "scenario_names", "default_workers", "write_readme", "run_shapes", "job_timing", "Counter"]
