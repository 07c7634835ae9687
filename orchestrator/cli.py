"""The ``auv-cosim`` command line.

Errors in what the user gave (files, names, values) end with one line on stderr and
exit code 2, never a traceback.
"""
from __future__ import annotations

if __name__ == "__main__":  # started as a script: take the signals before the imports below
    from auv_cosim.engine import signals as _signals
    _signals.install("startup")

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from auv_cosim.models.errors import AuvCosimError, ModelError, number_text
from auv_cosim.models.parameters import load_vehicle, vehicle_names
from auv_cosim.models.roll import PAPER_BUOYANCY_EXCESS_MASS, roll_report

from .studies import taguchi
from .engine.build import BuildError
from .engine.controller_fmu import ControllerFmuError
from .engine.hostenv import HostEnvError
from .interop.export import ExportError
from .engine.master import MasterError
from .inputs.scenario import ScenarioError
from .report.results import OutputError
from .studies.sweep import BatchInterrupted, SweepError
from .studies.tune import TuneError
from .engine.system import SystemError_
from .engine import signals
from .report.output import WriteError
from .studies.taguchi import TaguchiError
from .inputs.overrides import StartValueError
from .report.plots import PlotError

EXIT_USAGE = 2
#: ``validate``: the artefact was read and has problems (2: it cannot be read at all).
EXIT_PROBLEMS = 1
DEFAULT_FMUS = str(Path("build") / "fmus")
#: Exit code when the reader of the output went away (128 + SIGPIPE), as a shell reports it.
EXIT_BROKEN_PIPE = 141


class CliError(ValueError):
    """A bad command-line request (unknown name, unusable path)."""


# --------------------------------------------------------------------------- roll

def _roll_report(vehicle: str, paper_values: bool) -> tuple[dict, list]:
    p = load_vehicle(vehicle)
    if paper_values:
        p = p.with_buoyancy_excess(PAPER_BUOYANCY_EXCESS_MASS)
    return roll_report(p)


def cmd_roll(args: argparse.Namespace) -> int:
    report, locus = _roll_report(args.vehicle, args.paper_values)
    if args.plot:
        from .report.plots import plot_roll_locus
        plot_roll_locus(locus, Path(args.plot), title=f"Roll zero dynamics ({report['vehicle']})")
    if args.json:
        print(json.dumps({**report, "verdict": _roll_verdict(locus)}, indent=1))
        return 0
    def fmt(A):
        return "\n".join("  [" + ", ".join(f"{v:9.4f}" for v in row) + "]" for row in A)
    print(f"Roll zero dynamics of {report['vehicle']} (B = {report['buoyancy_N']:.2f} N), eq. 26:")
    print("A(U = 0 m/s) =\n" + fmt(report["A_U0"]))
    print("A(U = 1.5 m/s) =\n" + fmt(report["A_U1.5"]))
    print("   U (m/s)   eigenvalues (1/s)                         verdict")
    for item in locus:
        vals = "   ".join(f"{v.real:+.4f}{v.imag:+.4f}j" for v in item.values)
        print(f"   {item.U:5.2f}     {vals:40s}  {item.verdict}")
    print("verdict:", _roll_verdict(locus))
    return 0


def _roll_verdict(locus) -> str:
    """One verdict over the speeds: unstable, marginally or asymptotically stable, or where each holds."""
    def speeds(verdict: str) -> str:
        U = [item.U for item in locus if item.verdict == verdict]
        return f"U = {U[0]:g} m/s" if len(U) == 1 else f"U = {U[0]:g} to {U[-1]:g} m/s"
    found = list(dict.fromkeys(item.verdict for item in locus))
    if "unstable" in found:
        return f"unstable (an eigenvalue in the right half-plane at {speeds('unstable')})"
    if len(found) == 1:
        detail = " (eigenvalues on the imaginary axis)" if found[0] == "marginally stable" else ""
        return f"{found[0]} at every speed{detail}"
    return "; ".join(f"{v} at {speeds(v)}" for v in found)


# --------------------------------------------------------------------------- taguchi

def cmd_taguchi_analyze(args: argparse.Namespace) -> int:
    if args.goal == "nominal" and args.target is None:
        raise CliError("--goal nominal needs --target S")
    analysis = taguchi.analyze_csv(args.csv, goal=args.goal, target=args.target,
                                   response=args.response)
    if args.plot:
        taguchi.main_effects_plot(analysis, Path(args.plot), title=f"Main effects: {Path(args.csv).name}")
    if args.json:
        print(json.dumps(analysis.to_dict(), indent=1))
        return 0
    print(f"goal: {analysis.goal}-is-better; S/N per run (dB): "
          + ", ".join(f"{v:.2f}" for v in analysis.sn))
    for name in analysis.factor_names:
        sums = "  ".join(f"{v:8.2f}" for v in analysis.level_sums[name])
        print(f"  {name:10s} level sums: {sums}   best level {analysis.best_levels[name]}")
    return 0


# --------------------------------------------------------------------------- build, validate

def cmd_build(args: argparse.Namespace) -> int:
    from .engine.build import build_all
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr))
    built = build_all(Path(args.out), force=args.force, log=log, compiled=not args.no_compile)
    for name, path in built.items():
        print(path)
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from .interop.validate import ValidationError, validate_path
    path = Path(args.path)
    if not path.exists() and args.path == DEFAULT_FMUS:
        raise CliError(f"{args.path!r} not found (build the FMUs with: auv-cosim build)")
    try:
        findings = validate_path(path)
    except ValidationError as exc:
        raise CliError(str(exc)) from None
    for finding in findings:
        print(finding.line())
    return 0 if all(f.ok for f in findings) else EXIT_PROBLEMS


def cmd_host_env(args: argparse.Namespace) -> int:
    from .engine.hostenv import host_environment, shell_lines
    for line in shell_lines(host_environment(Path(args.fmus)), args.shell):
        print(line)
    return 0


# --------------------------------------------------------------------------- run, compare

EXIT_RUN_FAILED = 1
#: Stop time of an .ssp run whose DefaultExperiment gives none (s): the paper's paths last 200 s.
SSP_STOP_TIME = 200.0


def _controllers(text: str, *, others: bool = False) -> list[str]:
    """The controllers of ``--controllers`` (none allowed where ``others``: controller FMUs)."""
    from auv_cosim.models.control import CONTROLLERS
    names = [c.strip() for c in text.split(",") if c.strip()]
    for name in names:
        if name not in CONTROLLERS:
            raise CliError(f"--controllers: unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    if not names and not others:
        raise CliError("--controllers: give at least one controller")
    return names


def _controller_fmus(scenario, args) -> list:
    """The checked ``--controller-fmu`` files of ``run`` or ``compare`` (against the other
    components' variables as the project's FMUs declare them: nothing is built)."""
    from .engine.controller_fmu import check_controller_fmu
    from .engine.preflight import declared_or_read
    given = args.controller_fmu or []
    if isinstance(given, str):
        given = [given]
    return [check_controller_fmu(path, scenario.system(), declared_or_read()) for path in given]


def _default_folder(name: str, coupling: str) -> Path:
    """results/<name>, with the coupling when it is not the default (Gauss-Seidel)."""
    return Path("results") / (name if coupling == "gauss-seidel" else f"{name}-{coupling}")


def _whole_steps(duration: float, step_size: float, option: str = "--stop-time") -> int:
    """The number of communication steps in ``duration`` (s); refused unless whole."""
    steps = round(duration / step_size)
    if steps < 1 or abs(steps * step_size - duration) > 1e-9:
        raise CliError(f"{option} {duration:g}: must be a whole number of {step_size:g} s steps")
    return steps


def _with_stop_time(scenario, stop_time: float | None):
    """The scenario ending at ``stop_time`` (s) instead of its own duration."""
    if stop_time is None:
        return scenario
    import dataclasses
    _whole_steps(stop_time, scenario.system().step_size)
    return dataclasses.replace(scenario, duration=stop_time)


def _kept_text(folder: Path) -> str:
    return f"{folder} keeps the complete earlier run of the same inputs (this one is not kept)"


def _failure_line(label: str, failure, folder: Path, kept: bool = False) -> str:
    """The one line that says why a run stopped (a signal, or a component's failure) and
    where its results are (``kept``: the folder kept the complete earlier run instead)."""
    if failure.component == "master" and failure.message.startswith("interrupted by"):
        where = _kept_text(folder) if kept else f"results up to then in {folder}"
        return f"auv-cosim: {label}: {failure.message} at t = {failure.time:g} s; {where}"
    prefix = f"{failure.component}: "
    message = failure.message[len(prefix):] if failure.message.startswith(prefix) else failure.message
    return f"auv-cosim: {label}: {failure.component} failed at t = {failure.time:.2f} s: {message} " \
           f"({_kept_text(folder) if kept else f'results up to then in {folder}'})"


def _claim_folder(folder: Path, args, *, record: str | None, identity: dict, numbered: bool) -> Path:
    """Claim a result folder before anything runs (see :func:`auv_cosim.report.output.claim`;
    ``numbered``: a default folder, which another run's results send to NAME-2, ...) and say
    so where the results go elsewhere; returns the folder (as given, or numbered)."""
    from .report.output import claim
    held = claim(folder, record=record, identity=identity, force=args.force, numbered=numbered)
    if held.asked is None:
        return Path(folder)
    chosen = Path(folder).with_name(held.path.name)
    print(f"auv-cosim: note: {folder} holds the results of another run; this one goes to {chosen}", file=sys.stderr)
    return chosen


@dataclasses.dataclass
class _RunSetup:
    """A run checked and ready: what runs, the fingerprint of its inputs, where it writes."""

    scenario: object
    system: object
    controller_fmu: object
    inputs: str
    extra: dict
    folder: Path | None = None


def _setup_run(scenario, args, controller_fmu=None) -> _RunSetup:
    """A scenario's run (with ``controller_fmu``, a checked controller FMU, in the controller's
    place) with the command line's start values, checked in-process and nothing built: the
    start values typed by the FMUs' declared variables, the parameter values by the FMUs'
    own checks; bad input is refused here, before anything is created."""
    from .engine.controller_fmu import with_controller_fmu
    from .engine.build import intended_hash
    from .engine.preflight import check_system, declared_or_read
    from .inputs.overrides import apply_start_values
    from .report.output import INPUTS, file_digest, fingerprint
    system, extra, others = scenario.system(), {}, {}
    if controller_fmu is not None:  # the run is named after the FMU
        system = with_controller_fmu(system, controller_fmu)
        scenario = dataclasses.replace(scenario, controller=controller_fmu.name)
        extra["controller_fmu"] = str(controller_fmu.path)
        others[controller_fmu.name] = controller_fmu.path
    system, start_values = apply_start_values(system, declared_or_read(others), args.start_value or [])
    check_system(system)
    if args.seeds > 1:
        _statistics_seeds(scenario, system, args.seeds)  # a seed beyond the largest: refused before the run
    inputs = fingerprint("run", scenario, system, file_digest(controller_fmu.path) if controller_fmu else None,
                         intended_hash(Path(args.fmus)), args.coupling, args.decimate, args.format, args.seeds)
    extra[INPUTS] = inputs
    if start_values:
        extra["start_values"] = start_values
    return _RunSetup(scenario, system, controller_fmu, inputs, extra)


def _claim_run(setup: _RunSetup, args, folder: Path, numbered: bool) -> None:
    """Claim the run's folder (the same run's, or another run's only with ``--force``)."""
    from .report.output import INPUTS
    identity = {"scenario": setup.scenario.name, "controller": setup.scenario.controller, "coupling": args.coupling,
                INPUTS: setup.inputs}
    setup.folder = _claim_folder(folder, args, record="summary.json", identity=identity, numbered=numbered)


def _run_one(setup: _RunSetup, args) -> tuple[dict, object, object]:
    """Run a set-up run (the FMUs built) and write its folder; returns the summary, the result
    and the system that ran."""
    import contextlib
    from .engine.controller_fmu import fmu_folder
    from .engine.master import run_system
    from .report.output import claim
    from .report.results import Progress, write_run
    scenario, system, folder, extra = setup.scenario, setup.system, setup.folder, dict(setup.extra)
    with contextlib.ExitStack() as stack:
        fmu_dir = Path(args.fmus)
        if setup.controller_fmu is not None:
            fmu_dir = stack.enter_context(fmu_folder(system, fmu_dir, setup.controller_fmu))
        bar = Progress(f"{scenario.name} {scenario.controller}", enabled=not args.quiet)
        try:
            result = run_system(system, fmu_dir, scenario.steps(), coupling=args.coupling,
                                record_every=args.decimate, progress=bar)
        finally:
            bar.close()
        if result.interrupted_by is None and args.seeds > 1:
            stats, stopped_by = _seed_statistics(scenario, system, result, args, fmu_dir)
            if stats is not None:
                extra["seed_statistics"] = stats
            if stopped_by is not None:
                extra["seeds_interrupted_by"] = stopped_by
    summary = write_run(folder, scenario, result, fmt=args.format, system=system, extra=extra)
    kept = claim(folder).kept
    label = f"{scenario.name} with {scenario.controller}"
    if result.failure is not None:
        print(_failure_line(label, result.failure, folder, kept), file=sys.stderr)
    elif kept:
        print(f"auv-cosim: {label}: {_kept_text(folder)}", file=sys.stderr)
    return summary, result, system


def _statistics_seeds(scenario, system, count: int) -> list[int]:
    """The seeds of a run's statistics: the current's seed in ``system`` (its own) and the
    next ``count - 1``; refused (:class:`~auv_cosim.studies.seeds.SeedError`) beyond the largest."""
    from .engine.system import CURRENT
    from .studies.seeds import seeds_of
    own = int(system.component(CURRENT).parameters.get("seed", scenario.seed))
    return seeds_of(dataclasses.replace(scenario, seed=own), count)


def _seed_statistics(scenario, system, result, args, fmu_dir: Path) -> tuple[dict | None, str | None]:
    """The run's statistics over ``args.seeds`` seeds (the run's own first, then the next
    ones, run here one after the other, for their summaries only), and the signal that
    stopped them; no statistics (with a note) when the system has nothing random or a
    signal stopped the seeds' runs."""
    from .engine.master import run_system
    from .engine.system import CURRENT
    from .report.results import summary_of
    from .studies.seeds import is_random, seed_statistics, seeds_of
    label = f"{scenario.name} {scenario.controller}"
    if not is_random(scenario, system):
        _note(args, f"{scenario.name} has nothing random (no disturbances, no varying current): every seed gives "
                    "the same run, so it ran once")
        return None, None
    seeds = _statistics_seeds(scenario, system, args.seeds)
    summaries = [summary_of(scenario, result, system)]
    show = not args.quiet and sys.stderr.isatty()
    for k, seed in enumerate(seeds[1:], 2):
        if show:
            print(f"\r{label}: seed {seed} ({k} of {len(seeds)})", end="", file=sys.stderr, flush=True)
        other = run_system(system.with_parameters(CURRENT, {"seed": seed}), fmu_dir, scenario.steps(),
                           coupling=args.coupling)
        if other.interrupted_by is not None:
            _note(args, f"the runs of the other seeds were interrupted by {other.interrupted_by}; no seed statistics")
            return None, other.interrupted_by
        summaries.append(summary_of(scenario, other, system))
    if show:
        print(file=sys.stderr)
    return seed_statistics(seeds, summaries), None


def _note(args, text: str) -> None:
    if not args.quiet:
        print(f"auv-cosim: note: {text}", file=sys.stderr)


def _ssp_info(name: str, path: Path, system):
    """The run's name (the SSD's system structure name) and its controller (the FMU of the
    ``controller`` component)."""
    from .engine.system import CONTROLLER, SystemError_ as _NoComponent
    from .report.results import RunInfo
    try:
        controller = system.component(CONTROLLER).fmu.lower()
    except _NoComponent:
        controller = ""
    return RunInfo(name or path.stem, controller, f"from {path.name}")


def _run_ssp(args: argparse.Namespace) -> int:
    import tempfile
    from .engine.build import built_hash, source_hash
    from .engine.master import CoSimulation
    from .engine.preflight import configured_slave
    from .inputs.bounds import safe_name
    from .inputs.overrides import apply_start_values
    from .interop.ssp_read import read_ssp_file
    from .report.metrics import format_table
    from .report.output import INPUTS, claim, file_digest, fingerprint
    from .report.results import Progress, write_run
    if args.controller or args.controller_fmu:
        option = "--controller" if args.controller else "--controller-fmu"
        raise CliError(f"{option} does not apply to an .ssp file: its components are fixed")
    path = Path(args.scenario)
    folder = Path(args.out) if args.out else _default_folder(safe_name(path.stem), args.coupling)
    with tempfile.TemporaryDirectory(prefix="auv_ssp_") as tmp:
        ssp = read_ssp_file(path, Path(tmp))
        info = _ssp_info(ssp.name, path, ssp.system)
        steps = ssp.steps if args.stop_time is None else _whole_steps(args.stop_time - ssp.start_time,
                                                                        ssp.system.step_size)
        system, start_values = apply_start_values(ssp.system, ssp.fmu_dir, args.start_value or [])
        ours = source_hash()
        for comp in system.components:  # FMUs of this very build: their values checked in-process
            if built_hash(ssp.fmu_dir / f"{comp.fmu}.fmu") == ours:
                configured_slave(comp)
        inputs = fingerprint("ssp", file_digest(path), system, steps, ssp.start_time, args.coupling, args.decimate,
                             args.format)
        folder = _claim_folder(folder, args, record="summary.json", numbered=not args.out,
                               identity={"ssp": str(path), "coupling": args.coupling, INPUTS: inputs})
        with signals.deferred(), CoSimulation(system, ssp.fmu_dir, coupling=args.coupling) as sim:
            bar = Progress(path.stem, enabled=not args.quiet)
            try:
                result = sim.run(steps, record_every=args.decimate, progress=bar, start_time=ssp.start_time)
            finally:
                bar.close()
    extra = {"ssp": str(path), "start_time_s": ssp.start_time, INPUTS: inputs,
             **({"start_values": start_values} if start_values else {})}
    summary = write_run(folder, info, result, fmt=args.format, system=system, extra=extra)
    kept = claim(folder).kept
    if args.json:
        print(json.dumps(summary, indent=1))
    elif not args.quiet:
        if "metrics" in summary:
            print(format_table({(info.controller or path.stem).upper(): summary}))
        print(f"results in {folder}")
    if result.failure is not None:
        print(_failure_line(path.name, result.failure, folder, kept), file=sys.stderr)
    return _exit_code(result)


def cmd_run(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    if str(args.scenario).endswith(".ssp"):
        return _run_ssp(args)
    scenario = _with_stop_time(load_scenario(args.scenario), args.stop_time)
    if args.controller and args.controller_fmu:
        raise CliError("give --controller or --controller-fmu, not both")
    if args.controller:
        scenario = scenario.with_controller(args.controller)
    custom = _controller_fmus(scenario, args)
    name = custom[0].name if custom else scenario.controller
    folder = Path(args.out) if args.out else _default_folder(f"{scenario.name}-{name}", args.coupling)
    setup = _setup_run(scenario, args, custom[0] if custom else None)
    _claim_run(setup, args, folder, numbered=not args.out)
    from .engine.build import build_all
    build_all(Path(args.fmus))
    summary, result, _ = _run_one(setup, args)
    folder = setup.folder
    if args.json:
        print(json.dumps(summary, indent=1))
    elif not args.quiet:
        from .report.metrics import format_table
        from .report.quality import verdict_notes
        if "metrics" in summary:
            label, stats = name.upper(), summary.get("seed_statistics")
            print(format_table({label: summary}, {label: stats} if stats else None))
            print("\n".join(verdict_notes(label, summary, stats)))
        print(f"results in {folder}")
    return _exit_code(result, summary)


def _exit_code(result, summary=None) -> int:
    stopped_by = result.interrupted_by or (summary or {}).get("seeds_interrupted_by")
    if stopped_by is not None:
        return signals.exit_code(signals.number(stopped_by))
    return 0 if result.failure is None else EXIT_RUN_FAILED


def cmd_compare(args: argparse.Namespace) -> int:
    from .engine.build import build_all
    from .report.output import INPUTS, claim, fingerprint
    from .report.results import write_comparison
    from .inputs.scenario import load_scenario
    base = _with_stop_time(load_scenario(args.scenario), args.stop_time)
    folder = Path(args.out) if args.out else _default_folder(f"{base.name}-compare", args.coupling)
    names = _controllers(args.controllers, others=bool(args.controller_fmu))
    custom = _controller_fmus(base, args)
    runs = [(name, base.with_controller(name), None) for name in names] + [(c.name, base, c) for c in custom]
    seen: set[str] = set()
    for name, _, _ in runs:  # each run has its folder, named by its controller (an FMU by its file)
        if name.lower() in seen:
            raise CliError(f"compare: two runs named {name!r}; give each controller once and each "
                           "--controller-fmu a file name of its own")
        seen.add(name.lower())
    setups = [(name, _setup_run(scenario, args, fmu)) for name, scenario, fmu in runs]  # every run checked first
    inputs = fingerprint("compare", base, [(name, setup.inputs) for name, setup in setups])
    folder = _claim_folder(folder, args, record=None, identity={"scenario": base.name, INPUTS: inputs},
                           numbered=not args.out)
    for name, setup in setups:  # every run's folder before the first run
        _claim_run(setup, args, folder / name, numbered=False)
    build_all(Path(args.fmus))
    summaries, series, code, system = {}, {}, 0, None
    for name, setup in setups:
        summary, result, system = _run_one(setup, args)
        summaries[name], series[name] = summary, result.series
        code = max(code, _exit_code(result, summary))
        if result.interrupted_by is not None or summary.get("seeds_interrupted_by"):
            break
    partial = len(summaries) < len(setups) or any(s.get("interrupted") or s.get("seeds_interrupted_by")
                                                  for s in summaries.values())
    text = write_comparison(folder, base, series, summaries, fmt=args.format, system=system,
                            statistics={n: s["seed_statistics"] for n, s in summaries.items()
                                        if s.get("seed_statistics")},
                            about={"scenario": base.name, INPUTS: inputs, "interrupted": partial})
    if claim(folder).kept:
        print(f"auv-cosim: compare {base.name}: {folder} keeps the complete earlier comparison of the same inputs",
              file=sys.stderr)
    if args.json:
        print(json.dumps({"scenario": base.name, "runs": list(summaries.values())}, indent=1))
    elif not args.quiet:
        print(text + f"\nresults in {folder}")
    return code


# --------------------------------------------------------------------------- export

def cmd_export(args: argparse.Namespace) -> int:
    from .engine.build import build_all
    from .interop.export import write_osp, write_ssp
    from .inputs.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    if args.controller:
        scenario = scenario.with_controller(args.controller)
    if not args.ssp and not args.osp:
        raise CliError("give --ssp FILE.ssp and/or --osp DIR")
    from .engine.preflight import check_system
    from .report.output import check_target
    system = scenario.system()
    check_system(system)  # an SSP file with a value its FMU refuses is not written
    if args.ssp:  # the targets before the build
        if not args.ssp.endswith(".ssp"):
            raise CliError(f"--ssp {args.ssp!r}: the file name must end in .ssp")
        check_target(args.ssp, folder=False)
    if args.osp:
        check_target(args.osp, folder=True)
    fmu_dir = Path(args.fmus)
    build_all(fmu_dir)
    duration = scenario.steps() * system.step_size
    if args.ssp:
        from .report.output import replaced
        with replaced(Path(args.ssp)) as tmp:  # never a cut archive under the final name
            write_ssp(system, fmu_dir, tmp, name=scenario.name, stop_time=duration)
        print(args.ssp)
    if args.osp:
        print(write_osp(system, fmu_dir, Path(args.osp)))
    return 0


# --------------------------------------------------------------------------- tune, sweep

def _workers(args: argparse.Namespace) -> dict:
    return {"workers": args.workers, "scheduler": args.scheduler}


def _check_scheduler(args: argparse.Namespace) -> None:
    """Refuse a malformed ``--scheduler`` address before anything is built or run."""
    from .studies.cluster import ClusterError, check_address
    if getattr(args, "scheduler", None) is not None:
        try:
            check_address(args.scheduler)
        except ClusterError as exc:
            raise CliError(str(exc)) from None


def _study_inputs(kind: str, args: argparse.Namespace, *parts) -> str:
    """The fingerprint of a study's inputs: ``parts`` (its scenarios, levels, grid), the FMUs'
    build and the format of its figures."""
    from .engine.build import intended_hash
    from .report.output import fingerprint
    return fingerprint(kind, *parts, intended_hash(Path(args.fmus)), args.format)


def _check_batch(specs, folder: Path, record: str, identity: dict, args: argparse.Namespace) -> Path:
    """Every run's parameter values and the scheduler's address checked in-process and the
    output folder claimed (a default one numbered if it holds another study), before the
    first run (bad input: exit 2, nothing created); returns the folder."""
    from .engine.preflight import check_system
    for spec in specs:
        try:
            check_system(spec.scenario.system())
        except MasterError as exc:
            raise CliError(f"run {spec.label}: {exc}") from None
    _check_scheduler(args)
    return _claim_folder(folder, args, record=record, identity=identity, numbered=not args.out)


def _interrupted_batch(what: str, exc, folder: Path) -> int:
    from .report.output import claim
    done = sum(o is not None for o in exc.outcomes)
    where = (f"{folder} keeps the complete earlier {what} of the same inputs (the finished runs are not kept)"
             if claim(folder).kept else f"the finished runs are in {folder}")
    print(f"auv-cosim: {what} interrupted by {signals.describe(exc.signum)} after {done} of {len(exc.outcomes)} "
          f"runs; {where}", file=sys.stderr)
    return signals.exit_code(exc.signum)


def cmd_tune(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    from .studies.sweep import BatchInterrupted, print_progress
    from .studies.tune import (AROUND_LEVELS, OBJECTIVES, PAPER_FACTORS, around_factors, load_levels, tune,
                               tune_specs, write_tune, write_tune_interrupted)
    scenarios = [load_scenario(name).with_controller(args.controller) for name in args.scenario]
    first = scenarios[0]
    if args.levels == "paper":
        if args.controller not in PAPER_FACTORS:
            raise CliError(f"the paper gives no Taguchi levels for {args.controller}; pass --levels FILE")
        factors, levels_from = PAPER_FACTORS[args.controller], "the paper's levels (Annexure A.2)"
    elif args.levels:
        factors, levels_from = load_levels(Path(args.levels)), f"the levels file {args.levels}"
    else:
        factors = around_factors(first)
        steps = ", ".join(f"{v:.3g}" for v in AROUND_LEVELS[len(factors[0].levels)])
        levels_from = f"multipliers ({steps}) of the gains of {first.name}"
    names = "+".join(s.name for s in scenarios)
    folder = Path(args.out) if args.out else Path("results") / f"{names}-tune-{args.controller}"
    from .report.output import INPUTS
    identity = {"scenario": names, "controller": args.controller,
                INPUTS: _study_inputs("tune", args, scenarios, factors, args.objective)}
    folder = _check_batch(tune_specs(scenarios, factors, Path(args.fmus)), folder, "tune.json", identity, args)
    if not args.quiet:
        print(f"auv-cosim: levels: {levels_from}; objective: {OBJECTIVES[args.objective]}", file=sys.stderr)
    progress = None if args.quiet else print_progress(f"tune {names} {args.controller}")
    try:
        result = tune(scenarios, factors, Path(args.fmus), progress=progress, quiet=args.quiet,
                      objective=args.objective, levels_from=levels_from, **_workers(args))
    except BatchInterrupted as exc:
        write_tune_interrupted(folder, factors, exc.outcomes, scenarios, signals.name(exc.signum), args.objective,
                               identity)
        print("auv-cosim: no Taguchi analysis: it needs every run of the array", file=sys.stderr)
        return _interrupted_batch("tune", exc, folder)
    write_tune(result, folder, identity, fmt=args.format)
    report = result.to_dict()
    if not args.quiet:
        for warning in result.warnings:
            print(f"auv-cosim: warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=1))
    elif not args.quiet:
        from .report.text import tune_text
        print(tune_text(result, report))
        print(f"results in {folder}")
    if result.interrupted_by is not None:
        from .report.output import claim
        where = (f"{folder} keeps the complete earlier tuning of the same inputs" if claim(folder).kept
                 else f"the array's runs and analysis are in {folder}")
        print(f"auv-cosim: the confirmation run was interrupted by {signals.describe(result.interrupted_by)}; "
              f"{where}", file=sys.stderr)
        return signals.exit_code(result.interrupted_by)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    from .report.output import INPUTS, staged, write_rows_csv
    from .report.plots import plot_sweep
    from .studies.sweep import (BatchInterrupted, parse_vary, print_progress, run_batch, statistics, sweep_rows,
                                sweep_specs)
    base = load_scenario(args.scenario)
    vary = parse_vary(args.vary or [])
    specs = sweep_specs(base, vary, args.seeds, Path(args.fmus))
    folder = Path(args.out) if args.out else Path("results") / f"{base.name}-sweep"
    inputs = _study_inputs("sweep", args, base, vary, args.seeds)
    folder = _check_batch(specs, folder, "sweep.json", {"scenario": base.name, INPUTS: inputs}, args)
    progress = None if args.quiet else print_progress(f"sweep {base.name}")
    interrupted = None
    try:
        outcomes = run_batch(specs, progress=progress, quiet=args.quiet, **_workers(args))
    except BatchInterrupted as exc:
        outcomes, interrupted = exc.outcomes, exc
    finished = [(s, o) for s, o in zip(specs, outcomes) if o is not None]  # None: not run (interrupted)
    factors = [key for key, _ in vary]
    rows = sweep_rows([s for s, _ in finished], [o for _, o in finished])
    stats = statistics(rows, factors)
    report = {"scenario": base.name, INPUTS: inputs, "factors": factors, "seeds": args.seeds,
              "interrupted": interrupted is not None,
              "runs_done": len(rows), "runs_total": len(specs), "runs": rows, "statistics": stats}
    with staged(folder, record="sweep.json") as stage:
        if rows:
            write_rows_csv(stage.path("sweep.csv"), rows)
            write_rows_csv(stage.path("sweep_stats.csv"), stats)
        if any(r["total_sae_mean"] is not None for r in stats):
            plot_sweep(stats, factors, stage.path(f"sweep.{args.format}"),
                       title=f"Sweep of {base.name}: total SAE over {args.seeds} seed{'s' if args.seeds > 1 else ''} "
                             "per combination")
        stage.write_record(report)
    if interrupted is not None:
        return _interrupted_batch("sweep", interrupted, folder)
    failed = [r for r in rows if r["error"]]
    if args.json:
        print(json.dumps(report, indent=1))
    elif not args.quiet:
        head = [*factors, "runs", "failed", "diverged", "within_limits"]
        print(" ".join(f"{h:>13s}" for h in head) + "   total SAE: mean       std       min       max")
        for r in stats:
            cells = [f"{str(r[h]):>13s}" for h in factors] + [f"{r[h]:13d}" for h in head[len(factors):]]
            numbers = [r[f"total_sae_{k}"] for k in ("mean", "std", "min", "max")]
            print(" ".join(cells) + "   " + " ".join("         -" if v is None else f"{v:10.4g}" for v in numbers))
        print(f"results in {folder}")
    for r in failed:
        print(f"auv-cosim: sweep run {r['run']} failed: {r['error']}", file=sys.stderr)
    return EXIT_RUN_FAILED if failed else 0


def _numbers(option: str, text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CliError(f"{option} {text!r}: must be comma-separated numbers") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise CliError(f"{option} {text!r}: must be comma-separated finite numbers")
    return values


def cmd_envelope(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    from .report.metrics import POSITION_LIMIT
    from .studies.envelope import envelope, write_envelope
    from .studies.sweep import print_progress
    paper = load_scenario(args.scenario)
    recommended = load_scenario(args.recommended or f"{paper.name}_guided")
    if args.controller:
        paper, recommended = paper.with_controller(args.controller), recommended.with_controller(args.controller)
    if args.from_s < 0.0 or not math.isfinite(args.from_s):
        raise CliError(f"--from-s {args.from_s!r}: must be a non-negative number of seconds")
    import dataclasses
    configs = {"paper": dataclasses.replace(paper, evaluate_from=args.from_s),
               "recommended": dataclasses.replace(recommended, evaluate_from=args.from_s)}
    speeds = _numbers("--speeds", args.speeds)
    directions = _numbers("--directions", args.directions)
    folder = Path(args.out) if args.out else Path("results") / f"{paper.name}-envelope-{paper.controller}"
    from .engine.preflight import check_system
    from .report.output import INPUTS
    for scenario in configs.values():
        check_system(scenario.system())
    _check_scheduler(args)
    label = f"{paper.name} ({paper.controller.upper()})"
    inputs = _study_inputs("envelope", args, configs, speeds, directions, args.alpha_deg)
    folder = _claim_folder(folder, args, record="envelope.json", identity={"scenario": label, INPUTS: inputs},
                           numbered=not args.out)
    progress = None if args.quiet else print_progress(f"envelope {paper.name} {paper.controller}")
    cells = envelope(configs, Path(args.fmus), speeds=speeds, directions=directions, alpha_deg=args.alpha_deg,
                     progress=progress, **_workers(args))
    doc = write_envelope(cells, folder, scenario=label, fmt=args.format, extra={INPUTS: inputs})
    if args.json:
        print(json.dumps(doc, indent=1))
    elif not args.quiet:
        for name, scenario in configs.items():
            up_to = doc["within_up_to_m_s"][name]
            print(f"{name} ({scenario.name}): within Table 2 in every direction up to "
                  + ("no tested speed" if up_to is None else f"{up_to:g} m/s"))
        print(f"results in {folder} (cells within {POSITION_LIMIT:g} m and 5 deg are dotted in envelope.{args.format})")
    return 0


def cmd_trim(args: argparse.Namespace) -> int:
    import numpy as np
    from .engine.runner import inprocess_setup
    from .inputs.scenario import load_scenario
    from .report.authority import scenario_speed_range, scenario_trim, speed_range_lines, trim_verdict
    scenario = load_scenario(args.scenario)
    report = scenario_trim(scenario)
    speeds = None if args.no_speed_range else scenario_speed_range(scenario)
    speed, current = report["path_speed"], np.array(report["current"])
    if args.json:
        print(json.dumps({**report, **({} if speeds is None else {"speed_range": {
            k: v for k, v in speeds.items() if k not in report}})}, indent=1))
        return 0
    deg = 180.0 / math.pi
    phi, theta, psi = (deg * a for a in report["attitude"])
    which = "the speed law's speed" if scenario.path_following else "the trajectory's cruise speed"
    print(f"{scenario.name}: {scenario.vehicle} holding a straight path at {speed:g} m/s ({which}) in the scenario's "
          f"mean current, relative velocity (" + ", ".join(f"{v:.3f}" for v in report["relative_velocity"]) + ") m/s")
    print(f"  needs thrust {report['thrust']:.1f} N, stern {deg * report['stern']:.2f} deg, rudder "
          f"{deg * report['rudder']:.2f} deg at roll {phi:.2f}, pitch {theta:.2f}, yaw {psi:.2f} deg")
    print(f"  limits: surfaces {deg * report['surface_limit']:.1f} deg, thrust {report['thrust_limit']:g} N; "
          f"{trim_verdict(report)}")
    if args.pitch_deg:
        from auv_cosim.models.trim import steady_trim_at_pitch
        from .report.authority import SEARCH_BOUND
        model = inprocess_setup(scenario).plant
        print("  letting the depth go (the path's horizontal velocity kept), per pitch angle:")
        for theta_deg in _numbers("--pitch-deg", args.pitch_deg):
            trim, w = steady_trim_at_pitch(model, np.array([speed, 0.0, 0.0]), current, theta_deg / deg,
                                           surface_bound=SEARCH_BOUND)
            state = "within the limits" if trim.within_limits else "beyond the limits"
            print(f"    pitch {theta_deg:6.1f} deg: stern {deg * trim.command[1]:7.2f} deg, rudder "
                  f"{deg * trim.command[2]:6.2f} deg, vertical speed {w:+.2f} m/s (down +): {state}")
    if speeds is not None:
        print("\n".join("  " + line for line in speed_range_lines(speeds)))
    return 0


# --------------------------------------------------------------------------- bench

def cmd_bench(args: argparse.Namespace) -> int:
    from auv_cosim.fmus.support import COMMUNICATION_STEP
    from .studies.bench import benchmark, format_report
    _whole_steps(args.sweep_seconds, COMMUNICATION_STEP, "--sweep-seconds")
    say = (lambda text: None) if args.quiet or args.json else (lambda text: print(text, file=sys.stderr, flush=True))
    result = benchmark(Path(args.fmus), repeat=args.repeat, sweep_seconds=args.sweep_seconds,
                       long_run=not args.no_long_run, sweep=not args.no_sweep, libcosim=not args.no_libcosim,
                       say=say)
    print(json.dumps(result, indent=1) if args.json else format_report(result))
    return 0


# --------------------------------------------------------------------------- reproduce

def cmd_reproduce(args: argparse.Namespace) -> int:
    from .studies.reproduce import reproduce
    _check_scheduler(args)
    return reproduce(Path(args.out), fmu_dir=Path(args.fmus), quiet=args.quiet, workers=args.workers,
                     scheduler=args.scheduler, only=args.only, decimate=args.decimate, fmt=args.format,
                     seeds=args.seeds, resume=args.resume, force=args.force)


# --------------------------------------------------------------------------- list

#: Units whose values ``list`` also shows in degrees.
ANGLE_UNITS = ("rad", "rad/s", "rad/s2")


def _start_text(kind: str, start: object) -> str:
    """A start value as the listing shows it: a Real with the digits of a message (the JSON
    listing keeps the model description's exact text)."""
    if kind == "Real":
        try:
            return number_text(float(start))
        except (TypeError, ValueError):
            pass
    return str(start)


def _list_parameters(fmu_dir: Path, names: Sequence[str]) -> dict[str, list[dict]]:
    """Each FMU's parameters from its model description: name, type, unit, start, description."""
    from fmpy import read_model_description
    from .engine.build import FMUS, build_all
    known = [spec.name for spec in FMUS]
    for name in names:
        if name not in known:
            raise CliError(f"unknown FMU {name!r} (FMUs: {', '.join(known)})")
    build_all(fmu_dir)
    out = {}
    for name in names or known:
        md = read_model_description(str(fmu_dir / f"{name}.fmu"), validate=False)
        out[name] = [{"name": v.name, "type": v.type,
                      "unit": v.unit or (v.declaredType.unit if v.declaredType is not None else None) or "",
                      "start": v.start, "description": v.description or ""}
                     for v in md.modelVariables if v.causality == "parameter"]
    return out


def _vehicle_line(p) -> str:
    return (f"L = {p.L:g} m, m = {p.m:g} kg, thrust up to {p.actuators.thrust_max:g} N, "
            f"fins up to {math.degrees(p.actuators.surface_max):g} deg")


def cmd_list(args: argparse.Namespace) -> int:
    from auv_cosim.models.control import CONTROLLERS
    from auv_cosim.models.trajectory import TRAJECTORIES, get_trajectory
    from .engine.system import CONTROLLER_FMUS
    from .inputs.scenario import load_scenario, scenario_names
    what = args.what
    catalogue: dict[str, object] = {}
    if what in ("all", "scenarios"):
        catalogue["scenarios"] = {n: load_scenario(n).description for n in scenario_names()}
    if what in ("all", "vehicles"):
        catalogue["vehicles"] = {n: _vehicle_line(load_vehicle(n)) for n in vehicle_names()}
    if what in ("all", "trajectories"):
        speeds = {n: get_trajectory(n).speed for n in TRAJECTORIES}
        catalogue["trajectories"] = {n: f"{v.duration:g} s, cruise {v.U_max:g} m/s after a {v.T_ramp:g} s ramp "
                                        "(docs/trajectories.md)" for n, v in speeds.items()}
    if what in ("all", "controllers"):
        catalogue["controllers"] = {n: f"{CONTROLLER_FMUS[n]} FMU" for n in CONTROLLERS}
    if what == "parameters":
        catalogue["parameters"] = _list_parameters(Path(args.fmus), args.fmu)
    elif args.fmu:
        raise CliError("FMU names go with: auv-cosim list parameters [FMU ...]")
    if args.json:
        print(json.dumps(catalogue, indent=1))
        return 0
    for section, entries in catalogue.items():
        if section == "parameters":
            for fmu, params in entries.items():
                print(f"{fmu} parameters (set with -p COMPONENT.NAME=VALUE, SI units):")
                width = max(len(p["name"]) for p in params)
                for p in params:
                    unit = f" [{p['unit']}]" if p["unit"] else ""
                    start = _start_text(p["type"], p["start"])
                    if p["unit"] in ANGLE_UNITS and start != str(p["start"]):  # not round in rad: an angle set in deg
                        unit += f" ({number_text(math.degrees(float(p['start'])))} {p['unit'].replace('rad', 'deg')})"
                    print(f"  {p['name']:{width}s}  {p['type']:7s} start {start}{unit}  {p['description']}")
            continue
        print(f"{section}:")
        width = max(len(n) for n in entries)
        for name, text in entries.items():
            print(f"  {name:{width}s}  {text}")
    return 0


# --------------------------------------------------------------------------- parser

def _int_at_least(minimum: int, rule: str):
    """An argparse type: an integer of at least ``minimum`` (``rule`` says so in the error)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} {rule}")
        return value
    return parse


_positive_int = _int_at_least(1, "must be at least 1")
_nonnegative_int = _int_at_least(0, "must not be negative")


def _seconds(text: str) -> float:
    """An argparse type: a positive, finite time in seconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a positive number of seconds")
    return value


def _version_text() -> str:
    """auv-cosim's version and those of the FMI layers it runs on."""
    from importlib.metadata import PackageNotFoundError, version
    def of(package: str) -> str:
        try:
            return version(package)
        except PackageNotFoundError:
            return "not installed"
    return (f"auv-cosim {of('auv-cosim')} (fmpy {of('fmpy')}, PythonFMU {of('pythonfmu')}, "
            f"Python {sys.version.split()[0]})")


def _format_option(p: argparse.ArgumentParser) -> None:
    from .report.plots import FORMATS
    p.add_argument("--format", choices=FORMATS, default="png", help="file format of the figures (default: png)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv-cosim",
        description="Tracking control of an under-actuated AUV (Santhakumar & Asokan) "
                    "as FMI co-simulation components.")
    parser.add_argument("--version", action="version", version=_version_text())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")


    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
        p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs, built if needed "
                       "(default: build/fmus)")
        p.add_argument("--decimate", type=_positive_int, default=1, metavar="K",
                       help="record every K-th communication step (default: 1)")
        p.add_argument("--json", action="store_true", help="print the summary as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
        p.add_argument("--force", action="store_true", help="overwrite the results of another run in --out")
        p.add_argument("--seeds", type=_positive_int, default=1, metavar="N",
                       help="judge a scenario with random disturbances over the seeds s, s+1, ..., s+N-1 (s: its "
                       "own): the run of s writes its files, the others add the median, the worst and the counts "
                       "within and clean (default: 1)")
        p.add_argument("--stop-time", type=_seconds, metavar="SECONDS",
                       help="simulate to this time instead of the scenario's duration")
        p.add_argument("-p", "--start-value", action="append", metavar="COMPONENT.NAME=VALUE",
                       help="set an FMU parameter, e.g. -p controller.K_P.x=10 (typed as the FMU variable, SI "
                            "units; repeatable; the parameters: auv-cosim list parameters)")
        _format_option(p)

    from .studies.reproduce import DEFAULT_DECIMATE
    from .studies.seeds import MAIN_JOB_SEEDS
    p = sub.add_parser("reproduce", help="build the FMUs and run the paper's scenarios: results, tables, plots")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs (default: build/fmus)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=_nonnegative_int, metavar="N",
                       help="worker processes of a local Dask cluster (default: all cores; 0: serial, no Dask)")
    group.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these scenarios of the main job")
    p.add_argument("--resume", action="store_true", help="finish an interrupted main job: its finished runs of the "
                   "same inputs are not run again")
    p.add_argument("--force", action="store_true", help="write over folders in --out that hold other commands' "
                   "results")
    p.add_argument("--seeds", type=_positive_int, default=MAIN_JOB_SEEDS, metavar="N",
                   help=f"seeds of each scenario with random disturbances (default: {MAIN_JOB_SEEDS}; 1: only the "
                        "scenario's own)")
    p.add_argument("--decimate", type=_positive_int, default=DEFAULT_DECIMATE, metavar="K",
                   help=f"write every K-th step to the CSV files (default: {DEFAULT_DECIMATE}, i.e. 0.1 s; "
                        "the summaries and tables always use every step)")
    _format_option(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("run", help="run one scenario through the FMU co-simulation")
    p.add_argument("scenario", help="a shipped scenario name (fig4, fig10, ...), a TOML file or an .ssp file")
    p.add_argument("--controller", choices=("mbc", "pid", "smc"), help="override the scenario's controller")
    p.add_argument("--controller-fmu", metavar="FILE.fmu", help="run your own controller FMU in the controller's "
                   "place (outputs cmd.thrust, cmd.stern, cmd.rudder; inputs by name: eta.*, nu.*, ref.*, ...)")
    p.add_argument("--out", help="output folder (default: results/<scenario>-<controller>)")
    run_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("export", help="write the scenario's system as SSP 1.0 and/or OSP configuration")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--controller", choices=("mbc", "pid", "smc"), help="override the scenario's controller")
    p.add_argument("--ssp", metavar="FILE.ssp", help="write an SSP archive (SystemStructure.ssd and the FMUs)")
    p.add_argument("--osp", metavar="DIR", help="write OspSystemStructure.xml, the FMUs and their OSP model "
                   "descriptions to DIR")
    p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs, built if needed")
    p.set_defaults(func=cmd_export)

    def batch_options(p: argparse.ArgumentParser) -> None:
        group = p.add_mutually_exclusive_group()
        group.add_argument("--workers", type=_nonnegative_int, default=2,
                           help="worker processes of a local Dask cluster (0: serial, no Dask; default 2)")
        group.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
        p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs, built if needed")
        p.add_argument("--out", help="output folder")
        p.add_argument("--json", action="store_true", help="print the result as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress, no table")
        p.add_argument("--force", action="store_true", help="overwrite the results of another study in --out")
        _format_option(p)

    p = sub.add_parser("tune", help="Taguchi robust tuning of a controller's gains by co-simulation")
    p.add_argument("scenario", nargs="+", help="shipped scenario names or TOML files: every array row runs on "
                   "each (the noise conditions of the robust design)")
    p.add_argument("--controller", required=True, choices=("mbc", "pid", "smc"))
    p.add_argument("--levels", metavar="FILE|paper", help="TOML with [[factor]] name, parameters, levels, or "
                   "'paper' for the paper's levels (mbc, pid); default: multipliers of the first scenario's gains "
                   "(0.5 to 2)")
    p.add_argument("--objective", choices=("sae", "sae+effort"), default="sae",
                   help="the response: total SAE (the paper's), or SAE plus the actuators' command travel and "
                   "time at the limit (default: sae)")
    batch_options(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("sweep", help="Monte Carlo / parameter sweep of a scenario on Dask")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--vary", action="append", metavar="KEY=V1,V2,...",
                   help="seed, controller, current.V_c|alpha_deg|beta_deg|force_amplitude|moment_amplitude, "
                        "vehicle.<FMU parameter>, controller.<FMU parameter>; repeatable (full factorial)")
    p.add_argument("--seeds", type=_positive_int, default=1, help="runs per combination with seeds s, s+1, ...")
    batch_options(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("envelope", help="robustness envelope: a grid of current speeds and directions, the "
                       "paper's configuration against the recommended one, polar maps")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file (the paper's configuration)")
    p.add_argument("--recommended", metavar="SCENARIO", help="the recommended configuration (default: "
                   "<scenario>_guided)")
    p.add_argument("--controller", choices=("mbc", "pid", "smc"), help="override both scenarios' controller")
    p.add_argument("--speeds", default="0,0.25,0.5,0.75,1.0", help="current speeds in m/s (default 0 to 1 by 0.25)")
    p.add_argument("--directions", default=",".join(str(d) for d in range(0, 360, 30)),
                   help="current directions beta in deg (default every 30 deg)")
    p.add_argument("--alpha-deg", type=float, default=0.0, help="angle of attack of the current: a vertical "
                   "component (deg, default 0)")
    p.add_argument("--from-s", type=float, default=60.0, help="both configurations are judged over the cruise "
                   "part from this time on (s, default 60: after the start transient in a current)")
    batch_options(p)
    p.set_defaults(func=cmd_envelope)

    p = sub.add_parser("trim", help="the steady flight that holds the scenario's straight path in its current: "
                       "the commands it needs against the actuator limits (an authority bound), and the range of "
                       "ground speeds along the path at which it can be held")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--no-speed-range", action="store_true", help="only the flight at the scenario's speed, not "
                   "the range of speeds along the straight line and the path's tangents (about 20 s)")
    p.add_argument("--pitch-deg", metavar="LIST", help="also the steady flights at these pitch angles that keep "
                   "the horizontal path but let the depth go (comma-separated, deg)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("bench", help="measure the cost of a run, of a sweep and of each part (on demand)")
    p.add_argument("--repeat", type=_positive_int, default=3, help="repetitions of each timing (the minimum "
                   "CPU and wall time are reported)")
    p.add_argument("--sweep-seconds", type=_seconds, default=50.0, help="simulated length of each tuning-array run")
    p.add_argument("--no-long-run", action="store_true", help="skip the 2-hour mission memory check")
    p.add_argument("--no-sweep", action="store_true", help="skip the serial and parallel L25 sweep")
    p.add_argument("--no-libcosim", action="store_true", help="skip the run in OSP libcosim")
    p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs, built if needed")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("compare", help="run several controllers on one scenario: one table, one figure")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--controllers", default="mbc,pid,smc", help="comma-separated (default: mbc,pid,smc; may be "
                   "empty with --controller-fmu)")
    p.add_argument("--controller-fmu", action="append", metavar="FILE.fmu", help="also run your own controller "
                   "FMU in the controller's place (repeatable; see run --controller-fmu)")
    p.add_argument("--out", help="output folder (default: results/<scenario>-compare)")
    run_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("build", help="build the seven FMUs (skipped while their sources are unchanged)")
    p.add_argument("--out", default=str(Path("build") / "fmus"), help="output folder (default: build/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--quiet", action="store_true", help="only print the FMU paths")
    p.add_argument("--no-compile", action="store_true",
                   help="do not compile the kernels with Cython: the FMUs run them as Python source (kept so "
                        "by the other commands while the sources are unchanged)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("list", help="what there is: scenarios, vehicles, trajectories, controllers, and each "
                       "FMU's parameters (units, start values, descriptions)")
    p.add_argument("what", nargs="?", default="all",
                   choices=("all", "scenarios", "vehicles", "trajectories", "controllers", "parameters"))
    p.add_argument("fmu", nargs="*", metavar="FMU", help="with parameters: only these FMUs (e.g. MBC Vehicle)")
    p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs, built if needed (default: build/fmus)")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("validate", help="check an FMU, a folder of FMUs, an OSP folder or an .ssp; exit code 1 "
                       "on any problem, 2 if PATH cannot be read as one of these")
    p.add_argument("path", nargs="?", default=DEFAULT_FMUS, metavar="PATH",
                   help="an .fmu, a folder of FMUs (default: build/fmus), an exported OSP folder or an .ssp")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("host-env", help="the environment a non-Python FMI host needs for the FMUs, as shell lines")
    p.add_argument("--fmus", default=DEFAULT_FMUS, help="folder of the FMUs (default: build/fmus)")
    p.add_argument("--shell", choices=("sh", "csh", "fish"), default="sh", help="syntax of the lines (default: sh)")
    p.set_defaults(func=cmd_host_env)

    p = sub.add_parser("roll", help="roll zero-dynamics analysis (paper section 3.2, Fig. 3)")
    p.add_argument("--vehicle", default="flatfish", help=f"parameter set ({', '.join(vehicle_names())}) "
                   "or a TOML file")
    p.add_argument("--paper-values", action="store_true",
                   help="use the paper's buoyancy B = 14391.27 N (5 kg positive) as in its eq. 27")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE", help="write the eigenvalue locus (.png, .svg or .pdf)")
    p.set_defaults(func=cmd_roll)

    p = sub.add_parser("taguchi", help="Taguchi robust design (paper Annexure A.2)")
    tsub = p.add_subparsers(dest="taguchi_command", required=True, metavar="ACTION")
    a = tsub.add_parser("analyze", help="S/N analysis of means of a design CSV")
    a.add_argument("csv", help="CSV: one column of 1-based levels per factor and a response column")
    a.add_argument("--goal", choices=taguchi.GOALS, default="smaller")
    a.add_argument("--target", type=float, help="target value S of nominal-is-best")
    a.add_argument("--response", help="response column (default: the last column)")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--plot", metavar="FILE", help="write the main-effects plot (.png, .svg or .pdf)")
    a.set_defaults(func=cmd_taguchi_analyze)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except WriteError as exc:  # the results could not be written
        print(f"auv-cosim: error: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except (ModelError, TaguchiError, CliError, BuildError, MasterError, SystemError_, ScenarioError,
            ExportError, SweepError, TuneError, OutputError, HostEnvError, StartValueError, PlotError,
            ControllerFmuError, AuvCosimError) as exc:  # bad input, named with its value
        print(f"auv-cosim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BatchInterrupted as exc:  # a batch without its own partial results (envelope)
        done = sum(o is not None for o in exc.outcomes)
        print(f"auv-cosim: interrupted by {signals.describe(exc.signum)} after {done} of {len(exc.outcomes)} runs; "
              "nothing written", file=sys.stderr)
        return signals.exit_code(exc.signum)
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"auv-cosim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def entry() -> None:
    """The console script: run :func:`main`, then end the process at once.

    SIGINT, SIGTERM and SIGHUP stop a run between two steps and its partial results are
    written (:mod:`auv_cosim.engine.signals`); anywhere else they end the command with
    one line; the exit code is then 128 + the signal number. PythonFMU's binaries can
    corrupt the heap while the process tears down after they were used (upstream issue
    NTNU-IHB/PythonFMU#228: "free(): corrupted ... chunks" at exit, seen here about once
    in 30 processes). Everything is written and flushed by then, so the process ends with
    ``os._exit`` and skips that teardown; the extracted FMU folders are removed first.
    """
    signals.install("running")
    try:
        code = main()
    except signals.Interrupted as exc:
        with signals.deferred():
            print(f"auv-cosim: {exc}", file=sys.stderr)
        code = signals.exit_code(exc.signum)
    with signals.deferred():  # nothing interrupts the cleanup
        if signals.interrupted() is not None:
            code = signals.exit_code(signals.interrupted())
        from .engine import scratch
        from .report.output import release_all
        release_all()
        scratch.cleanup()
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            _silence_stdout()
            code = code or EXIT_BROKEN_PIPE
        signals.flush_streams()
    os._exit(code)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that nothing more is written to a closed pipe."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":  # pragma: no cover
    entry()
