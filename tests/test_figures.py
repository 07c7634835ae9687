"""The figures, checked through matplotlib's objects (not by looking at pictures)."""
import math

import numpy as np
import pytest
from matplotlib.patches import Rectangle

from auv_cosim.models.parameters import load_vehicle
from auv_cosim.models.roll import PAPER_BUOYANCY_EXCESS_MASS, roll_report
from auv_cosim.engine.timeseries import Signal, TimeSeries
from auv_cosim.report.metrics import diverged, tracking_errors, window_bounds
from auv_cosim.report.plots import (FORMATS, PlotError, actuators_figure, break_wraps, errors_figure,
                                    path_figure, plot_errors, roll_locus_figure, save_figure)

DOFS = ("x", "y", "z", "phi", "theta", "psi")
ANGLES = ("phi", "theta", "psi")
_NAMES = ["time", *[f"eta.{d}" for d in DOFS], *[f"path.{c}" for c in "xyz"], "ref.theta", "ref.psi",
          "ref_dot.x", *[f"{k}.{a}" for k in ("act", "cmd") for a in ("thrust", "stern", "rudder")]]


def synthetic(t, errors, ref_speed, path=None, actuators=None):
    """A record whose tracking errors (m, rad) are exactly ``errors``: the path point (or
    ``path``) minus the position, 0 minus roll, reference (0) minus attitude."""
    n = len(t)
    columns = {name: np.zeros(n) for name in _NAMES}
    columns["time"], columns["ref_dot.x"] = t, ref_speed
    for c in "xyz":
        columns[f"path.{c}"] = np.zeros(n) if path is None else path[c]
        columns[f"eta.{c}"] = columns[f"path.{c}"] - errors.get(c, 0.0)
    for d in ANGLES:
        columns[f"eta.{d}"] = -np.asarray(errors.get(d, np.zeros(n)))
    columns.update(actuators or {})
    series = TimeSeries([Signal(name, "") for name in _NAMES], n)
    for k in range(n):
        series.append(np.array([columns[name][k] if np.ndim(columns[name]) else columns[name] for name in _NAMES]))
    return series


@pytest.fixture(scope="module")
def ramp():
    """100 s: a 10 s speed ramp, cruise at 1.5 m/s to 90 s, ramp down."""
    t = np.round(np.arange(0, 100.01, 0.1), 10)
    return t, np.clip(np.minimum(t, 100 - t) * 0.15, 0, 1.5)


def _axes_by_dof(fig):
    """The error panels by DOF, from their labels ("surge x error (m)" -> "x")."""
    return {ax.get_ylabel().split(" error")[0].split()[-1]: ax for ax in fig.axes if " error (" in ax.get_ylabel()}


def test_each_panel_is_scaled_to_the_runs_own_errors(ramp):
    t, speed = ramp
    errors = {"x": 0.02 * np.sin(t), "y": 0.3 * np.sin(0.1 * t), "z": -1.5 + 0 * t, "phi": 0 * t,
              "theta": math.radians(3) * np.sin(0.5 * t), "psi": math.radians(0.5) * np.cos(t)}
    fig = errors_figure({"MBC": synthetic(t, errors, speed)})
    panels = _axes_by_dof(fig)
    assert set(panels) == set(DOFS)
    for dof, e in errors.items():
        shown = np.degrees(e) if dof in ANGLES else e
        lo, hi = panels[dof].get_ylim()
        assert lo <= shown.min() and shown.max() <= hi, dof
        # the scale follows the data: not the +/-2 m or +/-5 deg band, not wider than a margin
        limit = 2.0 if dof in "xyz" else 10.0 if dof == "phi" else 5.0  # roll: the project's limit
        span = max(shown.max() - shown.min(), 0.02 * limit * 2)
        assert hi - lo <= 1.3 * span, (dof, lo, hi)


def test_angle_errors_are_wrapped_and_no_segment_crosses_a_wrap(ramp):
    t, speed = ramp
    turning = (0.2 * t) % (2 * math.pi)                      # the vehicle turns round and round
    errors = {d: turning for d in ANGLES}
    fig = errors_figure({"SMC": synthetic(t, errors, speed)})
    for dof, ax in _axes_by_dof(fig).items():
        if dof not in ANGLES:
            continue
        y = ax.get_lines()[0].get_ydata()
        finite = y[np.isfinite(y)]
        assert finite.min() > -180.0 and finite.max() <= 180.0
        steps = np.abs(np.diff(y))
        assert np.nanmax(steps) < 180.0, dof                  # no vertical line across +/-180 deg
        assert np.isnan(y).sum() >= 3                         # the line is broken at the wraps
    t2, y2 = break_wraps(np.array([0.0, 1.0, 2.0, 3.0]), np.array([170.0, 179.0, -178.0, -170.0]))
    assert np.isnan(y2[2]) and np.isnan(t2[2]) and len(y2) == 5


def test_the_evaluation_window_is_shaded_and_the_limit_bands_are_in_the_legend(ramp):
    t, speed = ramp
    series = synthetic(t, {"x": 0.1 * np.sin(t)}, speed)
    window = window_bounds(series)
    assert window == pytest.approx((6.7, 93.3))            # reference speed >= 1 m/s
    for given in (None, (20.0, 60.0)):
        fig = errors_figure({"MBC": series}, window=given)
        expected = window if given is None else given
        for ax in _axes_by_dof(fig).values():
            shaded = [p for p in ax.patches if isinstance(p, Rectangle) and "evaluation window" in p.get_label()]
            assert len(shaded) == 1
            x0, x1 = shaded[0].get_x(), shaded[0].get_x() + shaded[0].get_width()
            assert (x0, x1) == pytest.approx(expected)
        labels = [text.get_text() for text in fig.legends[0].get_texts()]
        assert any("Table 2 limit +/-2 m" in label for label in labels)
        assert any("Table 2 limit +/-5 deg" in label for label in labels)
        assert any("evaluation window" in label for label in labels)
    # the band is drawn where the limit is: beyond +/-2 m in the position panels
    fig = errors_figure({"MBC": synthetic(t, {"x": 3.0 * np.sin(t)}, speed)})
    bands = [p for p in _axes_by_dof(fig)["x"].patches if "Table 2" in p.get_label()]
    edges = sorted(round(v, 9) for p in bands for v in (p.get_y(), p.get_y() + p.get_height()) if abs(v) <= 2.0)
    assert edges == [-2.0, 2.0]


def test_the_roll_panel_shades_the_projects_roll_limit_not_table_2(ramp):
    t, speed = ramp
    fig = errors_figure({"MBC": synthetic(t, {"phi": math.radians(12.0) * np.sin(t)}, speed)})
    roll = _axes_by_dof(fig)["phi"]
    bands = [p for p in roll.patches if "beyond" in p.get_label()]
    assert bands and all("roll limit" in p.get_label() and "Table 2" not in p.get_label() for p in bands)
    edges = sorted(round(v, 9) for p in bands for v in (p.get_y(), p.get_y() + p.get_height()) if abs(v) <= 10.0)
    assert edges == [-10.0, 10.0]
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert any("roll limit +/-10 deg" in label for label in labels)
    pitch = [p.get_label() for p in _axes_by_dof(fig)["theta"].patches if "beyond" in p.get_label()]
    assert pitch and all("Table 2 limit +/-5 deg" in label for label in pitch)


def test_a_diverged_run_does_not_flatten_the_others(fig4_runs):
    # fig4 with the paper's gains: the PID diverges in this plant (README), the MBC tracks
    runs = {name.upper(): result.series for name, result in fig4_runs.items()}
    gone = {label: diverged(tracking_errors(s)) for label, s in runs.items()}
    assert gone["PID"] and not gone["MBC"]
    fig = errors_figure(runs)
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert "MBC" in labels and any(label.startswith("PID (diverged") for label in labels)
    kept = [label for label in runs if not gone[label]]
    for dof, ax in _axes_by_dof(fig).items():
        scale = 180 / math.pi if dof in ANGLES else 1.0
        shown = np.concatenate([scale * tracking_errors(runs[label])[dof] for label in kept])
        lo, hi = ax.get_ylim()
        assert lo <= shown.min() and shown.max() <= hi
        smallest = 0.08 if dof in "xyz" else 0.4 if dof == "phi" else 0.2  # 2 % of +/- the limit (roll: 10 deg)
        assert hi - lo <= 1.3 * max(shown.max() - shown.min(), smallest), dof
        pid = next(line for line in ax.get_lines() if line.get_label().startswith("PID"))
        y = pid.get_ydata()
        # drawn until it leaves the scale: every point inside but the last
        assert np.all((y[:-1] >= lo) & (y[:-1] <= hi)) and not lo <= y[-1] <= hi, dof
        assert pid.get_linestyle() == "--"
        marks = [line for line in ax.get_lines() if line.get_marker() in ("^", "v") and not line.get_clip_on()]
        assert marks, f"{dof}: no mark where a diverged run leaves the scale"


def test_path_views_have_equal_scales_and_start_and_end_markers(fig4_runs):
    runs = {"MBC": fig4_runs["mbc"].series, "PID": fig4_runs["pid"].series}
    fig = path_figure(runs)
    ax3 = next(ax for ax in fig.axes if ax.name == "3d")
    flat = [ax for ax in fig.axes if ax.name != "3d"]
    assert [ax.get_title() for ax in flat] == ["plan (x-y)", "elevation (x-z)"]
    for ax in flat:
        assert ax.get_aspect() == 1.0                       # one metre is one metre on both axes
    limits = np.array([ax3.get_xlim3d(), ax3.get_ylim3d(), ax3.get_zlim3d()])
    ranges = np.abs(limits[:, 1] - limits[:, 0])
    np.testing.assert_allclose(ax3.get_box_aspect() / ax3.get_box_aspect()[0], ranges / ranges[0], rtol=1e-9)
    mbc = runs["MBC"]
    start, end = (mbc["eta.x"][0], mbc["eta.y"][0]), (mbc["eta.x"][-1], mbc["eta.y"][-1])
    plan = flat[0]
    markers = {line.get_marker(): (line.get_xdata()[0], line.get_ydata()[0])
               for line in plan.get_lines() if line.get_color() == "tab:blue" and line.get_marker() in ("o", "s")}
    assert markers["o"] == pytest.approx(start) and markers["s"] == pytest.approx(end)
    assert sum(line.get_marker() in ("o", "s") for line in ax3.get_lines()) >= 2
    # the desired path is drawn wide and under the runs, so that the MBC on it stays visible
    desired = next(line for line in plan.get_lines() if line.get_linewidth() > 2)
    run_line = next(line for line in plan.get_lines() if line.get_color() == "tab:blue" and line.get_marker() in
                    ("None", "", None))
    assert desired.get_zorder() < run_line.get_zorder()
    # the PID diverges: the views frame the desired path and the MBC, the PID is clipped
    assert plan.get_ylim()[0] - plan.get_ylim()[1] < 40.0
    legend = [text.get_text() for text in fig.legends[0].get_texts()]
    assert {"desired", "MBC", "PID (diverged)", "start", "end"} <= set(legend)


def test_actuators_show_command_and_actual_with_the_limits(ramp):
    t, speed = ramp
    lag = {"cmd.thrust": 900 * np.sin(0.2 * t), "act.thrust": 900 * np.sin(0.2 * t - 0.3),
           "cmd.stern": 0.3 * np.sign(np.sin(t)), "act.stern": 0.3 * np.sin(t),
           "cmd.rudder": 0.05 + 0 * t, "act.rudder": 0.04 + 0 * t}
    limits = {"thrust": 1000.0, "stern": math.radians(25), "rudder": math.radians(25)}
    fig = actuators_figure({"MBC": synthetic(t, {}, speed, actuators=lag)}, limits=limits)
    axes = fig.axes[:3]
    for ax, name, scale in zip(axes, ("thrust", "stern", "rudder"), (1.0, 180 / math.pi, 180 / math.pi)):
        lines = {line.get_label(): line for line in ax.get_lines()}
        np.testing.assert_allclose(lines["MBC command"].get_ydata(), scale * lag[f"cmd.{name}"])
        np.testing.assert_allclose(lines["MBC actual"].get_ydata(), scale * lag[f"act.{name}"])
        levels = sorted(line.get_ydata()[0] for line in ax.get_lines() if line.get_label() == "saturation limit")
        expected = scale * limits[name]
        assert levels == pytest.approx([-expected, expected])
        lo, hi = ax.get_ylim()
        assert lo < -expected and expected < hi                # the limits are in view
    legend = [text.get_text() for text in fig.legends[0].get_texts()]
    assert {"MBC actual", "MBC command", "saturation limit"} <= set(legend)


def test_roll_locus_shows_speeds_even_where_the_eigenvalues_do_not_move():
    remus = roll_locus_figure(roll_report(load_vehicle("remus100"))[1])
    plane, parts = remus.axes[:2]                              # complex plane, parts against speed
    assert any("the same eigenvalues at all 16 speeds" in text.get_text() for text in plane.texts)
    assert any("4.87j" in text.get_text() for text in plane.texts)
    curves = [line for line in parts.get_lines() if len(line.get_xdata()) == 16]
    assert len(curves) == 3                                    # two real parts, the imaginary part
    for line in curves:
        assert line.get_xdata()[0] == 0.0 and line.get_xdata()[-1] == pytest.approx(1.5)
    flatfish = roll_locus_figure(roll_report(load_vehicle("flatfish").with_buoyancy_excess(
        PAPER_BUOYANCY_EXCESS_MASS))[1])
    assert not any("the same eigenvalues" in text.get_text() for text in flatfish.axes[0].texts)
    real = flatfish.axes[1].get_lines()[0].get_ydata()
    assert real[0] == pytest.approx(0.0, abs=1e-12) and real[-1] < -2.0   # Fig. 3: moves left with speed


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_every_figure_format_is_written_and_the_same_data_give_the_same_file(tmp_path, ramp, fmt, magic):
    assert fmt in FORMATS
    t, speed = ramp
    runs = {"MBC": synthetic(t, {"x": 0.1 * np.sin(t)}, speed)}
    first = plot_errors(runs, tmp_path / f"a.{fmt}").read_bytes()
    second = plot_errors(runs, tmp_path / f"b.{fmt}").read_bytes()
    assert first.startswith(magic) and first == second


def test_an_unknown_figure_format_is_refused(tmp_path):
    from matplotlib.figure import Figure
    with pytest.raises(PlotError, match=r"errors.gif: a figure file must end in .png, .svg, .pdf"):
        save_figure(Figure(), tmp_path / "errors.gif")


def test_main_effects_show_the_gain_values_and_name_the_run():
    from auv_cosim.studies.taguchi import analyze, design, main_effects_figure
    levels = design("L9", 3)
    responses = [1.0 + row[0] + 0.1 * row[1] for row in levels]
    analysis = analyze(levels, responses, goal="smaller", factor_names=["kp", "kd", "ki"])
    fig = main_effects_figure(analysis, level_values={"kp": (150, 200, 250), "kd": (250, 500, 750),
                                                      "ki": (0.05, 0.1, 0.15)},
                              level_label={"kp": "K_P.x, K_P.theta, K_P.psi"}, title="Main effects: fig4, PID")
    kp = fig.axes[0]
    assert [tick.get_text() for tick in kp.get_xticklabels()] == ["150", "200", "250"]
    assert list(kp.get_lines()[0].get_xdata()) == [150, 200, 250]
    assert kp.get_xlabel() == "K_P.x, K_P.theta, K_P.psi"
    assert [tick.get_text() for tick in fig.axes[2].get_xticklabels()] == ["0.05", "0.1", "0.15"]
    assert fig.get_suptitle().startswith("Main effects: fig4, PID")
