"""The ``auv-cosim`` command line.

Errors in what the user gave (files, names, values) end with one line on stderr and
exit code 2, never a traceback.
"""
from __future__ import annotations

if __name__ == "__main__":  # started as a script: take the signals before the imports below
    from orchestrator.engine import signals as _signals
    _signals.install("startup")

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from models.errors import ModelError
from models.parameters import load_vehicle, vehicle_names
from models.roll import PAPER_BUOYANCY_EXCESS_MASS, roll_report

from .studies import taguchi
from .engine.build import BuildError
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

#: Speeds of the roll analysis, the paper's Fig. 3 range (m/s).
EXIT_USAGE = 2
#: ``validate``: the artefact was read and has problems (2: it cannot be read at all).
EXIT_PROBLEMS = 1
DEFAULT_FMUS = str(Path("build") / "fmus")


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
        print(json.dumps(report, indent=1))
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
    print("stable (no eigenvalue in the right half-plane):", "yes" if report["stable"] else "no")
    return 0


# --------------------------------------------------------------------------- taguchi

def cmd_taguchi_analyze(args: argparse.Namespace) -> int:
    if args.goal == "nominal" and args.target is None:
        raise CliError("--goal nominal needs --target S")
    analysis = taguchi.analyze_csv(args.csv, goal=args.goal, target=args.target,
                                   response=args.response)
    if args.plot:
        taguchi.main_effects_plot(analysis, Path(args.plot))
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
    built = build_all(Path(args.out), force=args.force, log=log)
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


def _controllers(text: str) -> list[str]:
    from models.control import CONTROLLERS
    names = [c.strip() for c in text.split(",") if c.strip()]
    for name in names:
        if name not in CONTROLLERS:
            raise CliError(f"--controllers: unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    if not names:
        raise CliError("--controllers: give at least one controller")
    return names


def _claim_run(scenario, args, folder: Path) -> None:
    """Check the scenario's parameter values in-process and claim the run's folder, before
    anything runs (bad input: exit 2, nothing created)."""
    from .engine.preflight import check_system
    from .report.output import claim
    check_system(scenario.system())
    claim(folder, record="summary.json", force=args.force,
          identity={"scenario": scenario.name, "controller": scenario.controller, "coupling": args.coupling})


def _run_one(scenario, args, folder: Path) -> tuple[dict, object]:
    from .engine.runner import run_scenario
    from .report.results import Progress, write_run
    _claim_run(scenario, args, folder)
    bar = Progress(f"{scenario.name} {scenario.controller}", enabled=not args.quiet)
    try:
        result = run_scenario(scenario, fmu_dir=Path(args.fmus), coupling=args.coupling,
                              record_every=args.decimate, progress=bar)
    finally:
        bar.close()
    summary = write_run(folder, scenario, result)
    if result.failure is not None:
        print(f"auv-cosim: {scenario.name} with {scenario.controller}: {result.failure} "
              f"(results up to then in {folder})", file=sys.stderr)
    return summary, result


def _run_ssp(args: argparse.Namespace) -> int:
    import tempfile
    from .engine.build import built_hash, source_hash
    from .engine.master import CoSimulation
    from .engine.preflight import configured_slave
    from .inputs.bounds import safe_name
    from .interop.ssp_read import read_ssp_file
    from .report.metrics import format_table, summarize
    from .report.output import claim, staged
    from .report.results import Progress
    if args.controller:
        raise CliError("--controller does not apply to an .ssp file: its components are fixed")
    path = Path(args.scenario)
    folder = Path(args.out) if args.out else Path("results") / safe_name(path.stem)
    with tempfile.TemporaryDirectory(prefix="auv_ssp_") as tmp:
        ssp = read_ssp_file(path, Path(tmp))
        ours = source_hash()
        for comp in ssp.system.components:  # FMUs of this very build: their values checked in-process
            if built_hash(ssp.fmu_dir / f"{comp.fmu}.fmu") == ours:
                configured_slave(comp)
        with signals.deferred(), CoSimulation(ssp.system, ssp.fmu_dir, coupling=args.coupling) as sim:
            # the FMUs load (a broken one is refused) before the folder is claimed
            claim(folder, record="summary.json", force=args.force,
                  identity={"ssp": str(path), "coupling": args.coupling})
            bar = Progress(path.stem, enabled=not args.quiet)
            try:
                result = sim.run(ssp.steps, record_every=args.decimate, progress=bar, start_time=ssp.start_time)
            finally:
                bar.close()
    summary = {"ssp": str(path), "coupling": result.coupling, "steps": result.steps_done, "wall_s": result.wall_s,
               "start_time_s": ssp.start_time, "failure": None if result.failure is None else str(result.failure),
               "interrupted": result.interrupted_by is not None}
    if result.series.rows and "ref.x" in result.series.index:
        summary.update(summarize(result.series))
    with staged(folder, record="summary.json") as stage:
        result.series.write_csv(stage.path("results.csv"))
        result.series.write_units(stage.path("units.json"))
        stage.write_record(summary)
    if args.json:
        print(json.dumps(summary, indent=1))
    elif not args.quiet and "metrics" in summary:
        print(format_table({path.stem: summary}))
    if result.failure is not None:
        print(f"auv-cosim: {path.name}: {result.failure} (results up to then in {folder})", file=sys.stderr)
        return _exit_code(result)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    if str(args.scenario).endswith(".ssp"):
        return _run_ssp(args)
    scenario = load_scenario(args.scenario)
    if args.controller:
        scenario = scenario.with_controller(args.controller)
    folder = Path(args.out) if args.out else Path("results") / f"{scenario.name}-{scenario.controller}"
    summary, result = _run_one(scenario, args, folder)
    if args.json:
        print(json.dumps(summary, indent=1))
    elif not args.quiet:
        from .report.metrics import format_table
        if "metrics" in summary:
            print(format_table({scenario.controller.upper(): summary}))
        print(f"results in {folder}")
    return _exit_code(result)


def _exit_code(result) -> int:
    if result.interrupted_by is not None:
        return signals.exit_code(signals.number(result.interrupted_by))
    return 0 if result.failure is None else EXIT_RUN_FAILED


def cmd_compare(args: argparse.Namespace) -> int:
    from .report.results import write_comparison
    from .inputs.scenario import load_scenario
    base = load_scenario(args.scenario)
    from .report.output import claim
    folder = Path(args.out) if args.out else Path("results") / f"{base.name}-compare"
    names = _controllers(args.controllers)
    claim(folder)
    for name in names:  # every run's parameters and folder before the first run
        _claim_run(base.with_controller(name), args, folder / name)
    summaries, series, failed, code = {}, {}, False, 0
    for name in names:
        scenario = base.with_controller(name)
        summary, result = _run_one(scenario, args, folder / name)
        summaries[name], series[name] = summary, result.series
        failed |= result.failure is not None
        code = max(code, _exit_code(result))
        if result.interrupted_by is not None:
            break
    text = write_comparison(folder, base, series, summaries)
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
    system = scenario.system()
    check_system(system)  # an SSP file with a value its FMU refuses is not written
    fmu_dir = Path(args.fmus)
    build_all(fmu_dir)
    duration = scenario.steps() * system.step_size
    if args.ssp:
        if not args.ssp.endswith(".ssp"):
            raise CliError(f"--ssp {args.ssp!r}: the file name must end in .ssp")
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


def _check_batch(specs, folder: Path, record: str, identity: dict, force: bool) -> None:
    """Every run's parameter values checked in-process and the output folder claimed, before
    the first run (bad input: exit 2, nothing created)."""
    from .engine.preflight import check_system
    from .report.output import claim
    for spec in specs:
        try:
            check_system(spec.scenario.system())
        except MasterError as exc:
            raise CliError(f"run {spec.label}: {exc}") from None
    claim(folder, record=record, identity=identity, force=force)


def _interrupted_batch(what: str, exc, folder: Path) -> int:
    done = sum(o is not None for o in exc.outcomes)
    print(f"auv-cosim: {what} interrupted by {signals.describe(exc.signum)} after {done} of {len(exc.outcomes)} "
          f"runs; the finished runs are in {folder}", file=sys.stderr)
    return signals.exit_code(exc.signum)


def cmd_tune(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    from .studies.sweep import BatchInterrupted, print_progress
    from .studies.tune import PAPER_FACTORS, load_levels, tune, tune_specs, write_tune, write_tune_interrupted
    scenario = load_scenario(args.scenario).with_controller(args.controller)
    if args.levels:
        factors = load_levels(Path(args.levels))
    elif args.controller in PAPER_FACTORS:
        factors = PAPER_FACTORS[args.controller]
    else:
        raise CliError(f"the paper gives no Taguchi levels for {args.controller}; pass --levels FILE")
    folder = Path(args.out) if args.out else Path("results") / f"{scenario.name}-tune-{args.controller}"
    identity = {"scenario": scenario.name, "controller": args.controller}
    _check_batch(tune_specs(scenario, factors, Path(args.fmus)), folder, "tune.json", identity, args.force)
    progress = None if args.quiet else print_progress(f"tune {scenario.name} {args.controller}")
    try:
        result = tune(scenario, factors, Path(args.fmus), progress=progress, quiet=args.quiet, **_workers(args))
    except BatchInterrupted as exc:
        write_tune_interrupted(folder, factors, exc.outcomes, scenario.steps(), signals.name(exc.signum), identity)
        print("auv-cosim: no Taguchi analysis: it needs every run of the array", file=sys.stderr)
        return _interrupted_batch("tune", exc, folder)
    write_tune(result, folder, identity)
    report = result.to_dict()
    if args.json:
        print(json.dumps(report, indent=1))
    elif not args.quiet:
        names = [f.name for f in result.factors]
        print(f"{result.array}, response: total SAE (x + theta + psi)")
        print("run " + " ".join(f"{n:>8s}" for n in names) + "        SAE   S/N dB")
        for row in result.table():
            print(f"{row['run']:3d} " + " ".join(f"{row[n]:8g}" for n in names)
                  + f" {row['SAE']:10.1f} {row['SN_dB']:8.2f}" + ("  (failed)" if row["failure"] else ""))
        print("best levels: " + ", ".join(f"{n} = {result.best_values[n]:g} (level {result.analysis.best_levels[n]})"
                                          for n in names))
        best = report["best_array_run"]
        confirmation = ("interrupted, no result" if result.confirmation_sae is None
                        else f"SAE {result.confirmation_sae:.1f}")
        print(f"confirmation run: {confirmation}; additive prediction {result.predicted_sae:.1f}; "
              f"best array run {best['run']}: SAE {best['sae']:.1f}")
        if report["confirmation_worse_than_best_run"]:
            print(f"the confirmation is worse than array run {best['run']} (interactions): its levels are "
                  + ", ".join(f"{k} {v}" for k, v in best["levels"].items()))
        print(f"results in {folder}")
    if result.interrupted_by is not None:
        print(f"auv-cosim: the confirmation run was interrupted by {signals.describe(result.interrupted_by)}; "
              f"the array's runs and analysis are in {folder}", file=sys.stderr)
        return signals.exit_code(result.interrupted_by)
    return 0


def _sweep_rows(specs, outcomes) -> list[dict]:
    rows = []
    for spec, o in zip(specs, outcomes):
        if o is None:  # not run: the sweep was interrupted
            continue
        s = o.summary or {}
        cm = s.get("window_metrics") or {}
        rows.append({"run": spec.label, "total_sae": s.get("total_sae"), "within_limits": s.get("within_limits"),
                     **{f"window_max_{d}": (cm.get(d) or {}).get("max_abs") for d in ("x", "y", "z", "phi", "theta", "psi")},
                     "wall_s": o.wall_s, "error": o.error or ""})
    return rows


def cmd_sweep(args: argparse.Namespace) -> int:
    from .inputs.scenario import load_scenario
    from .report.output import staged, write_rows_csv
    from .studies.sweep import BatchInterrupted, parse_vary, print_progress, run_batch, sweep_specs
    base = load_scenario(args.scenario)
    specs = sweep_specs(base, parse_vary(args.vary or []), args.seeds, Path(args.fmus))
    folder = Path(args.out) if args.out else Path("results") / f"{base.name}-sweep"
    _check_batch(specs, folder, "sweep.json", {"scenario": base.name}, args.force)
    progress = None if args.quiet else print_progress(f"sweep {base.name}")
    interrupted = None
    try:
        outcomes = run_batch(specs, progress=progress, quiet=args.quiet, **_workers(args))
    except BatchInterrupted as exc:
        outcomes, interrupted = exc.outcomes, exc
    rows = _sweep_rows(specs, outcomes)
    record = {"scenario": base.name, "interrupted": interrupted is not None, "runs_done": len(rows),
              "runs_total": len(specs), "runs": rows}
    with staged(folder, record="sweep.json") as stage:
        if rows:
            write_rows_csv(stage.path("sweep.csv"), rows)
        stage.write_record(record)
    if interrupted is not None:
        return _interrupted_batch("sweep", interrupted, folder)
    failed = [r for r in rows if r["error"]]
    if args.json:
        print(json.dumps({"scenario": base.name, "runs": rows}, indent=1))
    elif not args.quiet:
        for r in rows:
            status = f"FAILED: {r['error']}" if r["error"] else (
                f"total SAE {r['total_sae']:.1f}, within Table 2: {'yes' if r['within_limits'] else 'no'}")
            print(f"{r['run']}: {status}")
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
    from .report.output import claim
    for scenario in configs.values():
        check_system(scenario.system())
    claim(folder, record="envelope.json", identity={"scenario": f"{paper.name} ({paper.controller.upper()})"},
          force=args.force)
    progress = None if args.quiet else print_progress(f"envelope {paper.name} {paper.controller}")
    cells = envelope(configs, Path(args.fmus), speeds=speeds, directions=directions, alpha_deg=args.alpha_deg,
                     progress=progress, **_workers(args))
    doc = write_envelope(cells, folder, scenario=f"{paper.name} ({paper.controller.upper()})")
    if args.json:
        print(json.dumps(doc, indent=1))
    elif not args.quiet:
        for name, scenario in configs.items():
            up_to = doc["within_up_to_m_s"][name]
            print(f"{name} ({scenario.name}): within Table 2 in every direction up to "
                  + ("no tested speed" if up_to is None else f"{up_to:g} m/s"))
        print(f"results in {folder} (cells within {POSITION_LIMIT:g} m and 5 deg are dotted in envelope.png)")
    return 0


def cmd_trim(args: argparse.Namespace) -> int:
    import numpy as np
    from models.current import CurrentParameters
    from models.trajectory import get_trajectory
    from .engine.runner import inprocess_setup
    from .inputs.scenario import load_scenario
    from .report.authority import path_trim
    scenario = load_scenario(args.scenario)
    speed = get_trajectory(scenario.trajectory).speed.U_max
    current = CurrentParameters(**{**scenario.current, "seed": scenario.seed}).mean_velocity
    report = {"scenario": scenario.name, "vehicle": scenario.vehicle, "path_speed": speed,
              **path_trim(inprocess_setup(scenario).plant, np.array([speed, 0.0, 0.0]), current)}
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    deg = 180.0 / math.pi
    phi, theta, psi = (deg * a for a in report["attitude"])
    print(f"{scenario.name}: {scenario.vehicle} holding a straight path at {speed:g} m/s in the scenario's mean "
          f"current, relative velocity (" + ", ".join(f"{v:.3f}" for v in report["relative_velocity"]) + ") m/s")
    print(f"  needs thrust {report['thrust']:.1f} N, stern {deg * report['stern']:.2f} deg, rudder "
          f"{deg * report['rudder']:.2f} deg at roll {phi:.2f}, pitch {theta:.2f}, yaw {psi:.2f} deg")
    verdict = "within the limits" if report["within_limits"] else (
        "beyond the limits: no controller can hold this flight" if report["solved"] else "no steady flight found")
    print(f"  limits: surfaces {deg * report['surface_limit']:.1f} deg, thrust {report['thrust_limit']:g} N; {verdict}")
    if args.pitch_deg:
        from models.trim import steady_trim_at_pitch
        from .report.authority import SEARCH_BOUND
        model = inprocess_setup(scenario).plant
        print("  letting the depth go (the path's horizontal velocity kept), per pitch angle:")
        for theta_deg in _numbers("--pitch-deg", args.pitch_deg):
            trim, w = steady_trim_at_pitch(model, np.array([speed, 0.0, 0.0]), current, theta_deg / deg,
                                           surface_bound=SEARCH_BOUND)
            state = "within the limits" if trim.within_limits else "beyond the limits"
            print(f"    pitch {theta_deg:6.1f} deg: stern {deg * trim.command[1]:7.2f} deg, rudder "
                  f"{deg * trim.command[2]:6.2f} deg, vertical speed {w:+.2f} m/s (down +): {state}")
    return 0


# --------------------------------------------------------------------------- bench

def cmd_bench(args: argparse.Namespace) -> int:
    from .studies.bench import benchmark, format_report
    say = (lambda text: None) if args.quiet or args.json else (lambda text: print(text, file=sys.stderr, flush=True))
    result = benchmark(Path(args.fmus), repeat=args.repeat, sweep_seconds=args.sweep_seconds,
                       long_run=not args.no_long_run, sweep=not args.no_sweep, libcosim=not args.no_libcosim,
                       say=say)
    print(json.dumps(result, indent=1) if args.json else format_report(result))
    return 0


# --------------------------------------------------------------------------- reproduce

def cmd_reproduce(args: argparse.Namespace) -> int:
    from .studies.reproduce import reproduce
    return reproduce(Path(args.out), fmu_dir=Path(args.fmus), quiet=args.quiet)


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv-cosim",
        description="Tracking control of an under-actuated AUV (Santhakumar & Asokan) "
                    "as FMI co-simulation components.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    fmus_default = str(Path("build") / "fmus")

    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
        p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs, built if needed "
                       "(default: build/fmus)")
        p.add_argument("--decimate", type=_positive_int, default=1, metavar="K",
                       help="record every K-th communication step (default: 1)")
        p.add_argument("--json", action="store_true", help="print the summary as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
        p.add_argument("--force", action="store_true", help="overwrite the results of another run in --out")

    p = sub.add_parser("reproduce", help="build the FMUs and run the paper's scenarios: results, tables, plots")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs (default: build/fmus)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("run", help="run one scenario through the FMU co-simulation")
    p.add_argument("scenario", help="a shipped scenario name (fig4, fig10, ...), a TOML file or an .ssp file")
    p.add_argument("--controller", choices=("mbc", "pid", "smc"), help="override the scenario's controller")
    p.add_argument("--out", help="output folder (default: results/<scenario>-<controller>)")
    run_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("export", help="write the scenario's system as SSP 1.0 and/or OSP configuration")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--controller", choices=("mbc", "pid", "smc"), help="override the scenario's controller")
    p.add_argument("--ssp", metavar="FILE.ssp", help="write an SSP archive (SystemStructure.ssd and the FMUs)")
    p.add_argument("--osp", metavar="DIR", help="write OspSystemStructure.xml, the FMUs and their OSP model "
                   "descriptions to DIR")
    p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs, built if needed")
    p.set_defaults(func=cmd_export)

    def batch_options(p: argparse.ArgumentParser) -> None:
        group = p.add_mutually_exclusive_group()
        group.add_argument("--workers", type=_nonnegative_int, default=2,
                           help="worker processes of a local Dask cluster (0: serial, no Dask; default 2)")
        group.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
        p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs, built if needed")
        p.add_argument("--out", help="output folder")
        p.add_argument("--json", action="store_true", help="print the result as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress, no table")
        p.add_argument("--force", action="store_true", help="overwrite the results of another study in --out")

    p = sub.add_parser("tune", help="Taguchi robust tuning of a controller's gains by co-simulation")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--controller", required=True, choices=("mbc", "pid", "smc"))
    p.add_argument("--levels", metavar="FILE", help="TOML with [[factor]] name, parameters, levels "
                   "(default: the paper's, for mbc and pid)")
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
                       "the commands it needs against the actuator limits (an authority bound)")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--pitch-deg", metavar="LIST", help="also the steady flights at these pitch angles that keep "
                   "the horizontal path but let the depth go (comma-separated, deg)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("bench", help="measure the cost of a run, of a sweep and of each part (on demand)")
    p.add_argument("--repeat", type=_positive_int, default=3, help="repetitions of each timing (the minimum "
                   "CPU and wall time are reported)")
    p.add_argument("--sweep-seconds", type=float, default=50.0, help="simulated length of each tuning-array run")
    p.add_argument("--no-long-run", action="store_true", help="skip the 2-hour mission memory check")
    p.add_argument("--no-sweep", action="store_true", help="skip the serial and parallel L25 sweep")
    p.add_argument("--no-libcosim", action="store_true", help="skip the run in OSP libcosim")
    p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs, built if needed")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("compare", help="run several controllers on one scenario: one table, one figure")
    p.add_argument("scenario", help="a shipped scenario name or a TOML file")
    p.add_argument("--controllers", default="mbc,pid,smc", help="comma-separated (default: mbc,pid,smc)")
    p.add_argument("--out", help="output folder (default: results/<scenario>-compare)")
    run_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("build", help="build the six FMUs (skipped while their sources are unchanged)")
    p.add_argument("--out", default=str(Path("build") / "fmus"), help="output folder (default: build/fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--quiet", action="store_true", help="only print the FMU paths")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("validate", help="check an FMU, a folder of FMUs, an OSP folder or an .ssp; exit code 1 "
                       "on any problem, 2 if PATH cannot be read as one of these")
    p.add_argument("path", nargs="?", default=DEFAULT_FMUS, metavar="PATH",
                   help="an .fmu, a folder of FMUs (default: build/fmus), an exported OSP folder or an .ssp")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("host-env", help="the environment a non-Python FMI host needs for the FMUs, as shell lines")
    p.add_argument("--fmus", default=fmus_default, help="folder of the FMUs (default: build/fmus)")
    p.add_argument("--shell", choices=("sh", "csh", "fish"), default="sh", help="syntax of the lines (default: sh)")
    p.set_defaults(func=cmd_host_env)

    p = sub.add_parser("roll", help="roll zero-dynamics analysis (paper section 3.2, Fig. 3)")
    p.add_argument("--vehicle", default="flatfish", help=f"parameter set ({', '.join(vehicle_names())}) "
                   "or a TOML file")
    p.add_argument("--paper-values", action="store_true",
                   help="use the paper's buoyancy B = 14391.27 N (5 kg positive) as in its eq. 27")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE", help="write the eigenvalue locus (PNG or SVG)")
    p.set_defaults(func=cmd_roll)

    p = sub.add_parser("taguchi", help="Taguchi robust design (paper Annexure A.2)")
    tsub = p.add_subparsers(dest="taguchi_command", required=True, metavar="ACTION")
    a = tsub.add_parser("analyze", help="S/N analysis of means of a design CSV")
    a.add_argument("csv", help="CSV: one column of 1-based levels per factor and a response column")
    a.add_argument("--goal", choices=taguchi.GOALS, default="smaller")
    a.add_argument("--target", type=float, help="target value S of nominal-is-best")
    a.add_argument("--response", help="response column (default: the last column)")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--plot", metavar="FILE", help="write the main-effects plot (PNG or SVG)")
    a.set_defaults(func=cmd_taguchi_analyze)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ModelError, TaguchiError, CliError, BuildError, MasterError, SystemError_, ScenarioError,
            ExportError, SweepError, TuneError, OutputError, HostEnvError) as exc:
        print(f"auv-cosim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except WriteError as exc:
        print(f"auv-cosim: error: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except BatchInterrupted as exc:  # a batch without its own partial results (envelope)
        done = sum(o is not None for o in exc.outcomes)
        print(f"auv-cosim: interrupted by {signals.describe(exc.signum)} after {done} of {len(exc.outcomes)} runs; "
              "nothing written", file=sys.stderr)
        return signals.exit_code(exc.signum)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"auv-cosim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def entry() -> None:
    """The console script: run :func:`main`, then end the process at once.

    SIGINT, SIGTERM and SIGHUP stop a run between two steps and its partial results are
    written (:mod:`orchestrator.engine.signals`); anywhere else they end the command with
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
        from .engine.master import cleanup_extracted
        from .report.output import release_all
        release_all()
        cleanup_extracted()
        signals.flush_streams()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
