"""Figures of runs (matplotlib, no screen): the paper's Fig. 3, 4/6 and 5/7/9/10/11/13.

Angles are shown in degrees (the only place where degrees appear besides scenario
files); the data stay SI. Figures are drawn on an Agg canvas without pyplot, so nothing
global changes; the format follows the file suffix (PNG, SVG or PDF), and SVG and PDF
files carry no creation date, so the same data give the same file.

What the figures show:

* tracking errors: six panels (x, y, z, roll, pitch, yaw; in path following the
  along-track lag, which has no limit, and the cross- and vertical-track errors in
  place of x, y, z), the evaluation window shaded, the Table 2 limits (roll: this project's limit) as bands named in the legend, angle errors in (-180, 180]
  deg with the line broken where the error wraps. The scale follows the runs that did
  not diverge; a diverged run is drawn dashed, clipped at that scale and marked where
  it leaves it (a triangle on the edge), and the legend says so;
* paths: the 3-D view and the x-y (plan) and x-z (elevation) projections, all at one
  scale on every axis, start and end of each run marked, the desired path drawn wide
  and light under the runs so that a run on it stays visible;
* actuators: the command (what the controller asked) and the actual actuator state
  (after lag and rate limit) of each run, with the saturation limits.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from auv_cosim.models.roll import RollEigenvalues
from auv_cosim.models.errors import AuvCosimError

from ..engine.timeseries import TimeSeries
from .metrics import DOFS, diverged as errors_diverged, limit_of, tracking_errors, window_bounds
from .quality import ROLL_LIMIT

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: File formats of every figure (the file suffix chooses).
FORMATS = ("png", "svg", "pdf")
#: Resolution of PNG files (dots per inch): sharp on screens and in documents.
DPI = 150

_UNIT = {"x": "m", "y": "m", "z": "m", "phi": "deg", "theta": "deg", "psi": "deg"}
_LABEL = {"x": "surge x", "y": "sway y", "z": "heave z", "phi": "roll phi",
          "theta": "pitch theta", "psi": "yaw psi"}
#: The position panels' labels in path following (the x panel: the along-track lag, not judged).
_PATH_LABEL = {"x": "along-track lag (m), not judged", "y": "cross-track error (m)",
               "z": "vertical-track error (m)"}
_COLORS = {"MBC": "tab:blue", "PID": "tab:orange", "SMC": "tab:purple"}
_CYCLE = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan", "tab:olive")
_BAND = {"color": "tab:red", "alpha": 0.10, "lw": 0}
_WINDOW = {"color": "0.55", "alpha": 0.14, "lw": 0}
_DESIRED = {"color": "0.6", "lw": 4.0, "alpha": 0.55, "solid_capstyle": "round"}
#: Half a turn (deg): a jump of more than this between two points of a wrapped angle is a wrap.
_HALF_TURN_DEG = 180.0
#: Margin around the data of a panel (fraction of the span).
_MARGIN = 0.06
#: Smallest half-span of an error panel, as a fraction of its Table 2 limit (a run that
#: tracks exactly still gets a readable axis).
_MIN_SPAN = 0.02


class PlotError(AuvCosimError, ValueError):
    """A figure cannot be written (unknown format)."""


def _figure(figsize: tuple[float, float]) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_format(path: Path) -> str:
    """The format of a figure file from its suffix; refuses anything but :data:`FORMATS`."""
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise PlotError(f"{Path(path).name}: a figure file must end in " + ", ".join(f".{f}" for f in FORMATS))
    return fmt


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure in the format of the file suffix (no creation date in SVG/PDF)."""
    path = Path(path)
    fmt = plot_format(path)
    metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    from matplotlib import rc_context
    with rc_context({"svg.hashsalt": "auv-cosim"}):  # SVG element ids from the content, not at random
        fig.savefig(path, format=fmt, dpi=DPI, metadata=metadata)
    return path


def run_colors(labels: Sequence[str]) -> dict[str, str]:
    """One colour per run: the controllers' own, then a cycle."""
    spare = iter(c for c in _CYCLE if c not in {_COLORS.get(label) for label in labels})
    return {label: _COLORS.get(label) or next(spare, "0.3") for label in labels}


def break_wraps(t: np.ndarray, angle_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert a gap (NaN) between two points whose wrapped angles jump by more than half
    a turn, so that no line segment is drawn across a wrap of +/-180 deg."""
    jumps = np.flatnonzero(np.abs(np.diff(angle_deg)) > _HALF_TURN_DEG) + 1
    return np.insert(t.astype(float), jumps, np.nan), np.insert(angle_deg.astype(float), jumps, np.nan)


def _diverged_flags(runs: Mapping[str, TimeSeries], diverged: Mapping[str, bool | None] | None,
                    path_following: bool = False) -> dict[str, bool]:
    given = diverged or {}
    return {label: bool(given[label]) if given.get(label) is not None
            else errors_diverged(tracking_errors(series, path_following)) for label, series in runs.items()}


def _span(values: Sequence[np.ndarray], min_half: float) -> tuple[float, float]:
    """A padded (low, high) range over finite values, at least 2 ``min_half`` wide."""
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return -min_half, min_half
    lo, hi = min(float(v.min()) for v in finite), max(float(v.max()) for v in finite)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = max(half * (1.0 + 2.0 * _MARGIN), min_half)
    return mid - half, mid + half


def _mark_exit(ax, t: np.ndarray, values: np.ndarray, view: tuple[float, float], color: str) -> None:
    """A triangle on the panel's edge where a clipped line first leaves the view."""
    outside = np.flatnonzero(np.isfinite(values) & ((values < view[0]) | (values > view[1])))
    if outside.size:
        k = outside[0]
        up = values[k] > view[1]
        ax.plot([t[k]], [view[1] if up else view[0]], marker="^" if up else "v", color=color, ms=8,
                clip_on=False, zorder=5, ls="none")


def _run_label(label: str, diverged: bool) -> str:
    return f"{label} (diverged)" if diverged else label


def errors_figure(runs: Mapping[str, TimeSeries], title: str = "", *,
                  window: tuple[float, float] | None = None,
                  diverged: Mapping[str, bool | None] | None = None, path_following: bool = False) -> Figure:
    """Tracking error of each DOF over time, one line per run (the paper's Fig. 5/7/9/10/11/13).
    ``path_following``: the runs follow the path with a speed law (the x panel shows the
    along-track lag, without a limit; y and z the cross- and vertical-track errors).

    ``window`` is the evaluation window (s) that the summary's maxima use, shaded; None
    takes the cruise part of the first run (:func:`~auv_cosim.report.metrics.window_bounds`).
    ``diverged`` flags runs (None for a run: judged from its errors); the scale follows
    the runs that did not diverge, or all runs if every one did. The region beyond the
    Table 2 limits (for roll, which Table 2 does not limit, this project's roll limit) is
    shaded; a panel whose scale does not reach them says so.
    """
    first = next(iter(runs.values()))
    if window is None:
        window = window_bounds(first)
    flags = _diverged_flags(runs, diverged, path_following)
    scaled = [label for label in runs if not flags[label]] or list(runs)
    colors = run_colors(list(runs))
    fig = _figure((11, 8.2))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    handles = {}
    for ax, dof in zip(axes, DOFS):
        angle = _UNIT[dof] == "deg"
        scale = 180.0 / math.pi if angle else 1.0
        roll = dof == "phi"  # not actuated: judged against the project's roll limit, not Table 2
        lag = path_following and dof == "x"  # the along-track lag: reported, no limit
        lim = scale * (ROLL_LIMIT if roll else limit_of(dof))
        name = "this project's roll limit" if roll else "the Table 2 limit"
        drawn = {}
        for label, series in runs.items():
            t, e = series["time"], scale * tracking_errors(series, path_following)[dof]
            drawn[label] = break_wraps(t, e) if angle else (t, e)
        view = _span([drawn[label][1] for label in scaled], _MIN_SPAN * lim)
        if angle:  # wrapped errors never pass +/-180 deg
            edge = _HALF_TURN_DEG * (1 + _MARGIN)
            view = (max(view[0], -edge), min(view[1], edge))
        for label, (t, e) in drawn.items():
            clipped = label not in scaled
            if clipped:  # drawn until it first leaves the scale, and marked there
                t, e = _until_exit(t, e, view)
            line, = ax.plot(t, e, color=colors[label], lw=0.9 if clipped else 1.2, ls="--" if clipped else "-",
                            label=f"{label} (diverged; drawn until it leaves the scale)" if clipped
                            else _run_label(label, flags[label]), zorder=3)
            handles.setdefault(label, line)
            if clipped:
                _mark_exit(ax, *drawn[label], view, colors[label])
        if window is not None:
            handles["window"] = ax.axvspan(*window, **_WINDOW, zorder=0,
                                           label=f"evaluation window {window[0]:g} to {window[1]:g} s")
        far = 2.0 * (abs(view[0]) + abs(view[1]) + lim)
        if not lag:
            for low, high in ((lim, far), (-far, -lim)):
                band = ax.axhspan(low, high, **_BAND, zorder=0.5,
                                  label=f"beyond {name} +/-{lim:g} {_UNIT[dof]}")
            handles["band roll" if roll else "band deg" if angle else "band m"] = band
        ax.set_ylim(*view)
        if not lag and -lim < view[0] and view[1] < lim:
            ax.set_title(f"{'Roll limit of this project' if roll else 'Table 2 limit'} +/-{lim:g} {_UNIT[dof]} beyond this scale", loc="right", fontsize=7,
                         color="tab:red", pad=2)
        ax.set_ylabel(_PATH_LABEL[dof] if path_following and dof in _PATH_LABEL
                      else f"{_LABEL[dof]} error ({_UNIT[dof]})")
        ax.grid(True, lw=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    order = [label for label in runs] + [k for k in ("window", "band m", "band deg", "band roll") if k in handles]
    fig.legend([handles[k] for k in order], [handles[k].get_label() for k in order],
               loc="outside lower center", ncols=min(len(order), 3), fontsize=8)
    fig.suptitle(title or "Tracking errors")
    return fig


def _until_exit(t: np.ndarray, values: np.ndarray, view: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The points up to and including the first one outside the view."""
    outside = np.flatnonzero(np.isfinite(values) & ((values < view[0]) | (values > view[1])))
    end = outside[0] + 1 if outside.size else len(values)
    return t[:end], values[:end]


def _box(arrays: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """A (3, 2) box around the points, with a margin; every side at least a tenth of the
    longest (a flat path keeps a visible third axis)."""
    pts = np.concatenate([np.column_stack(a) for a in arrays])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    longest = max(float(np.max(hi - lo)), 1.0)
    half = np.maximum(0.5 * (hi - lo) * (1 + 2 * _MARGIN), 0.05 * longest)
    mid = 0.5 * (lo + hi)
    return np.column_stack((mid - half, mid + half))


def _inside(xyz: tuple[np.ndarray, ...], box: np.ndarray) -> tuple[np.ndarray, ...]:
    """The points with those outside the box replaced by gaps (3-D axes do not clip)."""
    keep = np.all([(v >= b[0]) & (v <= b[1]) for v, b in zip(xyz, box)], axis=0)
    return tuple(np.where(keep, v, np.nan) for v in xyz)


#: Width of a path figure and heights of its parts (inches): the 3-D view's least, the range
#: of a view's height (it follows the data's aspect), title and legend.
_PATH_WIDTH, _VIEW_3D_BASE, _MIN_VIEW_HEIGHT, _MAX_VIEW_HEIGHT, _PATH_FRAME_HEIGHT = 11.0, 3.0, 1.4, 5.5, 1.2
#: Direction of the 3-D view (deg): from above and behind the start, port side.
_VIEW_ELEVATION_DEG, _VIEW_AZIMUTH_DEG = 22.0, -70.0


def path_figure(runs: Mapping[str, TimeSeries], title: str = "", *,
                diverged: Mapping[str, bool | None] | None = None, path_following: bool = False) -> Figure:
    """Desired path and each run's path (the paper's Fig. 4/6): 3-D view, x-y plan and x-z
    elevation, equal scale on every axis, start (circle) and end (square) of each run. The
    desired path is the trajectory's point over time, or in path following (``path_following``)
    the path points the first run was projected onto (the path as far as it went).

    NED axes: x north, y east, z down; the 3-D view is turned so that depth points down
    and the frame stays right-handed, the plan view is seen from above. The views frame
    the desired path and the runs that did not diverge; a diverged run is clipped there.
    """
    first = next(iter(runs.values()))
    where = "point" if path_following else "path"
    desired = (first[f"{where}.x"], first[f"{where}.y"], first[f"{where}.z"])
    flags = _diverged_flags(runs, diverged, path_following)
    tracks = {label: (s["eta.x"], s["eta.y"], s["eta.z"]) for label, s in runs.items()}
    box = _box([desired] + [tracks[label] for label in runs if not flags[label]])
    colors = run_colors(list(runs))
    extent = box[:, 1] - box[:, 0]
    # one column: 3-D view, plan, elevation; each projection as tall as its data at the figure's width
    heights = [float(np.clip(_VIEW_3D_BASE + 0.5 * _PATH_WIDTH * (extent[1] + extent[2]) / extent[0],
                             _MIN_VIEW_HEIGHT, _MAX_VIEW_HEIGHT))]
    heights += [float(np.clip(_PATH_WIDTH * extent[j] / extent[0], _MIN_VIEW_HEIGHT, _MAX_VIEW_HEIGHT)) for j in (1, 2)]
    fig = _figure((_PATH_WIDTH, sum(heights) + _PATH_FRAME_HEIGHT))
    grid = fig.add_gridspec(3, 1, height_ratios=heights)
    ax3 = fig.add_subplot(grid[0], projection="3d")
    plan, side = fig.add_subplot(grid[1]), fig.add_subplot(grid[2])
    views = ((plan, 0, 1, "y east (m)"), (side, 0, 2, "depth z (m)"))
    handles = [ax3.plot(*desired, label="desired", zorder=1, **_DESIRED)[0]]
    for ax, i, j, _ in views:
        ax.plot(desired[i], desired[j], zorder=1, **_DESIRED)
    for label in runs:
        xyz, color = tracks[label], colors[label]
        style = {"color": color, "lw": 1.0 if flags[label] else 1.3, "ls": "--" if flags[label] else "-", "zorder": 3}
        handles.append(ax3.plot(*_inside(xyz, box), label=_run_label(label, flags[label]), **style)[0])
        for ax, i, j, _ in views:
            ax.plot(xyz[i], xyz[j], **style)
        for k, marker in ((0, "o"), (-1, "s")):
            point = [v[k] for v in xyz]
            if all(b[0] <= p <= b[1] for p, b in zip(point, box)):
                ax3.plot(*[[p] for p in point], marker=marker, color=color, mec="k", ms=6, ls="none", zorder=4)
            for ax, i, j, _ in views:
                ax.plot([point[i]], [point[j]], marker=marker, color=color, mec="k", ms=6, ls="none", zorder=4)
    ax3.set_xlim(*box[0])
    ax3.set_ylim(*box[1])
    ax3.set_zlim(*box[2])
    ax3.set_box_aspect(tuple(extent), zoom=0.95)  # larger clips the ends of a long box
    from matplotlib.ticker import MaxNLocator
    for axis, extent_k in zip((ax3.yaxis, ax3.zaxis), extent[1:]):  # short axes: few ticks
        axis.set_major_locator(MaxNLocator(nbins=max(1, min(6, round(6 * extent_k / extent[0]))), min_n_ticks=2))
    ax3.invert_yaxis()
    ax3.invert_zaxis()
    ax3.view_init(elev=_VIEW_ELEVATION_DEG, azim=_VIEW_AZIMUTH_DEG)
    ax3.set_xlabel("x north (m)")
    ax3.set_ylabel("y", labelpad=2)
    ax3.set_zlabel("z", labelpad=2)
    ax3.computed_zorder = False  # markers over the runs over the desired path, whatever the depth
    ax3.tick_params(labelsize=7)
    for ax, i, j, ylabel in views:
        ax.set_xlim(*box[i])
        ax.set_ylim(*box[j][::-1])  # east and depth point down: plan seen from above, elevation from port
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x north (m)")
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
    plan.set_title("plan (x-y)", fontsize=9)
    side.set_title("elevation (x-z)", fontsize=9)
    from matplotlib.lines import Line2D
    handles += [Line2D([], [], marker="o", color="0.3", mec="k", ls="none", label="start"),
                Line2D([], [], marker="s", color="0.3", mec="k", ls="none", label="end")]
    legend = fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    if any(flags.values()):
        legend.set_title("diverged: dashed, clipped to the frame of the others", prop={"size": 8})
    fig.suptitle(title or "Trajectory tracking")
    return fig


#: The actuators as (name, unit shown, factor from SI).
_ACTUATORS = (("thrust", "N", 1.0), ("stern", "deg", 180.0 / math.pi), ("rudder", "deg", 180.0 / math.pi))


def actuators_figure(runs: Mapping[str, TimeSeries], title: str = "", *,
                     limits: Mapping[str, float] | None = None) -> Figure:
    """Per actuator, the controller's command (``cmd.*``, thin dotted) and the actual
    actuator state (``act.*``, after lag and rate limit; solid) of each run, and the
    saturation limits ``limits`` (SI: N, rad; keys thrust, stern, rudder) as dashed lines."""
    colors = run_colors(list(runs))
    fig = _figure((10, 7.2))
    axes = fig.subplots(3, 1, sharex=True)
    handles = []
    for ax, (name, unit, scale) in zip(axes, _ACTUATORS):
        shown = []
        for label, series in runs.items():
            actual = scale * series[f"act.{name}"]
            command = scale * series[f"cmd.{name}"]
            a, = ax.plot(series["time"], actual, color=colors[label], lw=1.2, label=f"{label} actual", zorder=3)
            c, = ax.plot(series["time"], command, color=colors[label], lw=0.8, ls=":", label=f"{label} command",
                         zorder=4)
            shown += [actual, command]
            if name == "thrust":
                handles += [a, c]
        if limits and name in limits:
            lim = scale * float(limits[name])
            low = -lim if name != "thrust" or min(float(np.nanmin(v)) for v in shown) < 0 else None
            for value in (lim, low):
                if value is not None:
                    line = ax.axhline(value, color="tab:red", ls="--", lw=0.9, zorder=2, label="saturation limit")
            shown.append(np.array([lim] + ([low] if low is not None else [0.0])))
            ax.text(1.0, 1.0, f"limit {lim:g} {unit}", transform=ax.transAxes, ha="right", va="bottom",
                    fontsize=8, color="tab:red")
            if name == "thrust":
                handles.append(line)
        ax.set_ylim(*_span(shown, 1e-3))
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize=8)
    fig.suptitle(title or "Actuators: command and actual")
    return fig


def roll_locus_figure(locus: Sequence[RollEigenvalues], title: str = "") -> Figure:
    """Eigenvalues of the roll zero dynamics over forward speed (the paper's Fig. 3): in
    the complex plane (each branch a line through the speeds, coloured by speed) and
    their real parts and the imaginary part against the speed. Eigenvalues that do not
    move with the speed are said so on the figure, with their values."""
    fig = _figure((11, 4.8))
    plane, parts = fig.subplots(1, 2, width_ratios=(1.15, 1.0))
    U = np.array([item.U for item in locus])
    values = np.array([item.values for item in locus])      # (speeds, 2)
    for k in range(values.shape[1]):
        plane.plot(values[:, k].real, values[:, k].imag, color="0.7", lw=0.8, zorder=1)
        sc = plane.scatter(values[:, k].real, values[:, k].imag, c=U, cmap="viridis", s=22, zorder=2)
    fig.colorbar(sc, ax=plane, label="forward speed U (m/s)")
    plane.axvline(0.0, color="0.5", lw=0.8)
    plane.axhline(0.0, color="0.5", lw=0.8)
    plane.set_xlabel("real part (1/s)")
    plane.set_ylabel("imaginary part (rad/s)")
    plane.grid(True, lw=0.3)
    if np.allclose(values, values[0], rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(values))))):
        for v in values[0]:
            text = f"{v.real + 0.0:.3g} {'-' if v.imag < 0 else '+'} {abs(v.imag):.3g}j"
            plane.annotate(text, (v.real, v.imag), xytext=(8, 0),
                           textcoords="offset points", va="center", fontsize=8)
        plane.text(0.5, 0.62, f"the same eigenvalues at all {len(U)} speeds,\nU = {U[0]:g} to {U[-1]:g} m/s",
                   transform=plane.transAxes, ha="center", fontsize=9,
                   bbox={"fc": "white", "ec": "0.7", "lw": 0.5})
    for k, style in zip(range(values.shape[1]), ("-", "--")):
        parts.plot(U, values[:, k].real, color="tab:blue", ls=style, marker=".",
                   label="real parts" if k == 0 else None)
    parts.plot(U, np.max(np.abs(values.imag), axis=1), color="tab:orange", marker=".", label="|imaginary part|")
    parts.axhline(0.0, color="0.5", lw=0.8)
    parts.set_xlabel("forward speed U (m/s)")
    parts.set_ylabel("eigenvalues (1/s)")
    parts.grid(True, lw=0.3)
    parts.legend(fontsize=8)
    fig.suptitle(title or "Roll zero dynamics: eigenvalues of A(U)")
    return fig


def sweep_figure(rows: Sequence[Mapping[str, object]], factors: Sequence[str], *,
                 response: str = "total_sae", label: str = "total SAE (m, rad)", title: str = "") -> Figure:
    """Statistics per combination of a sweep (rows of :func:`~auv_cosim.studies.sweep.statistics`):
    the mean with +/- one standard deviation as a bar and the range (min to max) as a thin line."""
    fig = _figure((max(6.0, 0.9 * len(rows) + 2.5), 4.8))
    ax = fig.add_subplot()
    x = np.arange(len(rows))
    mean = np.array([float(r[f"{response}_mean"]) if r[f"{response}_mean"] is not None else np.nan for r in rows])
    std = np.array([float(r[f"{response}_std"] or 0.0) for r in rows])
    lo = np.array([float(r[f"{response}_min"]) if r[f"{response}_min"] is not None else np.nan for r in rows])
    hi = np.array([float(r[f"{response}_max"]) if r[f"{response}_max"] is not None else np.nan for r in rows])
    ax.vlines(x, lo, hi, color="0.4", lw=1.0, label="min to max")
    ax.errorbar(x, mean, yerr=std, fmt="o", color="tab:blue", ecolor="tab:blue", elinewidth=4, alpha=0.8,
                capsize=0, label="mean +/- std")
    ax.set_xticks(x, ["\n".join(f"{f}={r[f]}" for f in factors) or "base" for r in rows], fontsize=8)
    ax.set_xlim(-0.5, len(rows) - 0.5)
    finite = np.concatenate([lo[np.isfinite(lo)], hi[np.isfinite(hi)]])
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
        ax.set_yscale("log")
    ax.set_ylabel(label)
    ax.grid(True, lw=0.3, axis="y")
    ax.legend(fontsize=8)
    counts = [int(r["runs"]) for r in rows]
    ax.set_title(title or f"Sweep: {label} per combination ({min(counts)}-{max(counts)} runs each)"
                 if len(set(counts)) > 1 else title or f"Sweep: {label} per combination ({counts[0]} runs each)")
    return fig


# --------------------------------------------------------------------------- files

def plot_errors(runs: Mapping[str, TimeSeries], path: Path, title: str = "", **options) -> Path:
    """:func:`errors_figure` written to ``path`` (its suffix chooses the format)."""
    return save_figure(errors_figure(runs, title, **options), path)


def plot_path_3d(runs: Mapping[str, TimeSeries], path: Path, title: str = "", **options) -> Path:
    """:func:`path_figure` written to ``path``."""
    return save_figure(path_figure(runs, title, **options), path)


def plot_commands(runs: Mapping[str, TimeSeries], path: Path, title: str = "", **options) -> Path:
    """:func:`actuators_figure` written to ``path``."""
    return save_figure(actuators_figure(runs, title, **options), path)


def plot_roll_locus(locus: Sequence[RollEigenvalues], path: Path, title: str = "") -> Path:
    """:func:`roll_locus_figure` written to ``path``."""
    return save_figure(roll_locus_figure(locus, title), path)


def plot_sweep(rows: Sequence[Mapping[str, object]], factors: Sequence[str], path: Path, **options) -> Path:
    """:func:`sweep_figure` written to ``path``."""
    return save_figure(sweep_figure(rows, factors, **options), path)


__all__ = ["FORMATS", "DPI", "PlotError", "plot_format", "save_figure", "run_colors", "break_wraps",
           "errors_figure", "path_figure", "actuators_figure", "roll_locus_figure", "sweep_figure",
           "plot_errors", "plot_path_3d", "plot_commands", "plot_roll_locus", "plot_sweep"]
