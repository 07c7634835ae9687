"""The Python API: runs, comparisons and studies from a script or a notebook.

In the manner of FMPy's ``simulate_fmu``, one call makes what a command of the command
line makes, and returns it as an object instead of writing it:

```python
import auv_cosim

run = auv_cosim.run("fig4", controller="pid", parameters={"controller.K_P.x": 10.0})
run.total_sae                  # the paper's figure of merit, SAE_x + SAE_theta + SAE_psi
run.series                     # a pandas DataFrame, SI units in run.series.attrs["units"]
run.figure("errors", "errors.png")
```

* [`run`][auv_cosim.api.run] runs a scenario (a shipped one by name, a TOML file, or a
  [`Scenario`][auv_cosim.inputs.scenario.Scenario] changed in code with its ``with_current``,
  ``with_guidance``, ``with_gains`` and ``with_controller``) through the FMU
  co-simulation, [`compare`][auv_cosim.api.compare] runs several controllers on one scenario;
* [`sweep`][auv_cosim.api.sweep], [`tune`][auv_cosim.api.tune] (Taguchi),
  [`envelope`][auv_cosim.api.envelope] and [`trim`][auv_cosim.api.trim] are the studies;
* [`build`][auv_cosim.api.build] and [`validate`][auv_cosim.api.validate] make and check the FMUs.

The units are SI (m, rad, s, N) everywhere, as in the FMUs' variables; only names that
end in ``_deg`` are in degrees, as in a scenario file. Nothing is written unless ``out``
names a folder: then the call writes what the command line writes there (the same files,
the same records). The results are the command line's own: ``auv_cosim.run("fig4")`` gives
bit for bit the series and the summary of ``auv-cosim run fig4``.

Every refusal (an unknown name, a bad value, an option that does not apply, an unusable
folder) raises an [`AuvCosimError`][auv_cosim.models.errors.AuvCosimError] with the command
line's message, before anything runs or is written. A run that a component stops (a failure,
an error status) is no exception: its result holds the rows up to then and says why
([`RunResult.failure`][auv_cosim.api.RunResult.failure]). A signal (Ctrl-C, the kernel's
interrupt) stops a run between two steps and returns what it has
([`RunResult.interrupted_by`][auv_cosim.api.RunResult.interrupted_by]); it stops a sweep with
the runs that finished, and a tuning or an envelope with
[`BatchInterrupted`][auv_cosim.studies.sweep.BatchInterrupted].

The FMUs are built into ``fmus`` (default ``build/fmus`` in the working folder) when they
are missing or older than the sources, as by the command line.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import numbers
import sys
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence, Union

from auv_cosim.models.errors import AuvCosimError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

    from .engine.controller_fmu import ControllerFmu
    from .engine.master import MasterResult
    from .engine.system import SystemDescription
    from .inputs.scenario import Scenario
    from .interop.validate import Finding
    from .report.output import Claim
    from .studies.envelope import Cell
    from .studies.sweep import RunSpec
    from .studies.tune import Factor, TuneResult

#: The FMUs' folder when none is given: ``build/fmus`` in the working folder, as on the command line.
DEFAULT_FMUS = Path("build") / "fmus"
#: The controllers that [`compare`][auv_cosim.api.compare] runs when none are given.
DEFAULT_CONTROLLERS = ("mbc", "pid", "smc")
#: The start of the window over which [`envelope`][auv_cosim.api.envelope] judges both
#: configurations (s): after the start transient in a current.
ENVELOPE_FROM_S = 60.0
#: Worker processes of a local Dask cluster for the batch studies by default (0: in this process).
DEFAULT_WORKERS = 2

#: What reports progress: True for the command line's progress bar on a terminal (stderr),
#: False for none, or a callable ``progress(done, total)``.
ProgressOption = Union[bool, Callable[[int, int], None]]
#: Parameter values set on top of a scenario's: ``{"controller.K_P.x": 10.0}`` (component,
#: FMU parameter, value in the variable's SI unit), or the command line's
#: ``"controller.K_P.x=10"`` items.
ParameterValues = Union[Mapping[str, Any], Sequence[str], None]


class RequestError(AuvCosimError, ValueError):
    """A request that cannot be served as given: an unknown name, a value out of its range,
    options that exclude each other (the command line's usage errors)."""


# --------------------------------------------------------------------------- scenarios

def scenarios() -> list[str]:
    """The names of the scenarios shipped with the package (``fig4``, ``fig11_guided``, ...)."""
    from .inputs.scenario import scenario_names
    return scenario_names()


def load_scenario(scenario: str | Path) -> Scenario:
    """A shipped scenario by name (``"fig4"``) or a scenario file (TOML) by path.

    The result is immutable; its methods give changed copies without a file:
    ``with_controller("pid")``, ``with_current(V_c=0.5, beta=math.radians(90))``,
    ``with_guidance(law="los", lookahead=20.0)``, ``with_gains({"K_P.x": 10.0})``.
    Raises [`ScenarioError`][auv_cosim.inputs.scenario.ScenarioError] for an unknown name or a bad file.
    """
    from .inputs.scenario import load_scenario as load
    return load(scenario)


def scenario_from_dict(document: Mapping[str, Any], origin: str = "<scenario>") -> Scenario:
    """A scenario from a mapping of a scenario file's structure (``{"scenario": {"name":
    "mine", "trajectory": "fig6"}, "current": {"V_c": 0.5}}``), checked as a file is;
    ``origin`` names it in messages."""
    from .inputs.scenario import parse_scenario
    if not isinstance(document, Mapping):
        raise RequestError(f"{origin}: a scenario document must be a mapping of tables, not "
                           f"{type(document).__name__}")
    return parse_scenario(dict(document), origin=origin)


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    from .inputs.bounds import show
    from .inputs.scenario import Scenario
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        if str(scenario).endswith(".ssp"):
            raise RequestError(f"{str(scenario)!r}: an .ssp file runs with the command line (auv-cosim run "
                               "FILE.ssp); the Python API runs scenarios")
        return load_scenario(scenario)
    raise RequestError(f"scenario {show(scenario)}: must be a shipped scenario's name, a scenario file or a "
                       "Scenario")


def _whole_steps(duration: float, step_size: float) -> int:
    """The number of communication steps in ``duration`` (s); refused unless whole."""
    steps = round(duration / step_size)
    if steps < 1 or abs(steps * step_size - duration) > 1e-9:
        raise RequestError(f"--stop-time {duration:g}: must be a whole number of {step_size:g} s steps")
    return steps


def _with_stop_time(scenario: Scenario, stop_time: float | None) -> Scenario:
    """The scenario ending at ``stop_time`` (s) instead of its own duration."""
    if stop_time is None:
        return scenario
    if isinstance(stop_time, bool) or not isinstance(stop_time, numbers.Real) or not (
            math.isfinite(stop_time) and stop_time > 0):
        raise RequestError(f"--stop-time {stop_time!r}: must be a positive number of seconds")
    _whole_steps(float(stop_time), scenario.system().step_size)
    return dataclasses.replace(scenario, duration=float(stop_time))


# --------------------------------------------------------------------------- options

def _count(option: str, value: Any, minimum: int) -> int:
    """An integer option of at least ``minimum`` (the command line's ``--seeds``, ``--decimate``, ...)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise RequestError(f"{option} {value!r}: must be an integer")
    if value < minimum:
        raise RequestError(f"{option} {value}: must be at least {minimum}" if minimum > 0
                           else f"{option} {value}: must not be negative")
    return int(value)


def _choice(option: str, value: Any, choices: Sequence[str]) -> str:
    if value not in choices:
        raise RequestError(f"{option} {value!r}: must be one of {', '.join(choices)}")
    return value


def _fmt(fmt: str) -> str:
    from .report.plots import FORMATS
    return _choice("--format", fmt, FORMATS)


def _folder(out: str | Path | None) -> Path | None:
    return None if out is None else Path(out)


def _start_value_text(value: Any) -> str | None:
    """A parameter value as the command line's text (exact: a float's repr reads back to it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    return value if isinstance(value, str) else None


def _start_values(parameters: ParameterValues) -> tuple[str, ...]:
    """The ``COMPONENT.NAME=VALUE`` items of ``parameters`` (see `ParameterValues`)."""
    from .inputs.bounds import show
    if parameters is None:
        return ()
    if isinstance(parameters, str):
        return (parameters,)
    if isinstance(parameters, Mapping):
        items = []
        for key, value in parameters.items():
            text = _start_value_text(value)
            if not isinstance(key, str) or text is None:
                raise RequestError(f"parameter {show(key)} = {show(value)}: give the component and the FMU "
                                   "parameter by name ('controller.K_P.x') and a number, a bool or a string")
            items.append(f"{key}={text}")
        return tuple(items)
    items = tuple(parameters)
    for item in items:
        if not isinstance(item, str):
            raise RequestError(f"parameter {show(item)}: must be COMPONENT.NAME=VALUE, e.g. controller.K_P.x=10")
    return items


@dataclass(frozen=True)
class _RunOptions:
    """How the runs of [`run`][auv_cosim.api.run] and [`compare`][auv_cosim.api.compare] are
    made and written."""

    fmus: Path = DEFAULT_FMUS
    coupling: str = "gauss-seidel"
    decimate: int = 1
    seeds: int = 1
    start_values: tuple[str, ...] = ()
    force: bool = False
    fmt: str = "png"
    progress: ProgressOption = False

    @classmethod
    def checked(cls, *, fmus: str | Path, coupling: str, decimate: int, seeds: int, parameters: ParameterValues,
                force: bool, fmt: str, progress: ProgressOption) -> "_RunOptions":
        from .engine.master import COUPLINGS
        return cls(fmus=Path(fmus), coupling=_choice("--coupling", coupling, COUPLINGS),
                   decimate=_count("--decimate", decimate, 1), seeds=_count("--seeds", seeds, 1),
                   start_values=_start_values(parameters), force=bool(force), fmt=_fmt(fmt), progress=progress)


class _Claims:
    """The output folders one call claims (`auv_cosim.report.output.claim`), released
    when the call ends: a script or a notebook does not keep them locked."""

    def __init__(self) -> None:
        self.held: list[Claim] = []

    def take(self, folder: Path, **options: Any) -> None:
        from .report.output import claim
        taken = claim(folder, **options)
        if taken not in self.held:
            self.held.append(taken)

    def __enter__(self) -> "_Claims":
        return self

    def __exit__(self, *exc: object) -> None:
        for taken in reversed(self.held):
            taken.release()
        self.held.clear()


# --------------------------------------------------------------------------- results

def _frame(series: Any) -> pd.DataFrame:
    """A recorded `TimeSeries` as a DataFrame: the columns of
    results.csv (``time`` first, then ``instance.variable``), the units in ``attrs["units"]``."""
    import numpy as np
    import pandas as pd
    frame = pd.DataFrame(np.array(series.data), columns=list(series.names))
    frame.attrs["units"] = {s.column: s.unit for s in series.signals}
    return frame


def _rows_frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    import pandas as pd
    return pd.DataFrame(list(rows))


def _save(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        from .report.plots import save_figure
        save_figure(fig, Path(path))
    return fig


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run of a scenario: its summary (summary.json), its record and its figures.

    ``scenario`` is the scenario as it ran (with a controller FMU, named after the FMU);
    ``record`` the master's raw result ([`MasterResult`][auv_cosim.engine.master.MasterResult]);
    ``system`` the co-simulation system that ran (with the parameter values set);
    ``folder`` where it was written (None: nowhere); ``notes`` what the command line
    prints as notes (e.g. that a scenario without anything random ran once for ``seeds``).
    """

    scenario: Scenario
    summary: dict[str, Any]
    record: MasterResult
    system: SystemDescription
    folder: Path | None = None
    notes: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The run's name: its controller (``mbc``), or the controller FMU's file name."""
        return self.scenario.controller

    @cached_property
    def series(self) -> pd.DataFrame:
        """Every recorded signal at every recorded step, SI units: the columns of results.csv
        (``time`` in s, then ``instance.variable``, e.g. ``vehicle.eta.x``), the units by
        column in ``series.attrs["units"]``."""
        return _frame(self.record.series)

    @property
    def units(self) -> dict[str, str]:
        """The SI unit of each column of `series` (units.json)."""
        return {s.column: s.unit for s in self.record.series.signals}

    @property
    def metrics(self) -> dict[str, dict[str, float]] | None:
        """Per DOF (x, y, z, phi, theta, psi) over the whole run: SAE, RMS, max |error|, final
        error (m, rad); None for a run without the tracking signals."""
        return self.summary.get("metrics")

    @property
    def window_metrics(self) -> dict[str, Any] | None:
        """The same over the evaluation window (the cruise part, or from the scenario's ``from_s``)."""
        return self.summary.get("window_metrics")

    @property
    def total_sae(self) -> float | None:
        """SAE_x + SAE_theta + SAE_psi over the whole run (m + rad): the paper's figure of merit."""
        return self.summary.get("total_sae")

    @property
    def within_limits(self) -> bool | None:
        """Whether x, y, z stay within 2 m and theta, psi within 5 deg over the window (Table 2)."""
        return self.summary.get("within_limits")

    @property
    def clean(self) -> bool | None:
        """Within Table 2, roll within the project's limit, no command at its limit for long and
        no sustained oscillation (``summary["clean_reasons"]`` says why not)."""
        return self.summary.get("clean")

    @property
    def failure(self) -> dict[str, Any] | None:
        """Why the run stopped early (``component``, ``time_s``, ``message``), or None."""
        return self.summary.get("failure")

    @property
    def interrupted_by(self) -> str | None:
        """The signal that stopped the run between two steps (``SIGINT`` ...), or None."""
        return self.record.interrupted_by

    @property
    def seed_statistics(self) -> dict[str, Any] | None:
        """The statistics over the seeds of a run with ``seeds`` > 1 (median, worst, counts
        within Table 2 and clean), or None."""
        return self.summary.get("seed_statistics")

    def table(self) -> str:
        """The tracking table and the verdict notes that ``auv-cosim run`` prints ("" for a
        run without the tracking signals)."""
        from .report.metrics import format_table
        from .report.quality import verdict_notes
        if "metrics" not in self.summary:
            return ""
        label, stats = self.name.upper(), self.seed_statistics
        return (format_table({label: self.summary}, {label: stats} if stats else None) + "\n"
                + "\n".join(verdict_notes(label, self.summary, stats)))

    def figure(self, kind: str = "errors", path: str | Path | None = None) -> Figure:
        """One of the run's figures, as ``auv-cosim run`` writes it: ``errors`` (tracking error
        per DOF, the Table 2 bands, the evaluation window shaded), ``path`` (3-D, plan and
        elevation against the desired path) or ``actuators`` (command and actual, the limits).
        Written to ``path`` if given (.png, .svg or .pdf); the matplotlib figure is returned."""
        from .report.results import run_figure, run_plot_options
        if not _has_figures(self.record.series):
            raise RequestError(f"{self.scenario.name} {self.name}: the run has no figures (it recorded "
                               f"{self.record.series.rows} row(s) or not the tracking signals)")
        fig = run_figure(kind, {self.name.upper(): self.record.series},
                         **run_plot_options(self.scenario, self.summary, self.system))
        return _save(fig, path)

    def save(self, out: str | Path, *, fmt: str = "png", force: bool = False) -> Path:
        """Write the run's folder as ``auv-cosim run --out OUT`` does (results.csv, units.json,
        summary.json, the figures in ``fmt``); ``force`` overwrites another run's results."""
        from .report.results import write_run
        folder = Path(out)
        with _Claims() as claims:
            _claim_run(self.scenario, folder, claims, force, self.record.coupling, self.system)
            write_run(folder, self.scenario, self.record, fmt=_fmt(fmt), system=self.system, summary=self.summary)
        return folder


def _has_figures(series: Any) -> bool:
    from .report.results import has_tracking_signals
    return series.rows > 1 and has_tracking_signals(series)


@dataclass(frozen=True, eq=False)
class Comparison:
    """Several controllers on one scenario: each run, the comparison's table, its figures.

    ``runs`` are by name (the controller, or the controller FMU's file name), in the order
    they ran; a signal that stopped one leaves out the ones after it.
    """

    scenario: Scenario
    runs: dict[str, RunResult]
    folder: Path | None = None

    @property
    def summaries(self) -> dict[str, dict[str, Any]]:
        """Each run's summary, by name."""
        return {name: r.summary for name, r in self.runs.items()}

    @property
    def statistics(self) -> dict[str, dict[str, Any]]:
        """The seed statistics of the runs that have them, by name."""
        return {name: r.seed_statistics for name, r in self.runs.items() if r.seed_statistics}

    @property
    def _system(self) -> SystemDescription | None:
        """The system whose actuator limits the figures show: the last run's (as the command line)."""
        return next(reversed(self.runs.values())).system if self.runs else None

    def table(self) -> str:
        """comparison.md: the tracking table, the verdicts, the failures and the control quality."""
        from .report.results import comparison_text
        return comparison_text(self.scenario, self.summaries, self.statistics)

    @property
    def metrics(self) -> pd.DataFrame:
        """One row per run: total SAE (m + rad), the maxima of |error| over the window (m, rad),
        within Table 2, clean, diverged, settled time (s)."""
        from .report.metrics import DOFS, settled_by
        rows = []
        for name, r in self.runs.items():
            window = r.window_metrics or {}
            rows.append({"run": name, "total_sae": r.total_sae,
                         **{f"window_max_{d}": (window.get(d) or {}).get("max_abs") for d in DOFS},
                         "within_limits": r.within_limits, "clean": r.clean, "diverged": r.summary.get("diverged"),
                         "settled_s": settled_by(r.summary) if "metrics" in r.summary else None})
        return _rows_frame(rows).set_index("run") if rows else _rows_frame(rows)

    def figure(self, kind: str = "errors", path: str | Path | None = None) -> Figure:
        """One figure of all the runs, as ``auv-cosim compare`` writes it (the kinds of
        [`RunResult.figure`][auv_cosim.api.RunResult.figure])."""
        from .report.results import comparison_plot_options, plotted_runs, run_figure
        series = {name: r.record.series for name, r in self.runs.items()}
        plotted = plotted_runs(series)
        if not plotted:
            raise RequestError(f"{self.scenario.name}: no run of the comparison has figures")
        fig = run_figure(kind, plotted, **comparison_plot_options(self.scenario, series, self.summaries, self._system))
        return _save(fig, path)


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep: a row per run and the statistics per combination of the varied values.

    ``report`` is the record (sweep.json without its list of files); ``interrupted_by``
    the number of the signal that stopped the sweep (the rows are the runs that finished).
    """

    report: dict[str, Any]
    folder: Path | None = None
    interrupted_by: int | None = None

    @property
    def factors(self) -> list[str]:
        """The varied keys (``current.V_c``, ``controller``, ...)."""
        return list(self.report["factors"])

    @property
    def runs(self) -> pd.DataFrame:
        """A row per run (sweep.csv): the varied values, the seed, total SAE, the maxima of
        |error| over the window (m, rad), within Table 2, diverged, wall time (s), the error."""
        return _rows_frame(self.report["runs"])

    @property
    def statistics(self) -> pd.DataFrame:
        """A row per combination (sweep_stats.csv): the counts and the mean, std, min and max
        of each metric over its runs."""
        return _rows_frame(self.report["statistics"])

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The rows of the runs that failed (with their ``error``)."""
        return [r for r in self.report["runs"] if r["error"]]

    def figure(self, path: str | Path | None = None) -> Figure:
        """The total SAE per combination (mean +/- std, min to max), as ``auv-cosim sweep`` draws it."""
        from .report.plots import sweep_figure
        from .studies.sweep import has_figure, sweep_title
        if not has_figure(self.report):
            raise RequestError(f"sweep of {self.report['scenario']}: no run gave a total SAE to draw")
        return _save(sweep_figure(self.report["statistics"], self.factors, title=sweep_title(self.report)), path)


@dataclass(frozen=True)
class Levels:
    """The factors of a tuning ([`Factor`][auv_cosim.studies.tune.Factor]: the gains each sets
    and its levels) and where they come from (the tune record's ``levels_from``)."""

    factors: tuple[Factor, ...]
    source: str


@dataclass(frozen=True, eq=False)
class Tuning:
    """A Taguchi tuning: ``result`` ([`TuneResult`][auv_cosim.studies.tune.TuneResult]: the array,
    its runs, the analysis of means, the best levels, the confirmation run)."""

    result: TuneResult
    folder: Path | None = None

    @cached_property
    def report(self) -> dict[str, Any]:
        """The record (tune.json without its identity and list of files)."""
        return self.result.to_dict()

    @property
    def best_parameters(self) -> dict[str, float]:
        """The controller parameters of the best levels: what ``Scenario.with_gains`` or a
        scenario file's ``[controller_parameters]`` takes."""
        return self.result.best_parameters

    @property
    def warnings(self) -> list[str]:
        """What makes the choice doubtful (a best level at the edge of its range, diverged
        runs, a prediction far from the confirmation)."""
        return self.result.warnings

    @property
    def runs(self) -> pd.DataFrame:
        """A row per array run (tune_runs.csv): levels, gains, responses, S/N (dB), failures."""
        return _rows_frame(self.result.table())

    def text(self) -> str:
        """What ``auv-cosim tune`` prints: the levels chosen, the confirmation, the table of runs."""
        from .report.text import tune_text
        return tune_text(self.result, self.report)

    def figure(self, path: str | Path | None = None) -> Figure:
        """The main effects: mean S/N (dB) per level of each factor, as ``auv-cosim tune`` draws it."""
        from .studies.taguchi import main_effects_figure
        from .studies.tune import main_effects_options
        return _save(main_effects_figure(self.result.analysis, **main_effects_options(self.result)), path)


@dataclass(frozen=True, eq=False)
class EnvelopeResult:
    """A robustness envelope: a cell per configuration, current speed and direction;
    ``scenario`` names it, ``configs`` gives each configuration's scenario name
    (``{"paper": "fig4", "recommended": "fig4_guided"}``)."""

    cells: tuple[Cell, ...]
    scenario: str
    configs: dict[str, str]
    folder: Path | None = None

    @cached_property
    def report(self) -> dict[str, Any]:
        """The record (envelope.json without its list of files)."""
        from .studies.envelope import envelope_doc
        return envelope_doc(self.cells, self.scenario)

    @property
    def within_up_to(self) -> dict[str, float | None]:
        """Per configuration, the largest grid speed (m/s) up to which every direction stays
        within Table 2 (None: not even the smallest)."""
        return dict(self.report["within_up_to_m_s"])

    @property
    def frame(self) -> pd.DataFrame:
        """A row per cell: configuration, speed (m/s), direction and angle of attack (deg), the
        largest cross-track (m) and pitch/yaw (rad) errors, within Table 2, diverged, error."""
        return _rows_frame([dataclasses.asdict(c) for c in self.cells])

    def figure(self, path: str | Path | None = None) -> Figure:
        """The polar maps of ``auv-cosim envelope``."""
        from .studies.envelope import envelope_figure, envelope_title
        return _save(envelope_figure(self.cells, envelope_title(self.scenario)), path)


# --------------------------------------------------------------------------- run, compare

def _controllers(controllers: str | Sequence[str], *, others: bool = False) -> list[str]:
    """The controllers of ``--controllers`` (none allowed where ``others``: controller FMUs)."""
    from auv_cosim.models.control import CONTROLLERS
    given = controllers.split(",") if isinstance(controllers, str) else list(controllers)
    names = [str(c).strip() for c in given if str(c).strip()]
    for name in names:
        if name not in CONTROLLERS:
            raise RequestError(f"--controllers: unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    if not names and not others:
        raise RequestError("--controllers: give at least one controller")
    return names


def _controller_fmus(scenario: Scenario, given: Sequence[str | Path | ControllerFmu], fmus: Path
                     ) -> list[ControllerFmu]:
    """The checked controller FMUs (``--controller-fmu``) of a run or a comparison (the FMUs
    are built first: the check reads the other components' outputs); checked ones pass."""
    from .engine.build import build_all
    from .engine.controller_fmu import ControllerFmu, check_controller_fmu
    if not given:
        return []
    if any(not isinstance(item, ControllerFmu) for item in given):
        build_all(fmus)
    return [item if isinstance(item, ControllerFmu) else check_controller_fmu(item, scenario.system(), fmus)
            for item in given]


def _prepare(scenario: Scenario | str | Path, controller: str | None,
             controller_fmu: str | Path | ControllerFmu | None, stop_time: float | None,
             fmus: Path) -> tuple[Scenario, ControllerFmu | None]:
    """The scenario of a run (its stop time and controller set) and its checked controller FMU."""
    base = _with_stop_time(_scenario(scenario), stop_time)
    if controller and controller_fmu:
        raise RequestError("give --controller or --controller-fmu, not both")
    if controller:
        base = base.with_controller(controller)
    custom = _controller_fmus(base, [controller_fmu] if controller_fmu else [], fmus)
    return base, (custom[0] if custom else None)


def _claim_run(scenario: Scenario, folder: Path | None, claims: _Claims, force: bool, coupling: str,
               system: SystemDescription | None = None) -> None:
    """Check the parameter values of the scenario's system (or ``system``) in-process and
    claim the run's folder, before anything runs (bad input: refused, nothing created)."""
    from .engine.preflight import check_system
    check_system(scenario.system() if system is None else system)
    if folder is not None:
        claims.take(folder, record="summary.json", force=force,
                    identity={"scenario": scenario.name, "controller": scenario.controller, "coupling": coupling})


def _seeds(scenario: Scenario, system: SystemDescription, count: int, notes: list[str]) -> list[int] | None:
    """The seeds of a run's statistics (its own first: the current's seed in ``system``), or
    None with a note when ``count`` is 1 or the system has nothing random; refused before the
    run when a seed would be beyond the largest one."""
    from .engine.system import CURRENT
    from .studies.seeds import is_random, seeds_of
    if count < 2:
        return None
    if not is_random(scenario, system):
        notes.append(f"{scenario.name} has nothing random (no disturbances, no varying current): every seed gives "
                     "the same run, so it ran once")
        return None
    own = int(system.component(CURRENT).parameters.get("seed", scenario.seed))
    return seeds_of(dataclasses.replace(scenario, seed=own), count)


def _seed_statistics(scenario: Scenario, system: SystemDescription, result: MasterResult, options: _RunOptions,
                     fmu_dir: Path, seeds: list[int], notes: list[str]) -> tuple[dict | None, str | None]:
    """The run's statistics over ``seeds`` (the run's own first, then the next ones, run here
    one after the other, for their summaries only), and the signal that stopped them (then no
    statistics, with a note)."""
    from .engine.master import run_system
    from .engine.system import CURRENT
    from .report.results import summary_of
    from .studies.seeds import seed_statistics
    label = f"{scenario.name} {scenario.controller}"
    summaries = [summary_of(scenario, result, system)]
    show = options.progress is True and sys.stderr.isatty()
    for k, seed in enumerate(seeds[1:], 2):
        if show:
            print(f"\r{label}: seed {seed} ({k} of {len(seeds)})", end="", file=sys.stderr, flush=True)
        other = run_system(system.with_parameters(CURRENT, {"seed": seed}), fmu_dir, scenario.steps(),
                           coupling=options.coupling)
        if other.interrupted_by is not None:
            notes.append(f"the runs of the other seeds were interrupted by {other.interrupted_by}; no seed statistics")
            return None, other.interrupted_by
        summaries.append(summary_of(scenario, other, system))
    if show:
        print(file=sys.stderr)
    return seed_statistics(seeds, summaries), None


def _execute(scenario: Scenario, options: _RunOptions, folder: Path | None, controller_fmu: ControllerFmu | None,
             claims: _Claims) -> RunResult:
    """Run a scenario (with ``controller_fmu`` in the controller's place) with the options'
    parameter values, and write its folder if one is given."""
    from .engine.build import build_all
    from .engine.controller_fmu import fmu_folder, with_controller_fmu
    from .engine.master import run_system
    from .inputs.overrides import apply_start_values
    from .report.results import Progress, summary_of, write_run
    build_all(options.fmus)
    system, fmu_dir, extra, notes = scenario.system(), options.fmus, {}, []
    with contextlib.ExitStack() as stack:
        if controller_fmu is not None:  # the run is named after the FMU
            system = with_controller_fmu(system, controller_fmu)
            fmu_dir = stack.enter_context(fmu_folder(system, fmu_dir, controller_fmu))
            scenario = dataclasses.replace(scenario, controller=controller_fmu.name)
            extra["controller_fmu"] = str(controller_fmu.path)
        system, start_values = apply_start_values(system, fmu_dir, options.start_values)
        seeds = _seeds(scenario, system, options.seeds, notes)
        _claim_run(scenario, folder, claims, options.force, options.coupling, system)
        bar = Progress(f"{scenario.name} {scenario.controller}", enabled=options.progress is True)
        try:
            result = run_system(system, fmu_dir, scenario.steps(), coupling=options.coupling,
                                record_every=options.decimate,
                                progress=options.progress if callable(options.progress) else bar)
        finally:
            bar.close()
        if result.interrupted_by is None and seeds is not None:
            stats, stopped_by = _seed_statistics(scenario, system, result, options, fmu_dir, seeds, notes)
            if stats is not None:
                extra["seed_statistics"] = stats
            if stopped_by is not None:
                extra["seeds_interrupted_by"] = stopped_by
    if start_values:
        extra["start_values"] = start_values
    if folder is None:
        summary = {**summary_of(scenario, result, system), **extra}
    else:
        summary = write_run(folder, scenario, result, fmt=options.fmt, system=system, extra=extra or None)
    return RunResult(scenario, summary, result, system, folder, tuple(notes))


def run(scenario: Scenario | str | Path, *, controller: str | None = None,
        controller_fmu: str | Path | ControllerFmu | None = None, parameters: ParameterValues = None,
        stop_time: float | None = None, seeds: int = 1, coupling: str = "gauss-seidel", decimate: int = 1,
        fmus: str | Path = DEFAULT_FMUS, out: str | Path | None = None, force: bool = False, fmt: str = "png",
        progress: ProgressOption = False) -> RunResult:
    """Run a scenario through the FMU co-simulation (``auv-cosim run``).

    Args:
        scenario: a shipped scenario's name (``"fig4"``), a scenario file, or a
            [`Scenario`][auv_cosim.inputs.scenario.Scenario].
        controller: ``mbc``, ``pid`` or ``smc`` in place of the scenario's.
        controller_fmu: an FMI 2.0 co-simulation FMU of your own in the controller's place
            (outputs ``cmd.thrust``, ``cmd.stern``, ``cmd.rudder``; inputs by name).
        parameters: FMU parameter values on top of the scenario's,
            ``{"controller.K_P.x": 10.0, "current.seed": 3}`` (SI units, typed as the
            variable in the FMU's model description).
        stop_time: simulate to this time (s, a whole number of 0.01 s steps) instead of the
            scenario's duration.
        seeds: with more than one, judge a scenario with random disturbances over the seeds
            s, s+1, ..., s+seeds-1 (s: its own): the statistics go to ``seed_statistics``.
        coupling: ``gauss-seidel`` (default) or ``jacobi`` (one step more of delay, as OSP
            libcosim).
        decimate: record every k-th communication step (the summary uses what is recorded).
        fmus: the FMUs' folder, built when needed.
        out: write the run's folder there (results.csv, units.json, summary.json, figures).
        force: with ``out``, overwrite the results of another run.
        fmt: the figures' format with ``out``: ``png``, ``svg`` or ``pdf``.
        progress: the progress bar on a terminal, or a callable ``progress(done, total)``.

    Returns:
        The run: summary, metrics, series (a DataFrame), figures on demand.

    Raises:
        AuvCosimError: the command line's refusals, with its messages, before anything runs.
    """
    options = _RunOptions.checked(fmus=fmus, coupling=coupling, decimate=decimate, seeds=seeds,
                                  parameters=parameters, force=force, fmt=fmt, progress=progress)
    base, custom = _prepare(scenario, controller, controller_fmu, stop_time, options.fmus)
    with _Claims() as claims:
        return _execute(base, options, _folder(out), custom, claims)


def compare(scenario: Scenario | str | Path, controllers: str | Sequence[str] = DEFAULT_CONTROLLERS, *,
            controller_fmus: str | Path | Sequence[str | Path | ControllerFmu] = (), parameters: ParameterValues = None,
            stop_time: float | None = None, seeds: int = 1, coupling: str = "gauss-seidel", decimate: int = 1,
            fmus: str | Path = DEFAULT_FMUS, out: str | Path | None = None, force: bool = False, fmt: str = "png",
            progress: ProgressOption = False, each: Callable[[RunResult], None] | None = None) -> Comparison:
    """Run several controllers on one scenario (``auv-cosim compare``).

    ``controllers`` (``("mbc", "pid", "smc")`` by default, or ``"mbc,smc"``; may be empty
    with ``controller_fmus``) and the ``controller_fmus`` (each named by its file) run one
    after the other with the options of [`run`][auv_cosim.api.run]; ``each(run)`` is called as each ends.
    With ``out`` the folder gets comparison.md, the figures of all runs and a folder per run.
    A signal stops the comparison after the run it stopped.
    """
    options = _RunOptions.checked(fmus=fmus, coupling=coupling, decimate=decimate, seeds=seeds,
                                  parameters=parameters, force=force, fmt=fmt, progress=progress)
    base = _with_stop_time(_scenario(scenario), stop_time)
    folder = _folder(out)
    own = [controller_fmus] if isinstance(controller_fmus, (str, Path)) else list(controller_fmus)
    names = _controllers(controllers, others=bool(own))
    custom = _controller_fmus(base, own, options.fmus)
    runs = [(name, base.with_controller(name), None) for name in names] + [(c.name, base, c) for c in custom]
    seen: set[str] = set()
    for name, _, _ in runs:  # each run has its folder, named by its controller (an FMU by its file)
        if name.lower() in seen:
            raise RequestError(f"compare: two runs named {name!r}; give each controller once and each "
                               "--controller-fmu a file name of its own")
        seen.add(name.lower())
    from .engine.controller_fmu import with_controller_fmu
    from .report.results import write_comparison
    with _Claims() as claims:
        if folder is not None:
            claims.take(folder)
        for name, scen, fmu in runs:  # every run's parameters and folder before the first run
            where = None if folder is None else folder / name
            if fmu is None:
                _claim_run(scen, where, claims, options.force, options.coupling)
            else:
                _claim_run(dataclasses.replace(scen, controller=name), where, claims, options.force,
                           options.coupling, with_controller_fmu(scen.system(), fmu))
        done: dict[str, RunResult] = {}
        for name, scen, fmu in runs:
            one = _execute(scen, options, None if folder is None else folder / name, fmu, claims)
            done[name] = one
            if each is not None:
                each(one)
            if one.interrupted_by is not None or one.summary.get("seeds_interrupted_by"):
                break
        comparison = Comparison(base, done, folder)
        if folder is not None:
            write_comparison(folder, base, {n: r.record.series for n, r in done.items()}, comparison.summaries,
                             fmt=options.fmt, system=comparison._system, statistics=comparison.statistics)
    return comparison


# --------------------------------------------------------------------------- batches

def _batch_options(workers: int, scheduler: str | None) -> dict[str, Any]:
    if scheduler is not None and not isinstance(scheduler, str):
        raise RequestError(f"--scheduler {scheduler!r}: must be an address such as tcp://host:8786")
    return {"workers": _count("--workers", workers, 0), "scheduler": scheduler}


def _batch_progress(progress: ProgressOption, label: str) -> Callable[[int, int], None] | None:
    from .studies.sweep import print_progress
    if callable(progress):
        return progress
    return print_progress(label) if progress else None


def _check_specs(specs: Sequence[RunSpec]) -> None:
    """Every run's parameter values checked in-process, before the first run."""
    from .engine.master import MasterError
    from .engine.preflight import check_system
    for spec in specs:
        try:
            check_system(spec.scenario.system())
        except MasterError as exc:
            raise RequestError(f"run {spec.label}: {exc}") from None


def _vary(vary: Mapping[str, Sequence[Any]] | Sequence[str]) -> list[tuple[str, list[Any]]]:
    """The varied keys and values: a mapping ``{"current.V_c": [0.0, 0.5]}`` or the command
    line's ``"current.V_c=0,0.5"`` items."""
    from .studies.sweep import SweepError, parse_vary
    if isinstance(vary, str):
        return parse_vary([vary])
    if not isinstance(vary, Mapping):
        return parse_vary(list(vary))
    out = []
    for key, values in vary.items():
        given = [values] if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) else list(values)
        if not given:
            raise SweepError(f"--vary {key!r}: no values")
        out.append((str(key), [v.item() if hasattr(v, "item") and not isinstance(v, str) else v for v in given]))
    return out


def sweep(scenario: Scenario | str | Path, vary: Mapping[str, Sequence[Any]] | Sequence[str] = (), *,
          seeds: int = 1, workers: int = DEFAULT_WORKERS, scheduler: str | None = None,
          fmus: str | Path = DEFAULT_FMUS, out: str | Path | None = None, force: bool = False, fmt: str = "png",
          progress: ProgressOption = False) -> SweepResult:
    """A full-factorial sweep of a scenario (``auv-cosim sweep``), times ``seeds`` seeds.

    ``vary`` maps a key to its values: ``seed``, ``controller``, ``current.V_c`` (m/s),
    ``current.alpha_deg``, ``current.beta_deg`` (deg), ``current.force_amplitude`` (N),
    ``current.moment_amplitude`` (N m), ``vehicle.<FMU parameter>``,
    ``controller.<FMU parameter>`` (SI units), e.g. ``{"current.V_c": [0.0, 0.5, 1.0]}``.
    The runs go to a local Dask cluster of ``workers`` processes (0: one after the other in
    this process) or to the cluster at ``scheduler``; a failed run is a row with its error.
    A signal stops the sweep; the result then holds the runs that finished.
    """
    from .studies.sweep import BatchInterrupted, run_batch, sweep_report, sweep_specs, write_sweep
    batch = _batch_options(workers, scheduler)
    fmt = _fmt(fmt)
    base = _scenario(scenario)
    varied = _vary(vary)
    seeds = _count("--seeds", seeds, 1)
    specs = sweep_specs(base, varied, seeds, Path(fmus))
    folder = _folder(out)
    with _Claims() as claims:
        _check_specs(specs)
        if folder is not None:
            claims.take(folder, record="sweep.json", identity={"scenario": base.name}, force=force)
        interrupted = None
        try:
            outcomes = run_batch(specs, progress=_batch_progress(progress, f"sweep {base.name}"), quiet=not progress,
                                 **batch)
        except BatchInterrupted as exc:
            outcomes, interrupted = exc.outcomes, exc.signum
        report = sweep_report(base.name, [key for key, _ in varied], seeds, specs, outcomes, interrupted is not None)
        if folder is not None:
            write_sweep(folder, report, fmt)
    return SweepResult(report, folder, interrupted)


def tune_levels(scenario: Scenario | str | Path, controller: str | None = None,
                levels: str | Path | Levels | Sequence[Factor] | None = None) -> Levels:
    """The factors and levels of a tuning of ``controller`` (default: the scenario's) on the
    scenario: ``None`` multipliers (0.5 to 2) of the scenario's own gains, ``"paper"`` the
    paper's levels (Annexure A.2; MBC and PID), a levels file (TOML with ``[[factor]]``
    name, parameters, levels), or the factors themselves."""
    from .studies.tune import AROUND_LEVELS, PAPER_FACTORS, Factor, around_factors, load_levels
    first = _scenario(scenario)
    controller = first.controller if controller is None else controller
    if isinstance(levels, Levels):
        return levels
    if levels == "paper":
        if controller not in PAPER_FACTORS:
            raise RequestError(f"the paper gives no Taguchi levels for {controller}; pass --levels FILE")
        return Levels(PAPER_FACTORS[controller], "the paper's levels (Annexure A.2)")
    if isinstance(levels, (str, Path)) and str(levels):
        return Levels(load_levels(Path(levels)), f"the levels file {levels}")
    if levels is not None and not isinstance(levels, (str, Path)):
        factors = tuple(levels)
        if not factors or not all(isinstance(f, Factor) for f in factors):
            raise RequestError("levels: give None, 'paper', a levels file or a sequence of Factor")
        return Levels(factors, "factors given in code")
    factors = around_factors(first.with_controller(controller))
    steps = ", ".join(f"{v:.3g}" for v in AROUND_LEVELS[len(factors[0].levels)])
    return Levels(factors, f"multipliers ({steps}) of the gains of {first.name}")


def tune(scenarios: Scenario | str | Path | Sequence[Scenario | str | Path], controller: str, *,
         levels: str | Path | Levels | Sequence[Factor] | None = None, objective: str = "sae",
         workers: int = DEFAULT_WORKERS, scheduler: str | None = None, fmus: str | Path = DEFAULT_FMUS,
         out: str | Path | None = None, force: bool = False, fmt: str = "png",
         progress: ProgressOption = False) -> Tuning:
    """Taguchi robust tuning of a controller's gains by co-simulation (``auv-cosim tune``).

    Every row of the orthogonal array of the factors ([`tune_levels`][auv_cosim.api.tune_levels]) runs on each
    scenario (the noise conditions); the analysis of means picks the best level of each
    factor and a confirmation run checks it. ``objective``: ``sae`` (the paper's total SAE)
    or ``sae+effort`` (plus the actuators' command travel and time at the limit). A signal
    during the array raises [`BatchInterrupted`][auv_cosim.studies.sweep.BatchInterrupted] (with ``out``
    the finished runs are written first); one during the confirmation leaves it out.
    """
    from .studies.sweep import BatchInterrupted
    from .studies.tune import OBJECTIVES, tune as run_tune, tune_specs, write_tune, write_tune_interrupted
    batch = _batch_options(workers, scheduler)
    fmt = _fmt(fmt)
    objective = _choice("--objective", objective, tuple(OBJECTIVES))
    given = [scenarios] if isinstance(scenarios, (str, Path)) or not isinstance(scenarios, Sequence) \
        else list(scenarios)
    chosen = [_scenario(s).with_controller(controller) for s in given]
    if not chosen:
        raise RequestError("tune: give at least one scenario")
    plan = tune_levels(chosen[0], controller, levels)
    names = "+".join(s.name for s in chosen)
    identity = {"scenario": names, "controller": controller}
    folder = _folder(out)
    with _Claims() as claims:
        _check_specs(tune_specs(chosen, plan.factors, Path(fmus)))
        if folder is not None:
            claims.take(folder, record="tune.json", identity=identity, force=force)
        try:
            result = run_tune(chosen, plan.factors, Path(fmus), progress=_batch_progress(progress, f"tune {names} "
                              f"{controller}"), quiet=not progress, objective=objective, levels_from=plan.source,
                              **batch)
        except BatchInterrupted as exc:
            if folder is not None:
                from .engine import signals
                write_tune_interrupted(folder, plan.factors, exc.outcomes, chosen, signals.name(exc.signum),
                                       objective, identity)
            raise
        if folder is not None:
            write_tune(result, folder, identity, fmt=fmt)
    return Tuning(result, folder)


def _numbers(option: str, values: str | Sequence[float]) -> list[float]:
    """Finite numbers, given as a sequence or as the command line's comma-separated text."""
    try:
        numbers_ = [float(v) for v in (values.split(",") if isinstance(values, str) else values)
                    if not isinstance(v, str) or v.strip()]
    except (TypeError, ValueError):
        raise RequestError(f"{option} {values!r}: must be comma-separated numbers") from None
    if not numbers_ or not all(math.isfinite(v) for v in numbers_):
        raise RequestError(f"{option} {values!r}: must be comma-separated finite numbers")
    return numbers_


def envelope(scenario: Scenario | str | Path, *, recommended: Scenario | str | Path | None = None,
             controller: str | None = None, speeds: str | Sequence[float] | None = None,
             directions_deg: str | Sequence[float] | None = None, alpha_deg: float = 0.0,
             from_s: float = ENVELOPE_FROM_S, workers: int = DEFAULT_WORKERS, scheduler: str | None = None,
             fmus: str | Path = DEFAULT_FMUS, out: str | Path | None = None, force: bool = False, fmt: str = "png",
             progress: ProgressOption = False) -> EnvelopeResult:
    """The robustness envelope (``auv-cosim envelope``): the scenario (the paper's
    configuration) and ``recommended`` (default: ``<scenario>_guided``) over a grid of current
    ``speeds`` (m/s; default 0 to 1 by 0.25) and ``directions_deg`` (beta, deg; 0 along the
    path, 90 across it from port; default every 30 deg), with the angle of attack
    ``alpha_deg``, both judged from ``from_s`` (s) on; ``controller`` replaces both
    scenarios' controller. Speeds and directions may be the command line's comma-separated
    text."""
    from .engine.preflight import check_system
    from .studies.envelope import DEFAULT_DIRECTIONS, DEFAULT_SPEEDS, envelope as run_envelope, write_envelope
    batch = _batch_options(workers, scheduler)
    fmt = _fmt(fmt)
    paper = _scenario(scenario)
    better = _scenario(recommended or f"{paper.name}_guided")
    if controller:
        paper, better = paper.with_controller(controller), better.with_controller(controller)
    if isinstance(from_s, bool) or not isinstance(from_s, numbers.Real) or from_s < 0.0 or not math.isfinite(from_s):
        raise RequestError(f"--from-s {from_s!r}: must be a non-negative number of seconds")
    configs = {"paper": dataclasses.replace(paper, evaluate_from=float(from_s)),
               "recommended": dataclasses.replace(better, evaluate_from=float(from_s))}
    speeds = _numbers("--speeds", DEFAULT_SPEEDS if speeds is None else speeds)
    directions_deg = _numbers("--directions", DEFAULT_DIRECTIONS if directions_deg is None else directions_deg)
    name = f"{paper.name} ({paper.controller.upper()})"
    folder = _folder(out)
    with _Claims() as claims:
        for config in configs.values():
            check_system(config.system())
        if folder is not None:
            claims.take(folder, record="envelope.json", identity={"scenario": name}, force=force)
        cells = run_envelope(configs, Path(fmus), speeds=speeds, directions=directions_deg,
                             alpha_deg=alpha_deg, progress=_batch_progress(progress, f"envelope {paper.name} "
                                                                                     f"{paper.controller}"), **batch)
        if folder is not None:
            write_envelope(cells, folder, scenario=name, fmt=fmt)
    return EnvelopeResult(tuple(cells), name, {k: s.name for k, s in configs.items()}, folder)


def trim(scenario: Scenario | str | Path, *, pitch: Sequence[float] = ()) -> dict[str, Any]:
    """The steady flight that holds the scenario's straight path at the trajectory's cruise
    speed in its mean current (``auv-cosim trim``): the thrust (N), stern and rudder (rad) and
    attitude (rad) it needs, against the vehicle's limits. With ``pitch`` (rad) also, under
    ``"at_pitch"``, the steady flights at those pitch angles that keep the horizontal path but
    let the depth go (vertical speed in m/s, down positive)."""
    from .report.authority import pitch_trims, scenario_trim
    chosen = _scenario(scenario)
    report = scenario_trim(chosen)
    if len(pitch):
        report["at_pitch"] = pitch_trims(chosen, [float(p) for p in pitch], report)
    return report


# --------------------------------------------------------------------------- FMUs

def build(out: str | Path = DEFAULT_FMUS, *, force: bool = False, compiled: bool = True,
          log: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Build the seven FMUs into ``out`` (``auv-cosim build``); those whose sources are
    unchanged are kept. ``compiled=False`` leaves the kernels as Python source; ``log``
    gets a line per FMU. Returns the FMU files by name."""
    from .engine.build import build_all
    return build_all(Path(out), force=force, log=log, compiled=compiled)


def validate(path: str | Path = DEFAULT_FMUS) -> list[Finding]:
    """Check an FMU, a folder of FMUs, an exported OSP folder or an .ssp (``auv-cosim
    validate``): one finding per artefact (``ok``, ``problems``, ``line()``). Raises
    [`ValidationError`][auv_cosim.interop.validate.ValidationError] if ``path`` is none of these."""
    from .interop.validate import validate_path
    if not Path(path).exists() and str(path) == str(DEFAULT_FMUS):
        raise RequestError(f"{str(path)!r} not found (build the FMUs with: auv-cosim build)")
    return validate_path(Path(path))


__all__ = ["AuvCosimError", "RequestError", "DEFAULT_FMUS", "scenarios", "load_scenario", "scenario_from_dict",
           "run", "compare", "sweep", "tune", "tune_levels", "envelope", "trim", "build", "validate",
           "RunResult", "Comparison", "SweepResult", "Tuning", "Levels", "EnvelopeResult"]
