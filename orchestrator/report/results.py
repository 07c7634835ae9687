"""The results of runs: summaries, progress, and the files a run writes (design §7, §11).

A run writes into its folder ``results.csv`` (every recorded signal at every step, or
every k-th; SI units), ``units.json``, ``summary.json`` and the plots. The CSV is
written also when a component fails: it holds the rows up to the failure.
"""
from __future__ import annotations

import contextlib
import math
import sys
import time
from pathlib import Path

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, ContextManager, Mapping

from ..engine.master import MasterResult
from ..engine.system import GUIDANCE, VEHICLE, SystemDescription, SystemError_
from ..engine.timeseries import TimeSeries
from ..inputs.scenario import Scenario
from .metrics import format_table, summarize
from .quality import ROLL_LIMIT, SATURATION_LIMIT_PERCENT, format_quality_table, verdict_notes
from .output import OutputError, staged
from .plots import PlotError, actuators_figure, errors_figure, path_figure, save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: Signals that the tracking metrics and the figures need.
TRACKING_SIGNALS = ("eta.x", "path.x", "ref.theta", "ref_dot.x", "act.thrust", "cmd.thrust")

#: A measure of a kind of work: ``with timer("figures"): ...`` (e.g. a :class:`auv_cosim.studies.costs.Stopwatch`).
Timer = Callable[[str], ContextManager[None]]


def _timed(timer: Timer | None, kind: str) -> ContextManager[None]:
    return contextlib.nullcontext() if timer is None else timer(kind)


@dataclass(frozen=True)
class RunInfo:
    """What names a run that has no scenario file (an .ssp): its name and controller."""

    name: str
    controller: str
    description: str = ""
    evaluate_from: float | None = None   #: s; start of the evaluation window (None: the cruise part)


def has_tracking_signals(series: TimeSeries) -> bool:
    """Whether the series holds what the metrics and the figures need."""
    return all(name in series for name in TRACKING_SIGNALS)


def actuator_limits(system: SystemDescription) -> dict[str, float] | None:
    """The saturation limits (N, rad) that the system's Vehicle FMU applies: its
    parameter values, or the FMU's start values; None without a vehicle component."""
    from auv_cosim.fmus.support import SET_STARTS
    try:
        given = system.component(VEHICLE).parameters
    except SystemError_:
        return None
    p = {**SET_STARTS["plant"], **given}
    surface = float(p["actuators.surface_max"])
    return {"thrust": float(p["actuators.thrust_max"]), "stern": surface, "rudder": surface}


def follows_path(system: SystemDescription | None) -> bool:
    """Whether the system's Guidance follows the path with a speed law of its own (its
    parameter ``mode`` is ``path``); False without a guidance component."""
    if system is None:
        return False
    try:
        return system.component(GUIDANCE).parameters.get("mode") == "path"
    except SystemError_:
        return False


def window_of(summary: Mapping[str, object]) -> tuple[float, float] | None:
    """The evaluation window (s) of a run summary, None if it has none."""
    window = summary.get("window")
    return (float(window["from_s"]), float(window["to_s"])) if isinstance(window, Mapping) else None


#: The figures of runs, by kind: the file each is written to (without its suffix).
FIGURES = {"errors": "errors", "path": "path3d", "actuators": "actuators"}


def run_figure(kind: str, runs: Mapping[str, TimeSeries], *, title: str,
               limits: Mapping[str, float] | None = None,
               diverged: Mapping[str, bool | None] | None = None,
               window: tuple[float, float] | None = None, path_following: bool = False) -> Figure:
    """One figure of the runs (by label): ``errors`` (:func:`~auv_cosim.report.plots.errors_figure`,
    the evaluation ``window`` shaded), ``path`` (:func:`~auv_cosim.report.plots.path_figure`) or
    ``actuators`` (:func:`~auv_cosim.report.plots.actuators_figure`, the saturation ``limits``);
    ``diverged`` flags runs; ``title`` names the run or the comparison; ``path_following``: the
    runs follow the path with a speed law."""
    if kind == "errors":
        return errors_figure(runs, f"{title}: tracking errors", window=window, diverged=diverged,
                             path_following=path_following)
    if kind == "path":
        return path_figure(runs, f"{title}: path", diverged=diverged, path_following=path_following)
    if kind == "actuators":
        return actuators_figure(runs, f"{title}: actuators, command and actual", limits=limits)
    raise PlotError(f"figure {kind!r}: unknown (known: {', '.join(FIGURES)})")


def write_plots(folder: Path, runs: Mapping[str, TimeSeries], *, title: str, fmt: str = "png",
                limits: Mapping[str, float] | None = None,
                diverged: Mapping[str, bool | None] | None = None,
                window: tuple[float, float] | None = None, path_following: bool = False) -> list[Path]:
    """errors, path3d and actuators figures of the runs in ``fmt`` (png, svg, pdf);
    ``path_following``: the runs follow the path with a speed law."""
    return [save_figure(run_figure(kind, runs, title=title, limits=limits, diverged=diverged, window=window,
                                   path_following=path_following),
                        folder / f"{name}.{fmt}") for kind, name in FIGURES.items()]


def run_plot_options(scenario: Scenario | RunInfo, summary: Mapping[str, object],
                     system: SystemDescription | None = None) -> dict[str, object]:
    """The title, actuator limits, divergence flag and evaluation window that a run's
    figures show (:func:`run_figure`); ``system`` (default: the scenario's) gives the limits."""
    label = scenario.controller.upper()
    if system is None and isinstance(scenario, Scenario):
        system = scenario.system()
    return {"title": f"{scenario.name}, {label}", "limits": actuator_limits(system) if system is not None else None,
            "diverged": {label: summary.get("diverged")}, "window": window_of(summary),
            "path_following": follows_path(system)}


def plotted_runs(runs: Mapping[str, TimeSeries]) -> dict[str, TimeSeries]:
    """The runs that a comparison's figures show, by label (the controller's name in capitals):
    those with more than one row and the tracking signals."""
    return {name.upper(): s for name, s in runs.items() if s.rows > 1 and has_tracking_signals(s)}


def comparison_plot_options(scenario: Scenario, runs: Mapping[str, TimeSeries],
                            summaries: Mapping[str, Mapping[str, object]],
                            system: SystemDescription | None = None) -> dict[str, object]:
    """What a comparison's figures show besides the runs (:func:`run_figure`); ``system``
    (default: the scenario's) gives the actuator limits."""
    system = scenario.system() if system is None else system
    return {"title": scenario.name, "limits": actuator_limits(system),
            "diverged": {name.upper(): summaries.get(name, {}).get("diverged") for name in runs},
            "window": next((window_of(s) for s in summaries.values() if window_of(s)), None),
            "path_following": follows_path(system)}


def summary_of(scenario: Scenario | RunInfo, result: MasterResult, system: SystemDescription | None = None) -> dict:
    """The JSON summary of a run (SI units: m, rad); ``system`` (default: the scenario's)
    gives the actuator limits of the control-quality metrics."""
    series = result.series
    duration = float(series["time"][-1]) if series.rows else 0.0
    summary = {"scenario": scenario.name, "controller": scenario.controller, "coupling": result.coupling,
               "duration_s": duration, "steps": result.steps_done, "wall_s": result.wall_s,
               "realtime_factor": duration / result.wall_s if result.wall_s > 0 else None,
               "failure": None if result.failure is None else {
                   "component": result.failure.component, "time_s": result.failure.time,
                   "message": result.failure.message},
               "interrupted": result.interrupted_by is not None}
    if result.interrupted_by is not None:  # a partial run: where it stopped, and why
        summary.update(stopped_at_s=result.failure.time if result.failure else duration,
                       signal=result.interrupted_by)
    if series.rows and has_tracking_signals(series):
        if system is None and isinstance(scenario, Scenario):
            system = scenario.system()
        limits = actuator_limits(system) if system is not None else None
        summary.update(summarize(series, scenario.evaluate_from, limits, follows_path(system)))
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


def write_run(folder: Path, scenario: Scenario | RunInfo, result: MasterResult, *, plots: bool = True,
              fmt: str = "png", system: SystemDescription | None = None, csv_every: int = 1,
              extra: Mapping[str, object] | None = None, summary: Mapping[str, object] | None = None,
              timer: Timer | None = None) -> dict:
    """Write CSV (every ``csv_every``-th row), units, summary (``summary``, or computed from
    every recorded row; with ``extra`` entries added) and the figures of one run in ``fmt``,
    committed at once, the summary last (:func:`auv_cosim.report.output.staged`);
    returns the summary. ``system`` (default: the scenario's) gives the actuator limits;
    ``timer("figures")``, where given, measures the drawing of the figures."""
    with staged(folder, record="summary.json") as stage:
        result.series.write_csv(stage.path("results.csv"), every=csv_every)
        result.series.write_units(stage.path("units.json"))
        summary = {**(summary_of(scenario, result, system) if summary is None else summary), **(extra or {})}
        if plots and result.series.rows > 1 and has_tracking_signals(result.series):
            with _timed(timer, "figures"):
                write_plots(stage.dir, {scenario.controller.upper(): result.series}, fmt=fmt,
                            **run_plot_options(scenario, summary, system))
        stage.write_record(summary)
    return summary


def comparison_text(scenario: Scenario, summaries: Mapping[str, Mapping[str, object]],
                    statistics: Mapping[str, Mapping[str, object]] | None = None) -> str:
    """comparison.md: the tracking table, why runs are not clean, the failures, and the
    control-quality table of several controllers on one scenario (by controller name)."""
    statistics = statistics or {}
    judged = {name.upper(): s for name, s in summaries.items() if "metrics" in s}
    table = format_table(judged, {name.upper(): st for name, st in statistics.items()})
    failures = [f"- {name.upper()}: {s['failure']['component']} failed at t = {s['failure']['time_s']:.2f} s: "
                f"{s['failure']['message']}" for name, s in summaries.items() if s["failure"]]
    notes = [line for name, s in summaries.items() if "metrics" in s
             for line in verdict_notes(name.upper(), s, statistics.get(name))]
    window = "the cruise part (reference speed >= 1 m/s)" + (
        "" if scenario.evaluate_from is None else f" from t = {scenario.evaluate_from:g} s")
    follows = any(s.get("mode") == "path" for s in judged.values())
    judged_text = ("y, z (the cross- and vertical-track distances from the path) within 2 m and theta, psi within "
                   "5 deg (against the commanded attitude) there; x is the along-track lag behind the speed law's "
                   "point (path following: reported, not judged)" if follows else
                   "x, y, z within 2 m and theta, psi within 5 deg (against the commanded attitude) there")
    sae_text = "SAE_y + SAE_z + SAE_theta + SAE_psi" if follows else "SAE_x + SAE_theta + SAE_psi"
    return (f"# {scenario.name}: {scenario.description}\n\nMaximum |error| over {window}; within Table 2: "
            f"{judged_text}; clean: within "
            f"Table 2, roll within {math.degrees(ROLL_LIMIT):.0f} deg (this project's limit), no command at its "
            f"limit for more than {SATURATION_LIMIT_PERCENT:g} % of the window and no sustained oscillation; total "
            f"SAE = {sae_text} over the whole run (m, rad); settled: the time from which "
            f"{'y, z' if follows else 'x, y, z'}, theta and psi all stay within those limits to the end of the "
            f"window.\n\n"
            + table + "\n" + ("\n" + "\n".join(notes) + "\n" if notes else "")
            + ("\n" + "\n".join(failures) + "\n" if failures else "")
            + "\nControl quality over the window (the command's share at its limit, its travel, the attitude "
              "against the path tangent, the crab angles, the roll):\n\n" + format_quality_table(judged) + "\n")


def write_comparison(folder: Path, scenario: Scenario, runs: dict[str, TimeSeries],
                     summaries: dict[str, dict], *, fmt: str = "png", system: SystemDescription | None = None,
                     statistics: Mapping[str, Mapping[str, object]] | None = None, timer: Timer | None = None,
                     about: Mapping[str, object] | None = None) -> str:
    """The comparison table (comparison.md, :func:`comparison_text`) and figures of several
    controllers on one scenario; ``system`` (default: the scenario's) gives the actuator
    limits; ``statistics``: seed statistics by controller; ``timer("figures")``, where
    given, measures the drawing of the figures; ``about``: what the folder's hidden list of
    files says of it (its inputs, whether it is interrupted)."""
    text = comparison_text(scenario, summaries, statistics)
    with staged(folder, about=about) as stage:
        stage.write_text("comparison.md", text)
        plotted = plotted_runs(runs)
        if plotted:
            with _timed(timer, "figures"):
                write_plots(stage.dir, plotted, fmt=fmt, **comparison_plot_options(scenario, runs, summaries, system))
    return text


__all__ = ["summary_of", "Progress", "OutputError", "write_run", "write_comparison", "format_table",
           "RunInfo", "actuator_limits", "follows_path", "has_tracking_signals", "write_plots", "TRACKING_SIGNALS", "FIGURES",
           "run_figure", "run_plot_options", "plotted_runs", "comparison_plot_options", "window_of"]
