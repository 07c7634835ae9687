"""The results of runs: summaries, progress, and the files a run writes (SPEC 7, 11).

A run writes into its folder ``results.csv`` (every recorded signal at every step, or
every k-th; SI units), ``units.json``, ``summary.json`` and the plots. The CSV is
written also when a component fails: it holds the rows up to the failure.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..engine.master import MasterResult
from ..engine.timeseries import TimeSeries
from ..inputs.scenario import Scenario
from .metrics import format_table, summarize
from .plots import plot_commands, plot_errors, plot_path_3d


def summary_of(scenario: Scenario, result: MasterResult) -> dict:
    """The JSON summary of a run (SI units: m, rad)."""
    series = result.series
    duration = float(series["time"][-1]) if series.rows else 0.0
    summary = {"scenario": scenario.name, "controller": scenario.controller, "coupling": result.coupling,
               "duration_s": duration, "steps": result.steps_done, "wall_s": result.wall_s,
               "realtime_factor": duration / result.wall_s if result.wall_s > 0 else None,
               "failure": None if result.failure is None else {
                   "component": result.failure.component, "time_s": result.failure.time,
                   "message": result.failure.message}}
    if series.rows:
        summary.update(summarize(series, scenario.evaluate_from))
    return summary


class Progress:
    """A one-line progress bar on stderr for runs longer than a couple of seconds."""

    def __init__(self, label: str, enabled: bool = True, delay_s: float = 2.0) -> None:
        self.label, self.enabled, self.delay = label, enabled and sys.stderr.isatty(), delay_s
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or time.perf_counter() - self.start < self.delay:
            return
        width = 30
        filled = int(width * done / total)
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * done / total:5.1f} %")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


class OutputError(ValueError):
    """An output folder holds the results of another run."""


def check_output(folder: Path, scenario: Scenario, coupling: str, force: bool) -> None:
    """Refuse to write into a folder that holds the results of another run, unless ``force``.

    "Another run" is a different scenario, controller or coupling, or results whose
    summary is missing or unreadable; rerunning the same run replaces its own results.
    """
    if force or not folder.exists():
        return
    summary_file = folder / "summary.json"
    if not (summary_file.exists() or (folder / "results.csv").exists()):
        return
    try:
        old = json.loads(summary_file.read_text())
        same = (old.get("scenario"), old.get("controller"), old.get("coupling")) == (
            scenario.name, scenario.controller, coupling)
    except (OSError, ValueError):
        same = False
    if not same:
        raise OutputError(f"{folder} holds the results of another run; choose another --out or add --force")


def write_run(folder: Path, scenario: Scenario, result: MasterResult, *, plots: bool = True) -> dict:
    """Write CSV, units, summary and plots of one run; returns the summary."""
    folder.mkdir(parents=True, exist_ok=True)
    result.series.write_csv(folder / "results.csv")
    result.series.write_units(folder / "units.json")
    summary = summary_of(scenario, result)
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if plots and result.series.rows > 1:
        runs = {scenario.controller.upper(): result.series}
        plot_errors(runs, folder / "errors.png", title=f"{scenario.name} ({scenario.controller.upper()})")
        plot_path_3d(runs, folder / "path3d.png", title=f"{scenario.name}: {scenario.description}")
        plot_commands(runs, folder / "actuators.png", title=f"{scenario.name}: actuators")
    return summary


def write_comparison(folder: Path, scenario: Scenario, runs: dict[str, TimeSeries],
                     summaries: dict[str, dict]) -> str:
    """The comparison table (comparison.md) and figures of several controllers on one scenario."""
    folder.mkdir(parents=True, exist_ok=True)
    table = format_table({name.upper(): s for name, s in summaries.items() if "metrics" in s})
    failures = [f"- {name.upper()}: {s['failure']['component']} failed at t = {s['failure']['time_s']:.2f} s: "
                f"{s['failure']['message']}" for name, s in summaries.items() if s["failure"]]
    window = "the cruise part (reference speed >= 1 m/s)" + (
        "" if scenario.evaluate_from is None else f" from t = {scenario.evaluate_from:g} s")
    text = (f"# {scenario.name}: {scenario.description}\n\nMaximum |error| over {window}; within Table 2: "
            f"x, y, z within 2 m and theta, psi within 5 deg there (roll is not actuated); total SAE = "
            f"SAE_x + SAE_theta + SAE_psi over the whole run (m, rad).\n\n"
            + table + "\n" + ("\n" + "\n".join(failures) + "\n" if failures else ""))
    (folder / "comparison.md").write_text(text)
    plotted = {name.upper(): s for name, s in runs.items() if s.rows > 1}
    if plotted:
        plot_errors(plotted, folder / "errors.png", title=f"{scenario.name}: tracking errors")
        plot_path_3d(plotted, folder / "path3d.png", title=f"{scenario.name}: {scenario.description}")
        plot_commands(plotted, folder / "actuators.png", title=f"{scenario.name}: actuators")
    return text


__all__ = ["summary_of", "Progress", "OutputError", "check_output", "write_run", "write_comparison", "format_table"]
