"""Robustness envelope: a grid of currents (speed by direction) run for two configurations.

Each cell is one co-simulation of the scenario with its current replaced: speed V_c,
side-slip angle beta (the current's direction in the horizontal plane, eq. 31: 0 deg
flows along the path, 90 deg across it from port, 180 deg against it) and an optional
angle of attack alpha (a vertical component). Per cell the record gives the largest
cross-track error (max |y - y_d| and |z - z_d|) and the largest pitch or yaw error over the
scenario's evaluation window, and whether the run stays within Table 2. The batch runs on
Dask like every sweep (:func:`auv_cosim.studies.sweep.run_batch`).

The envelope of a configuration is the largest current speed up to which every direction
of the grid stays within Table 2 (all the grid's smaller speeds too).
"""
from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from ..inputs.scenario import Scenario
from ..report.output import Stage, staged
from .sweep import RunOutcome, RunSpec, SweepError, run_batch

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: Default grid: current speeds (m/s) and directions (deg).
DEFAULT_SPEEDS = (0.0, 0.25, 0.5, 0.75, 1.0)
DEFAULT_DIRECTIONS = tuple(range(0, 360, 30))
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Cell:
    """One grid point of one configuration and what its run gave."""

    config: str
    speed: float          #: m/s
    direction: float      #: beta (deg)
    alpha: float          #: deg
    max_cross: float      #: m (nan if the run gave no window)
    max_attitude: float   #: rad
    within: bool
    diverged: bool
    error: str


def _with_current(scenario: Scenario, speed: float, direction_deg: float, alpha_deg: float) -> Scenario:
    current = {**scenario.current, "V_c": float(speed), "beta": direction_deg * _DEG, "alpha": alpha_deg * _DEG}
    return dataclasses.replace(scenario, current=current)


def _cell(config: str, speed: float, direction: float, alpha: float, outcome: RunOutcome) -> Cell:
    s = outcome.summary or {}
    wm = s.get("window_metrics") or {}
    if wm.get("y") is None:
        cross = attitude = math.nan
    else:
        cross = max(wm["y"]["max_abs"], wm["z"]["max_abs"])
        attitude = max(wm["theta"]["max_abs"], wm["psi"]["max_abs"])
    return Cell(config, speed, direction, alpha, cross, attitude, bool(s.get("within_limits", False)),
                bool(s.get("diverged", False)), outcome.error or "")


def envelope(configs: dict[str, Scenario], fmu_dir: Path, *, speeds: Sequence[float] = DEFAULT_SPEEDS,
             directions: Sequence[float] = DEFAULT_DIRECTIONS, alpha_deg: float = 0.0, workers: int = 2,
             scheduler: str | None = None, progress: Callable[[int, int], None] | None = None) -> list[Cell]:
    """Run every configuration over the grid; a zero speed is run once per configuration."""
    if not speeds or any(not math.isfinite(v) or v < 0.0 for v in speeds):
        raise SweepError(f"envelope speeds {list(speeds)!r}: need non-negative numbers (m/s)")
    if not directions or any(not math.isfinite(d) for d in directions):
        raise SweepError(f"envelope directions {list(directions)!r}: need numbers (deg)")
    grid = []
    for config, scenario in configs.items():
        for speed in sorted(set(float(v) for v in speeds)):
            for direction in (directions if speed > 0.0 else directions[:1]):
                grid.append((config, speed, float(direction), scenario))
    specs = [RunSpec(f"{c} V_c={v:g} beta={d:g}", _with_current(s, v, d, alpha_deg), str(fmu_dir))
             for c, v, d, s in grid]
    outcomes = run_batch(specs, workers=workers, scheduler=scheduler, progress=progress)
    cells = []
    for (config, speed, direction, _), outcome in zip(grid, outcomes):
        if speed > 0.0:
            cells.append(_cell(config, speed, direction, alpha_deg, outcome))
        else:  # still water: the same run stands for every direction
            cells += [_cell(config, 0.0, float(d), alpha_deg, outcome) for d in directions]
    return cells


def within_up_to(cells: Sequence[Cell], config: str) -> float | None:
    """The largest grid speed up to which every direction stays within Table 2 (m/s), or
    None if even the smallest speed fails somewhere."""
    speeds = sorted({c.speed for c in cells if c.config == config})
    best = None
    for v in speeds:
        if all(c.within for c in cells if c.config == config and c.speed == v):
            best = v
        else:
            break
    return best


def write_envelope(cells: Sequence[Cell], folder: Path, *, scenario: str, fmt: str = "png",
                   extra: Mapping[str, Any] | None = None) -> dict:
    """envelope.csv, the polar maps and envelope.json (the record, last, with ``extra``
    entries: the study's inputs), committed at once (:func:`auv_cosim.report.output.staged`);
    returns the JSON document."""
    with staged(folder, record="envelope.json") as stage:
        return _write_envelope(cells, stage, scenario, fmt, extra or {})


def _write_envelope(cells: Sequence[Cell], stage: Stage, scenario: str, fmt: str, extra: Mapping[str, Any]) -> dict:
    with open(stage.path("envelope.csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["config", "V_c_m_s", "beta_deg", "alpha_deg", "max_cross_track_m", "max_attitude_rad",
                         "within_limits", "diverged", "error"])
        for c in cells:
            writer.writerow([c.config, c.speed, c.direction, c.alpha, c.max_cross, c.max_attitude, c.within,
                             c.diverged, c.error])
    doc = {**envelope_doc(cells, scenario), **extra}
    plot_envelope(cells, stage.path(f"envelope.{fmt}"), title=envelope_title(scenario))
    stage.write_record(doc)
    return doc


def envelope_doc(cells: Sequence[Cell], scenario: str) -> dict:
    """The record of an envelope (envelope.json without its list of files): the units, the
    speed up to which each configuration stays within Table 2 (:func:`within_up_to`) and the
    cells (JSON-ready: a run without a window gives None)."""
    configs = list(dict.fromkeys(c.config for c in cells))
    return {"scenario": scenario, "units": {"V_c": "m/s", "beta": "deg", "max_cross_track": "m",
                                             "max_attitude": "rad"},
            "within_up_to_m_s": {k: within_up_to(cells, k) for k in configs},
            "cells": [dataclasses.asdict(c) | {"max_cross": None if math.isnan(c.max_cross) else c.max_cross,
                                               "max_attitude": None if math.isnan(c.max_attitude)
                                               else c.max_attitude} for c in cells]}


def envelope_title(scenario: str) -> str:
    """The title of an envelope's figure."""
    return f"{scenario}: robustness envelope in a current"


def plot_envelope(cells: Sequence[Cell], path: Path, title: str = "") -> Path:
    """:func:`envelope_figure` written to ``path`` (its suffix chooses the format)."""
    from ..report.plots import save_figure
    return save_figure(envelope_figure(cells, title), path)


def envelope_figure(cells: Sequence[Cell], title: str = "") -> Figure:
    """Polar maps, one row per configuration: max cross-track error (m) and max pitch/yaw
    error (deg) over the evaluation window, by current direction (angle) and speed
    (radius); cells within Table 2 are marked with a dot, diverged runs with a cross."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    configs = list(dict.fromkeys(c.config for c in cells))
    fig = Figure(figsize=(10, 4.6 * len(configs)), layout="constrained")
    FigureCanvasAgg(fig)
    speeds = sorted({c.speed for c in cells})
    directions = sorted({c.direction for c in cells})
    step = (directions[1] - directions[0]) if len(directions) > 1 else 360.0
    edges_t = np.radians(np.append(np.array(directions) - step / 2, directions[-1] + step / 2))
    dv = (speeds[1] - speeds[0]) if len(speeds) > 1 else 1.0
    edges_r = np.append(np.array(speeds) - dv / 2, speeds[-1] + dv / 2).clip(min=0.0)
    panels = (("max_cross", "max cross-track error (m)", 1.0, 2.0, (0.05, 100.0)),
              ("max_attitude", "max pitch/yaw error (deg)", 180.0 / math.pi, 5.0, (0.3, 180.0)))
    for row, config in enumerate(configs):
        mine = {(c.speed, c.direction): c for c in cells if c.config == config}
        for col, (field, label, scale, limit, (lo, hi)) in enumerate(panels):
            ax = fig.add_subplot(len(configs), 2, 2 * row + col + 1, projection="polar")
            ax.set_theta_zero_location("N")   # along the path (north, x) up
            ax.set_theta_direction(-1)        # to starboard (east, y) clockwise, as in NED
            values = np.full((len(speeds), len(directions)), np.nan)
            for i, v in enumerate(speeds):
                for j, d in enumerate(directions):
                    c = mine.get((v, d))
                    if c is not None and not math.isnan(getattr(c, field)):
                        values[i, j] = min(max(scale * getattr(c, field), lo), hi)
            mesh = ax.pcolormesh(edges_t, edges_r, values, norm=LogNorm(vmin=lo, vmax=hi), cmap="viridis_r",
                                 shading="flat")
            for (v, d), c in mine.items():
                marker = "x" if c.diverged else ("o" if scale * getattr(c, field) <= limit else None)
                if marker:
                    ax.plot(math.radians(d), v, marker, color="white" if marker == "o" else "red", ms=4)
            ax.set_title(f"{config}: {label}", fontsize=9)
            ax.set_rlabel_position(22.5)
            fig.colorbar(mesh, ax=ax, shrink=0.75, label=f"{label}; dot: within {limit:g}, x: diverged")
    fig.suptitle(title or "Robustness envelope (direction: where the current flows; radius: V_c in m/s)")
    return fig
