"""Taguchi robust tuning of a controller by co-simulation (design §8, paper Annexure A.2).

The factors (gains) and their levels span an orthogonal array; every row is run on each
of the given scenarios through the FMUs (in parallel on Dask,
:mod:`auv_cosim.studies.sweep`): the scenarios are the noise conditions of the robust
design. A row's S/N is the mean of its smaller-is-better S/N (eq. 35) on each scenario,
-20 log10 of the geometric mean of its responses, so that every scenario weighs the same
whatever the size of its errors. The response is the objective:

- ``sae`` (the paper's): total SAE, SAE_x + SAE_theta + SAE_psi (m and rad over all
  0.01 s points of the run);
- ``sae+effort``: over the scenario's evaluation window (where it is judged), the SAE of
  x, theta and psi plus, per actuator, the total variation of its command in units of its
  limit (each travel of a command over its full one-sided range counts as an error of
  1 m or 1 rad at one point) and the seconds its command is at the limit: a limit cycle
  between the stops, chatter and saturation cost what they cost the actuators, not only
  what they do to the errors.

On a path-following scenario both take the SAE of y, z, theta and psi instead of x, theta and
psi (the summary's ``total_sae``): the along-track lag is not an error there.

The analysis of means picks the best level per factor, and a confirmation run at those
levels (on every scenario) is compared with Taguchi's additive prediction and with the
best row of the array (the prediction ignores interactions).

Levels: a factor's levels are gain values, or (:func:`around_factors`, the default of the
command line) multipliers of the scenario's own gains, so that a tuning refines the
configuration it starts from.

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

from auv_cosim.models.errors import AuvCosimError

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


class TuneError(AuvCosimError, ValueError):
    """A tuning request is malformed (bad levels file, unknown controller)."""


@dataclass(frozen=True)
class Factor:
    """One tuning factor: its name, the FMU parameters it sets, its levels.

    With ``base`` (one value per parameter) the levels are multipliers: parameter k at a
    level is ``base[k] * level``; without it a level is the value of every parameter."""

    name: str
    parameters: tuple[str, ...]
    levels: tuple[float, ...]
    base: tuple[float, ...] | None = None

    def values(self, level: int) -> dict[str, float]:
        """The parameter values at a 1-based level."""
        v = self.levels[level - 1]
        if self.base is None:
            return {p: v for p in self.parameters}
        return {p: b * v for p, b in zip(self.parameters, self.base)}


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


#: Multipliers of the scenario's gains: five levels in steps of sqrt(2) for the L25 (the
#: MBC's six gains), three in steps of 2 for the L9 (the PID's and the SMC's gain groups).
AROUND_LEVELS = {5: (0.5, 0.7071067811865476, 1.0, 1.4142135623730951, 2.0), 3: (0.5, 1.0, 2.0)}
#: The gain groups tuned around a scenario's gains, per controller: (factor, parameters).
AROUND_GROUPS: Mapping[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "mbc": tuple((f"{k}{axis}", (f"{k[0]}_{k[1]}.{a}",)) for k in ("KP", "KD")
                 for axis, a in zip(("x", "pitch", "yaw"), ACTUATED)),
    "pid": (("kp_att", ("K_P.theta", "K_P.psi")), ("kd_att", ("K_D.theta", "K_D.psi")),
            ("kp_x", ("K_P.x",)), ("kd_x", ("K_D.x",))),
    "smc": (("ks_att", ("K_s.theta", "K_s.psi")), ("lambda", ("lambda",)), ("ks_x", ("K_s.x",)),
            ("k", ("K.x", "K.theta", "K.psi"))),
}


def around_factors(scenario: Scenario) -> tuple[Factor, ...]:
    """Factors whose levels are multipliers (:data:`AROUND_LEVELS`) of the gains of the
    scenario's controller: its values in the scenario, else the FMU's start values (the
    paper's gains)."""
    from ..engine.preflight import configured_slaves
    groups = AROUND_GROUPS.get(scenario.controller)
    if groups is None:
        raise TuneError(f"no gains to tune around for controller {scenario.controller!r}")
    given = configured_slaves(scenario.system())["controller"].parameters()
    levels = AROUND_LEVELS[5 if len(groups) > 4 else 3]
    return tuple(Factor(name, params, levels, tuple(float(given[p]) for p in params)) for name, params in groups)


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


#: The tuning objectives (see the module docstring) and what their response is called.
OBJECTIVES = {"sae": "total SAE (x + theta + psi, whole run)",
              "sae+effort": "SAE (x + theta + psi) + actuator effort (command travel / limit + seconds at the "
                            "limit), over the evaluation window"}


def window_sae_and_effort(summary: Mapping[str, Any]) -> float:
    """The ``sae+effort`` response of a run summary: over the evaluation window, the SAE of
    x, theta and psi (in path following y, z, theta and psi: the summary's ``total_sae_dofs``)
    plus per actuator its command's total variation over its limit and the seconds its command
    is at the limit; inf without a window or without control-quality metrics."""
    window, quality = summary.get("window"), summary.get("control_quality")
    if not window or not quality:
        return math.inf
    duration = float(window["to_s"]) - float(window["from_s"])
    sae = sum(summary["window_metrics"][d]["sae"] for d in summary.get("total_sae_dofs", ACTUATED))
    return sae + sum(a["total_variation"] / a["limit"] + a["command_at_limit_percent"] / 100.0 * duration
                     for a in quality["actuators"].values())


def response(outcome: RunOutcome, steps: int, objective: str = "sae") -> float:
    """The objective of a run (see the module docstring); under ``sae`` a run that stopped
    early gets its last errors held to the end; under ``sae+effort`` a run that stopped
    before the end of its window counts as unusable (inf)."""
    s = outcome.summary
    if not s or "metrics" not in s:
        return math.inf
    if objective == "sae+effort":
        return window_sae_and_effort(s) if outcome.error is None else math.inf
    value = float(s["total_sae"])
    if outcome.error is not None:
        remaining = steps + 1 - (s["steps"] + 1)
        value += remaining * sum(abs(s["metrics"][d]["final"]) for d in s.get("total_sae_dofs", ACTUATED))
    return value


def unusable(outcome: RunOutcome, objective: str = "sae") -> str:
    """Why a run gives no response under ``objective`` (see :func:`response`)."""
    if outcome.error is not None:
        return outcome.error
    s = outcome.summary
    if not s or "metrics" not in s:
        return "no result"
    if objective == "sae+effort" and not s.get("window"):
        return ("no evaluation window (the reference never reaches its cruise speed; the objective sae+effort "
                "is taken over the window)")
    return "no response"


#: Smallest response a row's geometric mean takes (a perfect run, SAE 0, would give log(0)).
_TINY_RESPONSE = 1e-300


def row_response(values: Sequence[float]) -> float:
    """One array row's response over its scenarios: their geometric mean, whose
    smaller-is-better S/N (eq. 35, one value) is the mean of the row's S/N on each scenario;
    one scenario's response is its own."""
    if len(values) == 1:
        return float(values[0])
    return math.exp(sum(math.log(max(v, _TINY_RESPONSE)) for v in values) / len(values))


@dataclass(frozen=True, eq=False)
class TuneResult:
    """A tuning: the orthogonal ``array`` (``L9``, ``L25``), the ``factors`` and the ``design``
    (1-based levels per row), each row's run on every scenario (``outcomes``) and its
    response, the analysis of means (``analysis``: S/N per run and level, the best levels),
    the best levels' gains (``best_values``), Taguchi's additive prediction and the
    confirmation runs at the best levels (None: a signal stopped them)."""

    array: str
    factors: tuple[Factor, ...]
    design: np.ndarray
    outcomes: tuple[tuple[RunOutcome, ...], ...]   #: per array row, its run on each scenario
    responses: tuple[tuple[float, ...], ...]       #: per array row, the objective on each scenario
    analysis: taguchi.TaguchiAnalysis
    best_values: Mapping[str, float]
    predicted_sn: float
    predicted_response: float
    confirmation: tuple[RunOutcome, ...] | None    #: None: a signal stopped the confirmation runs
    confirmation_responses: tuple[float, ...] | None  #: the objective of the confirmation on each scenario
    interrupted_by: int | None = None   #: the signal that stopped the confirmation runs
    scenarios: tuple[str, ...] = ()
    controller: str = ""
    objective: str = "sae"
    levels_from: str = ""               #: where the levels came from (a file, the paper, the scenario's gains)

    @property
    def confirmation_response(self) -> float | None:
        """The confirmation's response over its scenarios (`row_response`)."""
        return None if self.confirmation_responses is None else row_response(self.confirmation_responses)

    @property
    def row_responses(self) -> list[float]:
        """Each row's response over its scenarios (`row_response`)."""
        return [row_response(r) for r in self.responses]

    @property
    def best_run(self) -> int:
        """Index of the array row with the smallest response."""
        return int(np.argmin(self.row_responses))

    @property
    def best_parameters(self) -> dict[str, float]:
        """The parameter values of the best levels: what a scenario file takes."""
        return {p: v for f in self.factors for p, v in f.values(self.analysis.best_levels[f.name]).items()}

    def diverged_runs(self) -> list[int]:
        """1-based numbers of the array rows with a run that failed or diverged."""
        return [k + 1 for k, row in enumerate(self.outcomes)
                if any(o.error is not None or (o.summary or {}).get("diverged") for o in row)]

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
                           f"{'bottom' if level == 1 else 'top'} of its range {f.levels[0]:g} to {f.levels[-1]:g}"
                           + (" (multipliers of the scenario's gains)" if f.base is not None else "")
                           + "; the optimum may lie beyond it")
        bad = self.diverged_runs()
        if bad:
            out.append(f"{len(bad)} of {len(self.outcomes)} array runs diverged or failed (runs "
                       f"{', '.join(map(str, bad))}): they dominate the S/N sums, and the additive prediction "
                       "is not meaningful")
        if self.confirmation_response is None:
            out.append("the confirmation run was interrupted: the additive prediction is not confirmed")
            return out
        low, high = sorted((self.predicted_response, self.confirmation_response))
        if not (low > 0 and high / low <= PREDICTION_TOLERANCE):
            out.append(f"the additive prediction ({self.predicted_response:.4g}) is far from the confirmation run "
                       f"({self.confirmation_response:.4g}): the factors interact and the prediction does not hold")
        return out

    def table(self) -> list[dict[str, Any]]:
        """A row per array run (tune_runs.csv): levels, gains, responses, S/N (dB), failures."""
        return run_table(self.factors, self.design, self.outcomes, self.responses, self.scenarios, self.analysis.sn)

    def to_dict(self) -> dict[str, Any]:
        """The record of the tuning (tune.json without its identity and list of files)."""
        best = self.best_run
        confirmation = None if self.confirmation is None else {
            "response": self.confirmation_response,
            "per_scenario": {name: {"response": r, "failure": o.error,
                                    "within_limits": (o.summary or {}).get("within_limits"),
                                    "clean": (o.summary or {}).get("clean"),
                                    "clean_reasons": (o.summary or {}).get("clean_reasons")}
                             for name, o, r in zip(self.scenarios, self.confirmation, self.confirmation_responses)}}
        return {"array": self.array, "scenarios": list(self.scenarios), "controller": self.controller,
                "objective": self.objective, "response": OBJECTIVES[self.objective],
                "levels_from": self.levels_from,
                "factors": [{"name": f.name, "parameters": list(f.parameters), "levels": list(f.levels),
                             **({"base": list(f.base)} if f.base is not None else {})} for f in self.factors],
                "runs": self.table(), "analysis": self.analysis.to_dict(),
                "best_levels": dict(self.analysis.best_levels), "best_values": dict(self.best_values),
                "best_parameters": self.best_parameters,
                "predicted_sn_dB": self.predicted_sn, "predicted_response": self.predicted_response,
                "confirmation_response": self.confirmation_response, "confirmation": confirmation,
                "confirmation_failure": None if self.confirmation is None
                else next((o.error for o in self.confirmation if o.error), None),
                "interrupted": self.confirmation is None,
                "best_array_run": {"run": best + 1, "response": self.row_responses[best],
                                   "levels": {f.name: int(lv) for f, lv in zip(self.factors, self.design[best])}},
                "confirmation_worse_than_best_run": None if self.confirmation_response is None
                else self.confirmation_response > self.row_responses[best],
                "diverged_runs": self.diverged_runs(), "warnings": self.warnings}


def run_table(factors: Sequence[Factor], design: np.ndarray, outcomes: Sequence[Sequence[RunOutcome] | None],
              responses: Sequence[Sequence[float] | None], scenarios: Sequence[str],
              sn: Sequence[float] | None = None) -> list[dict[str, Any]]:
    """One row per array run that has its outcomes: levels, gain values, the response on
    each scenario and over all of them, S/N, failures."""
    rows = []
    for k, (levels, row_outcomes, values) in enumerate(zip(design, outcomes, responses)):
        if row_outcomes is None:
            continue
        row: dict[str, Any] = {"run": k + 1}
        for f, level in zip(factors, levels):
            row[f"{f.name}_level"] = int(level)
            row[f.name] = f.levels[int(level) - 1]
        for name, value in zip(scenarios, values):
            row[f"response {name}"] = value
        row["response"] = row_response(values)
        row["SN_dB"] = None if sn is None else sn[k]
        row["failure"] = "; ".join(f"{name}: {o.error}" for name, o in zip(scenarios, row_outcomes) if o.error)
        rows.append(row)
    return rows


def _with_levels(scenario: Scenario, factors: Sequence[Factor], levels: Sequence[int]) -> Scenario:
    params = {p: v for f, lv in zip(factors, levels) for p, v in f.values(int(lv)).items()}
    return scenario.with_parameters(controller_parameters=params)


def _scenarios(scenarios: Scenario | Sequence[Scenario]) -> tuple[Scenario, ...]:
    out = (scenarios,) if isinstance(scenarios, Scenario) else tuple(scenarios)
    if not out:
        raise TuneError("no scenario to tune on")
    if len({s.controller for s in out}) != 1:
        raise TuneError("every scenario of a tuning must have the same controller")
    return out


def tune_specs(scenarios: Scenario | Sequence[Scenario], factors: Sequence[Factor], fmu_dir: Path
               ) -> list[RunSpec]:
    """The runs of the orthogonal array of the factors: every row on every scenario (row by row)."""
    if not factors:
        raise TuneError("no factors to tune")
    scenarios = _scenarios(scenarios)
    design = taguchi.design(choose_array(factors), len(factors))
    several = len(scenarios) > 1
    return [RunSpec(f"run {k + 1}" + (f" {s.name}" if several else ""), _with_levels(s, factors, row), str(fmu_dir))
            for k, row in enumerate(design) for s in scenarios]


def tune(scenarios: Scenario | Sequence[Scenario], factors: Sequence[Factor], fmu_dir: Path, *,
         workers: int = 2, scheduler: str | None = None, progress: Callable[[int, int], None] | None = None,
         quiet: bool = False, objective: str = "sae", levels_from: str = "") -> TuneResult:
    """Run the orthogonal array of the factors on every scenario, analyse it, and confirm the
    best levels; the array and the confirmation run on one cluster
    (:class:`~auv_cosim.studies.sweep.BatchPool`).

    A signal during the array raises :class:`BatchInterrupted` (with the finished runs); a
    signal during the confirmation, or between the two, leaves ``confirmation`` None."""
    if objective not in OBJECTIVES:
        raise TuneError(f"objective {objective!r}: must be one of {', '.join(OBJECTIVES)}")
    with BatchPool(workers, scheduler, quiet=quiet) as pool:
        return _tune(_scenarios(scenarios), factors, fmu_dir, pool, progress, objective, levels_from)


def _rows(items: Sequence[Any], n: int) -> list[tuple[Any, ...]]:
    return [tuple(items[k:k + n]) for k in range(0, len(items), n)]


def _tune(scenarios: tuple[Scenario, ...], factors: Sequence[Factor], fmu_dir: Path, pool: BatchPool,
          progress: Callable[[int, int], None] | None, objective: str, levels_from: str) -> TuneResult:
    specs = tune_specs(scenarios, factors, fmu_dir)
    array = choose_array(factors)
    design = taguchi.design(array, len(factors))
    n = len(scenarios)
    steps = [s.steps() for s in scenarios]
    outcomes = pool.run(specs, progress=progress)
    flat = [response(o, steps[k % n], objective) for k, o in enumerate(outcomes)]
    stand_in = []  # per scenario: a run with no usable result counts as very bad
    for j, scen in enumerate(scenarios):
        finite = [r for r in flat[j::n] if math.isfinite(r)]
        if not finite:
            raise TuneError(f"every run of the array failed on {scen.name}: "
                            + "; ".join(f"{o.label}: {unusable(o, objective)}" for o in outcomes[j::n]))
        stand_in.append(10.0 * max(finite))
    responses = _rows([r if math.isfinite(r) else stand_in[k % n] for k, r in enumerate(flat)], n)
    analysis = taguchi.analyze(design, [row_response(r) for r in responses], goal="smaller",
                               factor_names=[f.name for f in factors])
    best_levels = [analysis.best_levels[f.name] for f in factors]
    best_values = {f.name: f.levels[lv - 1] for f, lv in zip(factors, best_levels)}
    predicted = taguchi.predicted_sn(analysis)
    try:
        confirmation = tuple(pool.run([RunSpec(f"confirmation {s.name}", _with_levels(s, factors, best_levels),
                                               str(fmu_dir)) for s in scenarios]))
    except BatchInterrupted as exc:  # the array's analysis stands; no confirmation is reported
        confirmation, stopped_by = None, exc.signum
    else:
        stopped_by = None
    confirmed = None if confirmation is None else tuple(response(o, k, objective)
                                                        for o, k in zip(confirmation, steps))
    return TuneResult(array=array, factors=tuple(factors), design=design, outcomes=tuple(_rows(outcomes, n)),
                      responses=tuple(responses), analysis=analysis, best_values=best_values,
                      predicted_sn=predicted, predicted_response=taguchi.predicted_response_smaller(predicted),
                      confirmation=confirmation, confirmation_responses=confirmed, interrupted_by=stopped_by,
                      scenarios=tuple(s.name for s in scenarios), controller=scenarios[0].controller,
                      objective=objective, levels_from=levels_from)


def write_tune(result: TuneResult, folder: Path, identity: Mapping[str, Any] | None = None,
               fmt: str = "png") -> None:
    """tune_runs.csv, the main-effects plot (``main_effects.<fmt>``: mean S/N over the gain
    values of each factor) and tune.json (the record, last; ``identity`` goes into it),
    committed at once (:func:`auv_cosim.report.output.staged`)."""
    with staged(folder, record="tune.json") as stage:
        write_rows_csv(stage.path("tune_runs.csv"), result.table())
        taguchi.main_effects_plot(result.analysis, stage.path(f"main_effects.{fmt}"), **main_effects_options(result))
        stage.write_record({**(identity or {}), **result.to_dict()})


def main_effects_options(result: TuneResult) -> dict[str, Any]:
    """What the main-effects figure of a tuning shows besides the analysis
    (:func:`auv_cosim.studies.taguchi.main_effects_figure`): the gain values of the levels,
    the parameters they set, and the title."""
    return {"level_values": {f.name: f.levels for f in result.factors},
            "level_label": {f.name: ", ".join(f.parameters) + (" (x their scenario value)" if f.base is not None
                                                               else "") for f in result.factors},
            "title": f"Main effects: {', '.join(result.scenarios)}, {result.controller.upper()} "
                     f"({result.array}, response {result.objective})"}


def write_tune_interrupted(folder: Path, factors: Sequence[Factor], outcomes: Sequence[RunOutcome | None],
                           scenarios: Sequence[Scenario], signal_name: str, objective: str = "sae",
                           identity: Mapping[str, Any] | None = None) -> None:
    """The array runs that finished before a signal stopped the array: no analysis (it needs
    every run), tune.json marked ``"interrupted": true``; a row is listed when its runs on
    every scenario finished."""
    design = taguchi.design(choose_array(factors), len(factors))
    n = len(scenarios)
    rows_out = [None if any(o is None for o in row) else row for row in _rows(list(outcomes), n)]
    responses = [None if row is None else tuple(response(o, s.steps(), objective) for o, s in zip(row, scenarios))
                 for row in rows_out]
    rows = run_table(factors, design, rows_out, responses, [s.name for s in scenarios])
    with staged(folder, record="tune.json") as stage:
        if rows:
            write_rows_csv(stage.path("tune_runs.csv"), rows)
        stage.write_record({**(identity or {}), "array": choose_array(factors), "factors": [f.name for f in factors],
                            "objective": objective, "interrupted": True, "signal": signal_name,
                            "runs_done": len(rows), "runs_total": len(rows_out), "runs": rows})


__all__ = ["Factor", "PAPER_FACTORS", "AROUND_LEVELS", "OBJECTIVES", "TuneError", "TuneResult", "around_factors",
           "choose_array", "load_levels", "response", "row_response",
           "run_table", "tune_specs", "tune", "write_tune", "write_tune_interrupted", "ScenarioError",
           "main_effects_options"]
