"""Figures of runs (matplotlib, no screen): the paper's Fig. 3, 4/6 and 5/7/10/11/13.

Angles are shown in degrees (the only place where degrees appear besides scenario
files); the data stay SI. Figures are drawn on an Agg canvas without pyplot, so nothing
global changes; the format follows the file suffix (PNG or SVG).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from models.roll import RollEigenvalues

from .metrics import DOFS, limit_of, tracking_errors
from ..engine.timeseries import TimeSeries

_UNIT = {"x": "m", "y": "m", "z": "m", "phi": "deg", "theta": "deg", "psi": "deg"}
_LABEL = {"x": "surge x", "y": "sway y", "z": "heave z", "phi": "roll phi",
          "theta": "pitch theta", "psi": "yaw psi"}


def _figure(figsize: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def plot_errors(runs: Mapping[str, TimeSeries], path: Path, title: str = "") -> Path:
    """Tracking error of each DOF over time, one line per run (Fig. 5/7/10/11/13)."""
    fig = _figure((11, 7.5))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    for ax, dof in zip(axes, DOFS):
        scale = 1.0 if _UNIT[dof] == "m" else 180.0 / math.pi
        for label, series in runs.items():
            ax.plot(series["time"], scale * tracking_errors(series)[dof], lw=1.0, label=label)
        lim = scale * limit_of(dof)
        ax.axhline(lim, color="0.6", ls=":", lw=0.8)
        ax.axhline(-lim, color="0.6", ls=":", lw=0.8)
        ax.set_ylabel(f"{_LABEL[dof]} error ({_UNIT[dof]})")
        ax.grid(True, lw=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "Tracking errors (dotted: Table 2 limits)")
    return _save(fig, path)


def plot_path_3d(runs: Mapping[str, TimeSeries], path: Path, title: str = "") -> Path:
    """Desired 3-D path and the vehicle's path for each run (Fig. 4/6); depth points down."""
    fig = _figure((9, 6.5))
    ax = fig.add_subplot(projection="3d")
    first = next(iter(runs.values()))
    ax.plot(first["path.x"], first["path.y"], -first["path.z"], "k--", lw=1.5, label="desired")
    for label, series in runs.items():
        ax.plot(series["eta.x"], series["eta.y"], -series["eta.z"], lw=1.0, label=label)
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("height -z (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "Trajectory tracking")
    return _save(fig, path)


def plot_commands(runs: Mapping[str, TimeSeries], path: Path, title: str = "") -> Path:
    """Actuator states (thrust, stern and rudder angles) over time for each run."""
    fig = _figure((10, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    for ax, (name, unit, scale) in zip(axes, (("thrust", "N", 1.0), ("stern", "deg", 180 / math.pi),
                                               ("rudder", "deg", 180 / math.pi))):
        for label, series in runs.items():
            ax.plot(series["time"], scale * series[f"act.{name}"], lw=1.0, label=label)
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "Actuators")
    return _save(fig, path)


def plot_roll_locus(locus: Sequence[RollEigenvalues], path: Path, title: str = "") -> Path:
    """Eigenvalues of the roll zero dynamics over forward speed (the paper's Fig. 3)."""
    fig = _figure((7, 5))
    ax = fig.add_subplot()
    U = np.array([item.U for item in locus])
    for k in range(2):
        vals = np.array([item.values[k] for item in locus])
        sc = ax.scatter(vals.real, vals.imag, c=U, cmap="viridis", s=18)
    fig.colorbar(sc, ax=ax, label="forward speed U (m/s)")
    ax.axvline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.grid(True, lw=0.3)
    ax.set_title(title or "Roll zero dynamics: eigenvalues of A(U)")
    return _save(fig, path)
