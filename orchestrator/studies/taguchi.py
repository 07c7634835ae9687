"""Taguchi robust design (design §8, paper Annexure A.2): orthogonal arrays, S/N ratios, analysis of means.

Orthogonal arrays
-----------------
``L9(3^4)`` and ``L25(5^6)`` are generated over the prime field GF(p) (never typed in) by the
standard construction of ``L_{p^2}(p^{p+1})``: the runs are all pairs ``(a, b)`` of field
elements (``a`` varying slowest) and the p + 1 columns are ``a``, ``b`` and the p - 1 lines
``a + m b`` (or ``m a + b``) over the non-zero multipliers ``m``. Two conventions are needed to
reproduce the paper's own design matrices exactly (checked in ``tests/test_taguchi.py``):

* ``"taguchi"`` -- level ``e + 1`` for the field element ``e`` and the columns
  ``a, b, b + 1 a, b + 2 a, ..., b + (p-1) a``. This is Taguchi's standard L9 and gives the
  paper's Table 6 (kp, kd, ki, "Error") exactly: ``a, b, a + b, 2a + b``.
* ``"power"`` -- the non-zero elements are numbered by their discrete logarithm to the smallest
  primitive root ``g``: level 1 is 0 and level ``j + 2`` is ``g^j``; the columns are
  ``a, b, a + g^0 b, a + g^1 b, ..., a + g^(p-2) b``. For p = 5 (g = 2, levels 1..5 = elements
  0, 1, 2, 4, 3) this gives the paper's Table 4 exactly: ``a, b, a + b, a + 2b, a + 4b, a + 3b``.

With natural level numbers no column order of ``a + m b`` reproduces Table 4 (its level
labels 4 and 5 are the field elements 4 and 3), and the ``"power"`` rule at p = 3 gives the
fourth column ``a + 2b`` instead of Table 6's ``2a + b`` (the same column with levels 2 and 3
swapped), so ``"L9"`` uses the first and ``"L25"`` the second convention.

S/N ratios
----------
Equations (35)-(37) of the paper, in dB, for the repeated responses ``y_1..y_n`` of one run
(usually n = 1). The paper's printed S/N column equals ``50 - 20 log10(SAE)``, i.e. eq. (35)
plus a constant 50 dB (:data:`PAPER_SN_OFFSET_DB`); level sums therefore differ from the
paper's Tables 5 and 7 by ``runs per level x 50 dB`` and the best levels are the same.
"""
from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from auv_cosim.models.errors import AuvCosimError

from ..inputs.files import InputFileError, read_text_file

__all__ = [
    "ARRAYS",
    "GOALS",
    "PAPER_SN_OFFSET_DB",
    "TaguchiAnalysis",
    "TaguchiError",
    "analyze",
    "analyze_csv",
    "design",
    "gf_orthogonal_array",
    "is_orthogonal",
    "main_effects_figure",
    "main_effects_plot",
    "orthogonal_array",
    "predicted_response_smaller",
    "predicted_sn",
    "read_design_csv",
    "sn_larger",
    "sn_nominal",
    "sn_smaller",
]

#: The paper's printed S/N values equal eq. (35) + 50 dB (Tables 4 and 6: 50 - 20 log10(SAE)).
PAPER_SN_OFFSET_DB = 50.0

#: Array name -> (prime p, construction convention). See the module docstring.
ARRAYS: Mapping[str, tuple[int, str]] = MappingProxyType({"L9": (3, "taguchi"), "L25": (5, "power")})

#: The S/N goals accepted by :func:`analyze`.
GOALS = ("smaller", "larger", "nominal")

_CONVENTIONS = ("taguchi", "power")
_PLOT_SUFFIXES = (".png", ".svg", ".pdf")


class TaguchiError(AuvCosimError, ValueError):
    """A bad design, response, CSV file or argument; the message names the item and value."""


# --------------------------------------------------------------------------- orthogonal arrays


def _is_prime(p: int) -> bool:
    return p >= 2 and all(p % d for d in range(2, math.isqrt(p) + 1))


def _primitive_root(p: int) -> int:
    """The smallest generator of the multiplicative group of GF(p)."""
    if p == 2:
        return 1
    for g in range(2, p):
        if len({pow(g, j, p) for j in range(p - 1)}) == p - 1:
            return g
    raise TaguchiError(f"no primitive root of p = {p}")  # unreachable for a prime


def gf_orthogonal_array(p: int, convention: str = "taguchi") -> np.ndarray:
    """The ``L_{p^2}(p^{p+1})`` array over GF(p): p^2 runs x (p + 1) columns, levels 1..p.

    ``convention`` is ``"taguchi"`` (natural level numbers, columns ``a, b, b + m a`` for
    m = 1..p-1) or ``"power"`` (level 1 = 0, level j + 2 = g^j for the smallest primitive root
    g, columns ``a, b, a + g^k b`` for k = 0..p-2); see the module docstring.
    """
    if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or not _is_prime(int(p)):
        raise TaguchiError(f"p must be a prime number, got {p!r}")
    if convention not in _CONVENTIONS:
        raise TaguchiError(f"unknown array convention {convention!r}; expected one of {_CONVENTIONS}")
    p = int(p)
    if convention == "taguchi":
        order = list(range(p))                 # field element of level 1, 2, ..., p
        multipliers = list(range(1, p))
    else:
        g = _primitive_root(p)
        order = [0] + [pow(g, j, p) for j in range(p - 1)]
        multipliers = [pow(g, k, p) for k in range(p - 1)]
    level_of = np.empty(p, dtype=int)
    level_of[order] = np.arange(1, p + 1)
    runs = []
    for a in order:
        for b in order:
            if convention == "taguchi":
                extra = [(b + m * a) % p for m in multipliers]
            else:
                extra = [(a + m * b) % p for m in multipliers]
            runs.append([a, b, *extra])
    return level_of[np.array(runs, dtype=int)]


def orthogonal_array(name: str) -> np.ndarray:
    """The full orthogonal array ``"L9"`` (9 x 4, levels 1..3) or ``"L25"`` (25 x 6, levels 1..5).

    Column order and level numbering are those of the paper's Table 6 (L9) and Table 4 (L25).
    """
    if name not in ARRAYS:
        raise TaguchiError(f"unknown orthogonal array {name!r}; expected one of {sorted(ARRAYS)}")
    p, convention = ARRAYS[name]
    return gf_orthogonal_array(p, convention)


def design(name: str, n_factors: int) -> np.ndarray:
    """The first ``n_factors`` columns of :func:`orthogonal_array` ``name`` (runs x n_factors)."""
    array = orthogonal_array(name)
    n_cols = array.shape[1]
    if isinstance(n_factors, bool) or not isinstance(n_factors, (int, np.integer)):
        raise TaguchiError(f"n_factors must be an integer, got {n_factors!r}")
    if not 1 <= n_factors <= n_cols:
        raise TaguchiError(f"{name} has {n_cols} columns: cannot hold n_factors = {n_factors}")
    return array[:, :n_factors].copy()


def is_orthogonal(array: Any) -> bool:
    """True if every pair of columns holds every pair of its levels equally often (strength 2).

    The levels of a column are the distinct values in it; a single column must be balanced.
    """
    arr = np.asarray(array)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise TaguchiError(f"an orthogonal array must be a non-empty 2-D array, got shape {arr.shape}")
    n_runs, n_cols = arr.shape
    levels = [np.unique(arr[:, j]) for j in range(n_cols)]
    if n_cols == 1:
        _, counts = np.unique(arr[:, 0], return_counts=True)
        return bool(np.all(counts == counts[0]))
    for i in range(n_cols):
        for j in range(i + 1, n_cols):
            cells = len(levels[i]) * len(levels[j])
            if n_runs % cells:
                return False
            pairs, counts = np.unique(arr[:, [i, j]], axis=0, return_counts=True)
            if len(pairs) != cells or np.any(counts != n_runs // cells):
                return False
    return True


# --------------------------------------------------------------------------- S/N ratios


def _responses(y: Any, run: int | str | None) -> np.ndarray:
    where = _where(run)
    try:
        arr = np.atleast_1d(np.asarray(y, dtype=float))
    except (TypeError, ValueError) as exc:
        raise TaguchiError(f"{where}: responses must be numbers, got {y!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise TaguchiError(f"{where}: expected a non-empty sequence of responses, got {y!r}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise TaguchiError(f"{where}: response {arr[bad][0]} is not a finite number")
    return arr


def _where(run: int | str | None) -> str:
    return f"run {run}" if run is not None else "response"


def sn_smaller(y: Any, run: int | str | None = None) -> float:
    """Smaller-is-better S/N, eq. (35): ``-10 log10(mean(y_i^2))`` in dB.

    ``y`` is one response or the repeated responses of one run; ``run`` only names it in errors.
    All-zero responses are rejected (the log is undefined).
    """
    arr = _responses(y, run)
    msd = float(np.mean(arr ** 2))
    if msd <= 0.0:
        raise TaguchiError(f"{_where(run)}: responses {arr.tolist()} are all 0: "
                           "smaller-is-better S/N (eq. 35) is undefined")
    return -10.0 * math.log10(msd)


def sn_larger(y: Any, run: int | str | None = None) -> float:
    """Larger-is-better S/N, eq. (36): ``-10 log10(mean(1 / y_i^2))`` in dB.

    A zero response is rejected (1/y is undefined).
    """
    arr = _responses(y, run)
    if np.any(arr == 0.0):
        raise TaguchiError(f"{_where(run)}: response 0 makes larger-is-better S/N (eq. 36) undefined")
    return -10.0 * math.log10(float(np.mean(1.0 / arr ** 2)))


def sn_nominal(y: Any, target: float, run: int | str | None = None) -> float:
    """Nominal-is-best S/N exactly as printed in the paper, eq. (37): ``-10 log10(sum(y_i^2 / s^2))``.

    ``s`` is the target value (the paper's wording). Note what the printed formula does: it has no
    1/n and, for one response, equals ``-20 log10(|y| / s)``, so it grows as ``y -> 0`` and is 0 dB
    at ``y = s`` -- it does not peak at the target (Taguchi's usual nominal-is-best ratio is
    ``10 log10(mean^2 / variance)``). It is implemented as printed, not corrected.
    All-zero responses and a zero or non-finite target are rejected.
    """
    arr = _responses(y, run)
    try:
        s = float(target)
    except (TypeError, ValueError) as exc:
        raise TaguchiError(f"{_where(run)}: target must be a number, got {target!r}") from exc
    if not math.isfinite(s) or s == 0.0:
        raise TaguchiError(f"{_where(run)}: target must be finite and non-zero, got {target!r}")
    total = float(np.sum(arr ** 2 / s ** 2))
    if total <= 0.0:
        raise TaguchiError(f"{_where(run)}: responses {arr.tolist()} are all 0: "
                           "nominal-is-best S/N (eq. 37) is undefined")
    return -10.0 * math.log10(total)


# --------------------------------------------------------------------------- analysis of means


@dataclass(frozen=True)
class TaguchiAnalysis:
    """Analysis of means of one Taguchi experiment.

    ``sn`` holds the S/N ratio (dB) of each run; ``level_sums`` / ``level_means`` map each
    factor to the sum / mean of S/N over the runs at each level (index 0 = level 1);
    ``best_levels`` maps each factor to the 1-based level with the highest S/N.
    """

    goal: str
    target: float | None
    factor_names: tuple[str, ...]
    sn: tuple[float, ...]
    level_sums: Mapping[str, tuple[float, ...]]
    level_means: Mapping[str, tuple[float, ...]]
    best_levels: Mapping[str, int]

    @property
    def grand_mean(self) -> float:
        """Mean S/N over all runs (dB)."""
        return float(np.mean(self.sn))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"goal", "sn", "level_sums", "level_means", "best_levels"}``."""
        return {
            "goal": self.goal,
            "sn": [float(v) for v in self.sn],
            "level_sums": {f: [float(v) for v in self.level_sums[f]] for f in self.factor_names},
            "level_means": {f: [float(v) for v in self.level_means[f]] for f in self.factor_names},
            "best_levels": {f: int(self.best_levels[f]) for f in self.factor_names},
        }


def _level_matrix(levels: Any) -> np.ndarray:
    try:
        raw = np.asarray(levels)
    except (TypeError, ValueError) as exc:
        raise TaguchiError(f"levels must be a 2-D array of level numbers, got {levels!r}") from exc
    if raw.ndim != 2 or raw.shape[0] < 1 or raw.shape[1] < 1:
        raise TaguchiError(f"levels must be a non-empty 2-D array (runs x factors), got shape {raw.shape}")
    if raw.dtype == bool or not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.floating)):
        raise TaguchiError(f"levels must be integer level numbers, got dtype {raw.dtype}")
    if np.issubdtype(raw.dtype, np.floating):
        bad = ~(np.isfinite(raw) & (raw == np.round(raw)))
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise TaguchiError(f"levels: run {r + 1}, column {c + 1}: level {raw[r, c]} is not an integer")
    return raw.astype(int)


def _factor_names(factor_names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    if factor_names is None:
        return tuple(f"F{j + 1}" for j in range(n))
    if isinstance(factor_names, str):
        raise TaguchiError(f"factor_names must be a sequence of names, got the string {factor_names!r}")
    names = tuple(factor_names)
    if len(names) != n:
        raise TaguchiError(f"factor_names has {len(names)} names for {n} factor columns: {list(names)}")
    for name in names:
        if not isinstance(name, str) or not name:
            raise TaguchiError(f"factor name {name!r} is not a non-empty string")
    if len(set(names)) != n:
        dup = next(x for x in names if names.count(x) > 1)
        raise TaguchiError(f"factor name {dup!r} appears more than once")
    return names


def analyze(levels: Any, responses: Any, goal: str = "smaller", target: float | None = None,
            factor_names: Sequence[str] | None = None) -> TaguchiAnalysis:
    """Analysis of means of a designed experiment.

    ``levels`` is runs x factors of 1-based level numbers (a factor's levels must be 1..L with
    every level present); ``responses`` holds one response per run, or a sequence of repeated
    responses per run. ``goal`` is ``"smaller"`` (eq. 35), ``"larger"`` (eq. 36) or
    ``"nominal"`` (eq. 37, needs ``target``). ``factor_names`` defaults to F1, F2, ...

    The best level of a factor is the one with the highest S/N. It is chosen on the level means,
    which for a balanced design (every orthogonal array: equal runs per level) is the paper's rule
    of the highest S/N sum; with unequal runs per level only the means are comparable. Ties go
    to the lowest level.
    """
    if goal not in GOALS:
        raise TaguchiError(f"unknown goal {goal!r}; expected one of {GOALS}")
    if goal == "nominal" and target is None:
        raise TaguchiError("goal 'nominal' needs a target value (the s of eq. 37)")
    if goal != "nominal" and target is not None:
        raise TaguchiError(f"target = {target!r} is only used with goal 'nominal', not {goal!r}")
    lv = _level_matrix(levels)
    n_runs, n_factors = lv.shape
    names = _factor_names(factor_names, n_factors)
    if isinstance(responses, (str, bytes)) or not hasattr(responses, "__len__"):
        raise TaguchiError(f"responses must be a sequence with one entry per run, got {responses!r}")
    if len(responses) != n_runs:
        raise TaguchiError(f"responses has {len(responses)} entries for {n_runs} runs")

    sn = []
    for i, y in enumerate(responses):
        run = i + 1
        if goal == "smaller":
            sn.append(sn_smaller(y, run=run))
        elif goal == "larger":
            sn.append(sn_larger(y, run=run))
        else:
            sn.append(sn_nominal(y, target, run=run))
    sn_arr = np.array(sn)

    level_sums: dict[str, tuple[float, ...]] = {}
    level_means: dict[str, tuple[float, ...]] = {}
    best: dict[str, int] = {}
    for j, name in enumerate(names):
        col = lv[:, j]
        low = int(col.min())
        if low < 1:
            r = int(np.argmin(col))
            raise TaguchiError(f"factor {name!r}: run {r + 1} has level {low}; levels are 1-based")
        n_levels = int(col.max())
        sums, means = [], []
        for level in range(1, n_levels + 1):
            mask = col == level
            if not mask.any():
                raise TaguchiError(f"factor {name!r}: level {level} of 1..{n_levels} occurs in no run")
            sums.append(float(sn_arr[mask].sum()))
            means.append(float(sn_arr[mask].mean()))
        level_sums[name] = tuple(sums)
        level_means[name] = tuple(means)
        best[name] = int(np.argmax(means)) + 1
    return TaguchiAnalysis(goal=goal, target=None if target is None else float(target),
                           factor_names=names, sn=tuple(float(v) for v in sn_arr),
                           level_sums=level_sums, level_means=level_means, best_levels=best)


def predicted_sn(analysis: TaguchiAnalysis) -> float:
    """Additive prediction of S/N (dB) at the best levels: grand mean + sum of (best mean - grand mean)."""
    mu = analysis.grand_mean
    return mu + sum(analysis.level_means[f][analysis.best_levels[f] - 1] - mu
                    for f in analysis.factor_names)


def predicted_response_smaller(sn: float) -> float:
    """The response whose smaller-is-better S/N (eq. 35, one value) is ``sn``: ``10^(-sn/20)``.

    For an S/N on the paper's scale (eq. 35 + 50 dB) subtract :data:`PAPER_SN_OFFSET_DB` first.
    """
    value = float(sn)
    if not math.isfinite(value):
        raise TaguchiError(f"sn must be a finite number of dB, got {sn!r}")
    return 10.0 ** (-value / 20.0)


# --------------------------------------------------------------------------- CSV front end


def _parse_level(text: str, path: Path, column: str, row: int, line: int) -> int:
    where = f"{path}: column {column!r}, row {row} (line {line})"
    try:
        return_value = int(text)
    except ValueError:
        try:
            value = float(text)
        except ValueError:
            raise TaguchiError(f"{where}: level {text!r} is not an integer") from None
        if not math.isfinite(value) or value != round(value):
            raise TaguchiError(f"{where}: level {text!r} is not an integer") from None
        return_value = int(value)
    if return_value < 1:
        raise TaguchiError(f"{where}: level {text!r} is below 1 (levels are 1-based)")
    return return_value


def _parse_response(text: str, path: Path, column: str, row: int, line: int) -> float:
    where = f"{path}: column {column!r}, row {row} (line {line})"
    try:
        value = float(text)
    except ValueError:
        raise TaguchiError(f"{where}: response {text!r} is not a number") from None
    if not math.isfinite(value):
        raise TaguchiError(f"{where}: response {text!r} is not a finite number")
    if value <= 0.0:
        raise TaguchiError(f"{where}: response {text!r} is not positive")
    return value


def read_design_csv(path: str | Path, response: str | None = None
                    ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Read a designed experiment: ``(factor_names, levels, responses)``.

    The CSV has a header row; ``response`` names the response column (default: the last
    column) and every other column is a factor holding 1-based integer level numbers.
    Responses must be positive finite numbers (e.g. SAE). Blank lines are skipped. ``levels``
    is an int array runs x factors and ``responses`` a float array of one value per run.
    """
    p = Path(path)
    try:
        text = read_text_file(p, "design CSV file")  # regular files only, bounded, UTF-8
        rows = [(line_no, [cell.strip() for cell in cells])
                for line_no, cells in enumerate(csv.reader(io.StringIO(text, newline="")), start=1)]
    except InputFileError as exc:
        raise TaguchiError(str(exc)) from None
    except csv.Error as exc:
        raise TaguchiError(f"{p}: cannot read design CSV: {exc}") from None
    rows = [(n, cells) for n, cells in rows if any(cells)]
    if not rows:
        raise TaguchiError(f"{p}: design CSV is empty (no header row)")
    header_line, header = rows[0]
    for k, name in enumerate(header):
        if not name:
            raise TaguchiError(f"{p}: column {k + 1} of the header (line {header_line}) has no name")
        if header.count(name) > 1:
            raise TaguchiError(f"{p}: column {name!r} appears more than once in the header")
    if len(header) < 2:
        raise TaguchiError(f"{p}: need at least one factor column and a response column, got {header}")
    if response is None:
        resp_col = len(header) - 1
    elif response in header:
        resp_col = header.index(response)
    else:
        raise TaguchiError(f"{p}: response column {response!r} not found; columns are {header}")
    factor_cols = [k for k in range(len(header)) if k != resp_col]
    data = rows[1:]
    if not data:
        raise TaguchiError(f"{p}: design CSV has a header but no data rows")
    levels = np.empty((len(data), len(factor_cols)), dtype=int)
    responses = np.empty(len(data), dtype=float)
    for i, (line_no, cells) in enumerate(data):
        row = i + 1
        if len(cells) != len(header):
            raise TaguchiError(f"{p}: row {row} (line {line_no}) has {len(cells)} cells, "
                               f"the header has {len(header)} columns")
        for j, k in enumerate(factor_cols):
            levels[i, j] = _parse_level(cells[k], p, header[k], row, line_no)
        responses[i] = _parse_response(cells[resp_col], p, header[resp_col], row, line_no)
    return tuple(header[k] for k in factor_cols), levels, responses


def analyze_csv(path: str | Path, goal: str = "smaller", target: float | None = None,
                response: str | None = None) -> TaguchiAnalysis:
    """:func:`read_design_csv` then :func:`analyze`; errors name the file."""
    names, levels, responses = read_design_csv(path, response=response)
    try:
        return analyze(levels, responses, goal=goal, target=target, factor_names=names)
    except TaguchiError as exc:
        raise TaguchiError(f"{path}: {exc}") from exc


# --------------------------------------------------------------------------- plot


def main_effects_figure(analysis: TaguchiAnalysis, *, level_values: Mapping[str, Sequence[float]] | None = None,
                        level_label: Mapping[str, str] | None = None, title: str | None = None) -> Any:
    """The main-effects figure: one subplot per factor, mean S/N (dB) per level.

    With ``level_values`` (factor -> the value of each level, e.g. the gains) the x axis
    shows those values, and ``level_label`` (factor -> what they are, e.g. ``K_P.x``) names
    it; otherwise it shows the level numbers. ``title`` (e.g. the scenario and controller)
    heads the figure. Drawn on an Agg canvas (no pyplot, no screen, no global backend
    change). The grand mean is drawn dashed and the best level is marked.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = analysis.factor_names
    fig = Figure(figsize=(max(3.0, 2.4 * len(names)), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(names), sharey=True, squeeze=False)[0]
    mu = analysis.grand_mean
    for ax, name in zip(axes, names):
        means = analysis.level_means[name]
        values = (level_values or {}).get(name)
        if values is not None and len(values) != len(means):
            raise TaguchiError(f"factor {name!r}: {len(values)} level values for {len(means)} levels")
        x = np.asarray(values, dtype=float) if values is not None else np.arange(1, len(means) + 1)
        ax.plot(x, means, "o-", color="tab:blue")
        best = analysis.best_levels[name]
        ax.plot([x[best - 1]], [means[best - 1]], "o", color="tab:red", markersize=9, fillstyle="none")
        ax.axhline(mu, color="grey", linestyle="--", linewidth=0.8)
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.set_xlabel((level_label or {}).get(name, "value") if values is not None else "level")
        ax.set_title(name)
    axes[0].set_ylabel("mean S/N (dB)")
    goal = "nominal is best" if analysis.goal == "nominal" else f"{analysis.goal} is better"
    fig.suptitle(f"{title} ({goal})" if title else f"Main effects ({goal})")
    return fig


def main_effects_plot(analysis: TaguchiAnalysis, path: str | Path, **options: Any) -> Path:
    """:func:`main_effects_figure` (``options`` go to it) saved as PNG, SVG or PDF; returns the path."""
    from ..report.plots import save_figure

    out = Path(path)
    if out.suffix.lower() not in _PLOT_SUFFIXES:
        raise TaguchiError(f"{out}: plot file suffix must be one of {_PLOT_SUFFIXES}, got {out.suffix!r}")
    if not out.parent.is_dir():
        raise TaguchiError(f"{out}: directory {out.parent} does not exist")
    fig = main_effects_figure(analysis, **options)
    try:
        save_figure(fig, out)
    except OSError as exc:
        raise TaguchiError(f"{out}: cannot write plot: {exc}") from exc
    return out
