"""The robustness envelope (auv_cosim.studies.envelope): grid, verdict and files."""
import dataclasses
import json
import math

import pytest

from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.studies.envelope import Cell, envelope, within_up_to, write_envelope


def _cell(config, speed, direction, within):
    return Cell(config, speed, direction, 0.0, 0.5, 0.01, within, False, "")


def test_the_envelope_is_the_largest_speed_within_limits_in_every_direction():
    cells = ([_cell("a", 0.0, d, True) for d in (0, 90)] + [_cell("a", 0.5, d, True) for d in (0, 90)]
             + [_cell("a", 1.0, 0, True), _cell("a", 1.0, 90, False)]
             + [_cell("b", 0.0, 0, False), _cell("b", 0.5, 0, True)])
    assert within_up_to(cells, "a") == 0.5
    assert within_up_to(cells, "b") is None  # a failure at a lower speed ends the envelope


def test_a_small_envelope_runs_through_the_fmus_and_writes_its_files(fmu_dir, tmp_path):
    short = {"duration": 90.0, "evaluate_from": 60.0}  # judged after the start transient
    configs = {"paper": dataclasses.replace(load_scenario("fig4"), **short),
               "recommended": dataclasses.replace(load_scenario("table2_guided"), **short)}
    cells = envelope(configs, fmu_dir, speeds=(0.0, 0.5), directions=(0.0, 90.0), workers=0)
    assert len(cells) == 2 * 2 * 2  # configurations x speeds x directions (still water run once, reported twice)
    beam = {c.config: c for c in cells if c.speed == 0.5 and c.direction == 90.0}
    # across the path the paper's configuration drifts with the water; the recommended one holds the path
    assert beam["paper"].max_cross > 10.0 * beam["recommended"].max_cross
    assert beam["recommended"].within and not beam["paper"].within
    still = [c for c in cells if c.speed == 0.0 and c.config == "paper"]
    assert still[0].max_cross == still[1].max_cross
    doc = write_envelope(cells, tmp_path, scenario="fig4")
    assert (tmp_path / "envelope.csv").read_text().count("\n") == len(cells) + 1
    assert json.loads((tmp_path / "envelope.json").read_text())["within_up_to_m_s"] == doc["within_up_to_m_s"]
    assert (tmp_path / "envelope.png").stat().st_size > 10_000
    assert all(c.max_attitude < math.pi for c in cells)


def test_bad_grids_are_refused():
    from auv_cosim.studies.sweep import SweepError
    with pytest.raises(SweepError, match="speeds"):
        envelope({"a": load_scenario("fig4")}, None, speeds=(-1.0,))
    with pytest.raises(SweepError, match="directions"):
        envelope({"a": load_scenario("fig4")}, None, directions=())
