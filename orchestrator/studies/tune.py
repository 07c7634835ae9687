"""Taguchi robust tuning of a controller by co-simulation (design §8, paper Annexure A.2).

The factors (gains) and their levels span an orthogonal array; every row is one run of
the scenario through the FMUs (in parallel on Dask, :mod:`auv_cosim.studies.sweep`), the
response is the paper's total SAE (x + theta + psi, m and rad, over all 0.01 s points),
the analysis of means picks the best level per factor (smaller-is-better S/N), and a
confirmation run at those levels is compared with Taguchi's additive prediction and with
the best run of the array (the prediction ignores interactions).

A run that fails before the end (a component refuses to go on, e.g. pitch beyond 89 deg)
still needs a response: its SAE so far plus its last absolute errors held for the
remaining points. The table of runs says which runs these were.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import taguchi
from ..inputs.bounds import MAX_PARAMETER_MAGNITUDE
from ..inputs.files import InputFileError, read_toml_file
from ..inputs.scenario import Scenario, ScenarioError
from ..report.output import staged, write_rows_csv
from .sweep import BatchInterrupted, BatchPool, RunOutcome, RunSpec


ACTUATED = ("x", "theta", "psi")
#: A confirmation more than this factor away from the additive prediction (either way)
#: means the prediction does not hold (the factors interact) (-).
PREDICTION_TOLERANCE = 2.0


class TuneError(ValueError):
    """A tuning request is malformed (bad levels file, unknown controller)."""


@dataclass(frozen=True)
class Factor:
    """One tuning factor: its name, the FMU parameters it sets, its levels."""

    name: str
    parameters: tuple[str, ...]
    levels: tuple[float, ...]


def _axes(prefix: str) -> tuple[str, ...]:
    return tuple(f"{prefix}.{c}" for c in ACTUATED)


#: The paper's factors and levels (Annexure A.2).
PAPER_FACTORS: Mapping[str, tuple[Factor, ...]] = {
    "mbc": (Factor("KPx", ("K_P.x",), (4.0, 8.0, 12.0, 16.0, 20.0)),
            Factor("KPpitch", ("K_P.theta",), (4.0, 8.0, 12.0, 16.0, 20.0)),
            Factor("KPyaw", ("K_P.psi",), (4.0, 8.0, 12.0, 16.0, 20.0)),
            Factor("KDx", ("K_D.x",), (2.0, 4.0, 6.0, 8.0, 10.0)),
            Factor("KDpitch", ("K_D.theta",), (2.0, 4.0, 6.0, 8.0, 10.0)),
            Factor("KDyaw", ("K_D.psi",), (2.0, 4.0, 6.0, 8.0, 10.0))),
    "pid": (Factor("kp", _axes("K_P"), (150.0, 200.0, 250.0)),
            Factor("kd", _axes("K_D"), (250.0, 500.0, 750.0)),
            Factor("ki", _axes("K_I"), (0.05, 0.1, 0.15))),
}


def load_levels(path: Path) -> tuple[Factor, ...]:
    """Factors from a TOML file: ``[[factor]]`` tables with ``name``, ``parameters`` (FMU
    parameter names) and ``levels`` (numbers, all factors the same count)."""
    try:
        doc = read_toml_file(path, "levels file")  # regular files only, bounded, UTF-8
    except InputFileError as exc:
        raise TuneError(str(exc)) from None
    items = doc.get("factor")
    if not isinstance(items, list) or not items:
        raise TuneError(f"{Path(path).name}: needs [[factor]] tables")
    factors = []
    for k, item in enumerate(items, 1):
        where = f"{Path(path).name}: factor {k}"
        if not isinstance(item, dict) or set(item) != {"name", "parameters", "levels"}:
            raise TuneError(f"{where}: must have exactly name, parameters and levels")
        params, levels = item["parameters"], item["levels"]
        if not isinstance(item["name"], str) or not isinstance(params, list) or not all(
                isinstance(p, str) for p in params) or not params:
            raise TuneError(f"{where}: name must be a string and parameters a list of names")
        if not isinstance(levels, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and abs(v) <= MAX_PARAMETER_MAGNITUDE for v in levels):
            raise TuneError(f"{where} ({item['name']}): levels must be a list of numbers of magnitude at most "
                            f"{MAX_PARAMETER_MAGNITUDE:g}")
        factors.append(Factor(item["name"], tuple(params), tuple(float(v) for v in levels)))
    if len({len(f.levels) for f in factors}) != 1:
        raise TuneError(f"{Path(path).name}: every factor needs the same number of levels")
    return tuple(factors)


def choose_array(factors: Sequence[Factor]) -> str:
    """The orthogonal array for these factors: L9 (3 levels, <= 4 factors) or L25 (5, <= 6)."""
    levels, count = len(factors[0].levels), len(factors)
    for name, (p, _) in taguchi.ARRAYS.items():
        if p == levels and count <= p + 1:
            return name
    raise TuneError(f"no orthogonal array for {count} factors of {levels} levels (L9: 3 levels, up to 4 "
                    "factors; L25: 5 levels, up to 6)")


def response(outcome: RunOutcome, steps: int) -> float:
    """Total SAE of a run; a run that stopped early gets its last errors held to the end."""
    s = outcome.summary
    if not s or "metrics" not in s:
        return math.inf
    value = float(s["total_sae"])
    if outcome.error is not None:
        remaining = steps + 1 - (s["steps"] + 1)
        value += remaining * sum(abs(s["metrics"][d]["final"]) for d in ACTUATED)
    return value


@dataclass(frozen=True, eq=False)
class TuneResult:
    array: str
    factors: tuple[Factor, ...]
    design: np.ndarray
    outcomes: tuple[RunOutcome, ...]
    responses: tuple[float, ...]
    analysis: taguchi.TaguchiAnalysis
    best_values: Mapping[str, float]
    predicted_sn: float
    predicted_sae: float
    confirmation: RunOutcome | None     #: None: a signal stopped the confirmation run
    confirmation_sae: float | None
    interrupted_by: int | None = None   #: the signal that stopped the confirmation run
    scenario: str = ""
    controller: str = ""

    @property
    def best_run(self) -> int:
        """Index of the array run with the smallest response."""
        return int(np.argmin(self.responses))

    def diverged_runs(self) -> list[int]:
        """1-based numbers of the array runs that failed or diverged."""
        return [k + 1 for k, o in enumerate(self.outcomes)
                if o.error is not None or (o.summary or {}).get("diverged")]

    @property
    def warnings(self) -> list[str]:
        """What makes the choice doubtful: a best level at the edge of its range (the
        optimum may lie beyond), diverged runs in the array, an additive prediction far
        from the confirmation run."""
        out = []
        for f in self.factors:
            level = self.analysis.best_levels[f.name]
            if level in (1, len(f.levels)):
                out.append(f"{f.name}: the best level {f.levels[level - 1]:g} is at the "
                           f"{'bottom' if level == 1 else 'top'} of its range {f.levels[0]:g} to {f.levels[-1]:g}; "
                           "the optimum may lie beyond it")
        bad = self.diverged_runs()
        if bad:
            out.append(f"{len(bad)} of {len(self.outcomes)} array runs diverged or failed (runs "
                       f"{', '.join(map(str, bad))}): they dominate the S/N sums, and the additive prediction "
                       "is not meaningful")
        if self.confirmation_sae is None:
            out.append("the confirmation run was interrupted: the additive prediction is not confirmed")
            return out
        low, high = sorted((self.predicted_sae, self.confirmation_sae))
        if not (low > 0 and high / low <= PREDICTION_TOLERANCE):
            out.append(f"the additive prediction (SAE {self.predicted_sae:.4g}) is far from the confirmation run "
                       f"(SAE {self.confirmation_sae:.4g}): the factors interact and the prediction does not hold")
        return out

    def table(self) -> list[dict[str, Any]]:
        return run_table(self.factors, self.design, self.outcomes, self.responses, self.analysis.sn)

    def to_dict(self) -> dict[str, Any]:
        best = self.best_run
        return {"array": self.array, "factors": [f.name for f in self.factors],
                "runs": self.table(), "analysis": self.analysis.to_dict(),
                "best_levels": dict(self.analysis.best_levels), "best_values": dict(self.best_values),
                "predicted_sn_dB": self.predicted_sn, "predicted_sae": self.predicted_sae,
                "confirmation_sae": self.confirmation_sae,
                "confirmation_failure": None if self.confirmation is None else self.confirmation.error,
                "interrupted": self.confirmation is None,
                "best_array_run": {"run": best + 1, "sae": self.responses[best],
                                   "levels": {f.name: int(lv) for f, lv in zip(self.factors, self.design[best])}},
                "confirmation_worse_than_best_run": None if self.confirmation_sae is None
                else self.confirmation_sae > self.responses[best],
                "diverged_runs": self.diverged_runs(), "warnings": self.warnings}


def run_table(factors: Sequence[Factor], design: np.ndarray, outcomes: Sequence[RunOutcome | None],
              responses: Sequence[float | None], sn: Sequence[float] | None = None) -> list[dict[str, Any]]:
    """One row per array run that has an outcome: levels, gain values, SAE, S/N, failure."""
    rows = []
    for k, (levels, outcome, value) in enumerate(zip(design, outcomes, responses)):
        if outcome is None:
            continue
        row: dict[str, Any] = {"run": k + 1}
        for f, level in zip(factors, levels):
            row[f"{f.name}_level"] = int(level)
            row[f.name] = f.levels[int(level) - 1]
        row["SAE"] = value
        row["SN_dB"] = None if sn is None else sn[k]
        row["failure"] = outcome.error or ""
        rows.append(row)
    return rows


def _with_levels(scenario: Scenario, factors: Sequence[Factor], levels: Sequence[int]) -> Scenario:
    params = {p: f.levels[int(lv) - 1] for f, lv in zip(factors, levels) for p in f.parameters}
    return scenario.with_parameters(controller_parameters=params)


def tune_specs(scenario: Scenario, factors: Sequence[Factor], fmu_dir: Path) -> list[RunSpec]:
    """The runs of the orthogonal array of the factors."""
    if not factors:
        raise TuneError("no factors to tune")
    design = taguchi.design(choose_array(factors), len(factors))
    return [RunSpec(f"run {k + 1}", _with_levels(scenario, factors, row), str(fmu_dir))
            for k, row in enumerate(design)]


def tune(scenario: Scenario, factors: Sequence[Factor], fmu_dir: Path, *, workers: int = 2,
         scheduler: str | None = None, progress: Callable[[int, int], None] | None = None,
         quiet: bool = False) -> TuneResult:
    """Run the orthogonal array of the factors, analyse it, and confirm the best levels;
    the array and the confirmation run on one cluster (:class:`~auv_cosim.studies.
    sweep.BatchPool`).

    A signal during the array raises :class:`BatchInterrupted` (with the finished runs); a
    signal during the confirmation, or between the two, leaves ``confirmation`` None."""
    with BatchPool(workers, scheduler, quiet=quiet) as pool:
        return _tune(scenario, factors, fmu_dir, pool, progress)


def _tune(scenario: Scenario, factors: Sequence[Factor], fmu_dir: Path, pool: BatchPool,
          progress: Callable[[int, int], None] | None) -> TuneResult:
    specs = tune_specs(scenario, factors, fmu_dir)
    array = choose_array(factors)
    design = taguchi.design(array, len(factors))
    outcomes = pool.run(specs, progress=progress)
    steps = scenario.steps()
    responses = [response(o, steps) for o in outcomes]
    finite = [r for r in responses if math.isfinite(r)]
    if not finite:
        raise TuneError("every run of the array failed: " + "; ".join(f"{o.label}: {o.error}" for o in outcomes))
    stand_in = 10.0 * max(finite)  # a run with no result at all (an exception) counts as very bad
    responses = [r if math.isfinite(r) else stand_in for r in responses]
    analysis = taguchi.analyze(design, responses, goal="smaller", factor_names=[f.name for f in factors])
    best_levels = [analysis.best_levels[f.name] for f in factors]
    best_values = {f.name: f.levels[lv - 1] for f, lv in zip(factors, best_levels)}
    predicted = taguchi.predicted_sn(analysis)
    try:
        confirmation = pool.run([RunSpec("confirmation", _with_levels(scenario, factors, best_levels),
                                         str(fmu_dir))])[0]
    except BatchInterrupted as exc:  # the array's analysis stands; no confirmation is reported
        confirmation, stopped_by = None, exc.signum
    else:
        stopped_by = None
    return TuneResult(array=array, factors=tuple(factors), design=design, outcomes=tuple(outcomes),
                      responses=tuple(responses), analysis=analysis, best_values=best_values,
                      predicted_sn=predicted, predicted_sae=taguchi.predicted_response_smaller(predicted),
                      confirmation=confirmation,
                      confirmation_sae=None if confirmation is None else response(confirmation, steps),
                      interrupted_by=stopped_by, scenario=scenario.name, controller=scenario.controller)


def write_tune(result: TuneResult, folder: Path, identity: Mapping[str, Any] | None = None,
               fmt: str = "png") -> None:
    """tune_runs.csv, the main-effects plot (``main_effects.<fmt>``: mean S/N over the gain
    values of each factor) and tune.json (the record, last; ``identity`` goes into it),
    committed at once (:func:`auv_cosim.report.output.staged`)."""
    with staged(folder, record="tune.json") as stage:
        write_rows_csv(stage.path("tune_runs.csv"), result.table())
        taguchi.main_effects_plot(result.analysis, stage.path(f"main_effects.{fmt}"),
                                  level_values={f.name: f.levels for f in result.factors},
                                  level_label={f.name: ", ".join(f.parameters) for f in result.factors},
                                  title=f"Main effects: {result.scenario}, {result.controller.upper()} "
                                        f"({result.array}, response total SAE)")
        stage.write_record({**(identity or {}), **result.to_dict()})


def write_tune_interrupted(folder: Path, factors: Sequence[Factor], outcomes: Sequence[RunOutcome | None],
                           steps: int, signal_name: str, identity: Mapping[str, Any] | None = None) -> None:
    """The array runs that finished before a signal stopped the array: no analysis (it needs
    every run), tune.json marked ``"interrupted": true``."""
    design = taguchi.design(choose_array(factors), len(factors))
    responses = [None if o is None else response(o, steps) for o in outcomes]
    rows = run_table(factors, design, outcomes, responses)
    with staged(folder, record="tune.json") as stage:
        if rows:
            write_rows_csv(stage.path("tune_runs.csv"), rows)
        stage.write_record({**(identity or {}), "array": choose_array(factors), "factors": [f.name for f in factors],
                            "interrupted": True, "signal": signal_name, "runs_done": len(rows),
                            "runs_total": len(outcomes), "runs": rows})


__all__ = ["Factor", "PAPER_FACTORS", "TuneError", "TuneResult", "choose_array", "load_levels", "response",
           "run_table", "tune_specs", "tune", "write_tune", "write_tune_interrupted", "ScenarioError"]
