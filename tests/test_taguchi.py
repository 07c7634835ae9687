"""Taguchi robust design (design §8): arrays, S/N ratios and the paper's Tables 4-7.

The data files are transcriptions of the paper (Annexure A.2):

* ``data/table4_mbc.csv`` -- Table 4: the L25 level numbers of K_P/K_D and the SAE as printed.
* ``data/table6_pid.csv`` -- Table 6: kp, kd, ki as LEVEL numbers (150/200/250, 250/500/750,
  0.05/0.1/0.15 -> 1/2/3) and the SAE as printed. The unassigned "Error" column of the L9 is
  left out: Table 7 analyses kp, kd, ki only, and every non-response CSV column is a factor.
  The "Error" column is checked against the generated L9 below (``TABLE6_PHYSICAL``).

The paper's S/N equals 50 - 20 log10(SAE) (eq. 35 + 50 dB), so our level sums plus
(runs per level) x 50 dB must equal Tables 5 and 7. Every entry reproduces to 0.02 dB
(measured largest differences: 0.005 dB in Table 5, 0.005 dB in Table 7).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.studies.taguchi import (
    PAPER_SN_OFFSET_DB,
    TaguchiAnalysis,
    TaguchiError,
    analyze,
    analyze_csv,
    design,
    gf_orthogonal_array,
    is_orthogonal,
    main_effects_plot,
    orthogonal_array,
    predicted_response_smaller,
    predicted_sn,
    read_design_csv,
    sn_larger,
    sn_nominal,
    sn_smaller,
)

DATA = Path(__file__).parent / "data"
TABLE4 = DATA / "table4_mbc.csv"
TABLE6 = DATA / "table6_pid.csv"

# Table 4, last column: the paper's printed S/N ratio (dB) of runs 1..25.
TABLE4_SN = [4.51, 6.66, 7.41, 8.04, 8.45, 8.10, 10.40, 11.51, 9.08, 11.66, 9.80, 11.88, 13.26,
             12.19, 10.34, 10.82, 9.76, 12.29, 14.48, 14.46, 11.49, 0.06, 11.00, 14.11, 13.93]

# Table 5: sum of S/N per level (dB), levels 1..5.
TABLE5 = {
    "KPx": [35.07, 50.75, 57.47, 61.81, 50.59],
    "KPpitch": [44.72, 38.76, 55.47, 57.90, 58.84],
    "KPyaw": [44.69, 53.17, 56.17, 43.85, 57.81],
    "KDx": [42.74, 53.68, 53.60, 53.11, 52.56],
    "KDpitch": [56.58, 53.48, 39.68, 53.45, 52.50],
    "KDyaw": [54.45, 40.39, 53.04, 52.86, 54.94],
}
TABLE5_TOTAL = 255.69

# Table 6 as printed: kp, kd, ki (physical values), "Error" (level), SAE, S/N (dB).
TABLE6_PHYSICAL = [
    (150, 250, 0.05, 1, 83.0708, 11.61103),
    (150, 500, 0.1, 2, 84.4922, 11.46367),
    (150, 750, 0.15, 3, 95.8676, 10.36656),
    (200, 250, 0.1, 3, 69.2658, 13.18962),
    (200, 500, 0.15, 1, 68.8422, 13.24291),
    (200, 750, 0.05, 2, 79.6242, 11.9791),
    (250, 250, 0.15, 2, 63.2466, 13.97926),
    (250, 500, 0.05, 3, 60.9964, 14.29392),
    (250, 750, 0.1, 1, 66.9156, 13.48945),
]
KP_LEVELS = (150, 200, 250)
KD_LEVELS = (250, 500, 750)
KI_LEVELS = (0.05, 0.1, 0.15)

# Table 7: sum of S/N per level (dB), levels 1..3.
TABLE7 = {
    "kp": [33.44, 38.41, 41.76],
    "kd": [38.78, 39.0, 35.84],
    "ki": [37.88, 38.14, 37.59],
}

# Gain values of the levels (Annexure A.2).
P_GAINS = (4, 8, 12, 16, 20)
D_GAINS = (2, 4, 6, 8, 10)

TOL_DB = 0.02


def _table6_levels() -> np.ndarray:
    return np.array([[KP_LEVELS.index(kp) + 1, KD_LEVELS.index(kd) + 1, KI_LEVELS.index(ki) + 1, err]
                     for kp, kd, ki, err, _, _ in TABLE6_PHYSICAL])


def _write(tmp_path: Path, text: str, name: str = "design.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- arrays


@pytest.mark.parametrize("name, shape", [("L9", (9, 4)), ("L25", (25, 6))])
def test_arrays_have_the_right_shape_levels_and_are_orthogonal(name: str, shape: tuple[int, int]) -> None:
    array = orthogonal_array(name)
    assert array.shape == shape
    p = int(round(math.sqrt(shape[0])))
    for j in range(shape[1]):
        assert sorted(set(array[:, j].tolist())) == list(range(1, p + 1))
    assert is_orthogonal(array)


@pytest.mark.parametrize("p", [2, 3, 5, 7])
@pytest.mark.parametrize("convention", ["taguchi", "power"])
def test_gf_construction_is_orthogonal_for_other_primes(p: int, convention: str) -> None:
    array = gf_orthogonal_array(p, convention)
    assert array.shape == (p * p, p + 1)
    assert is_orthogonal(array)


def test_broken_arrays_are_not_orthogonal() -> None:
    broken = orthogonal_array("L9").copy()
    broken[4, 2] = broken[5, 2]  # one cell changed: column 3 unbalanced
    assert not is_orthogonal(broken)
    # Balanced columns but a repeated column: only the pairs (l, l) occur.
    l25 = orthogonal_array("L25")
    assert not is_orthogonal(np.column_stack([l25[:, 0], l25[:, 0]]))
    # Two runs swapped in one column only: still balanced, pairs no longer uniform.
    swapped = l25.copy()
    swapped[[0, 1], 3] = swapped[[1, 0], 3]
    assert not is_orthogonal(swapped)
    assert is_orthogonal(l25[:, :1])
    assert not is_orthogonal(np.array([[1], [1], [2]]))


def test_l25_equals_the_papers_table4_design() -> None:
    _, levels, _ = read_design_csv(TABLE4)
    np.testing.assert_array_equal(orthogonal_array("L25"), levels)
    np.testing.assert_array_equal(design("L25", 6), levels)


def test_l9_equals_the_papers_table6_design() -> None:
    np.testing.assert_array_equal(orthogonal_array("L9"), _table6_levels())
    _, levels, _ = read_design_csv(TABLE6)
    np.testing.assert_array_equal(design("L9", 3), levels)
    np.testing.assert_array_equal(levels, _table6_levels()[:, :3])


def test_design_takes_the_first_columns_and_rejects_too_many_factors() -> None:
    np.testing.assert_array_equal(design("L25", 2), orthogonal_array("L25")[:, :2])
    with pytest.raises(TaguchiError, match="L9.*n_factors = 5"):
        design("L9", 5)
    with pytest.raises(TaguchiError, match="n_factors = 0"):
        design("L25", 0)
    with pytest.raises(TaguchiError, match="L16"):
        orthogonal_array("L16")
    with pytest.raises(TaguchiError, match="prime"):
        gf_orthogonal_array(4)


# --------------------------------------------------------------------------- S/N ratios


def test_sn_ratios_on_hand_computed_examples() -> None:
    # eq. 35: -10 log10((1 + 9) / 2) = -10 log10(5)
    assert sn_smaller([1.0, 3.0]) == pytest.approx(-6.98970004, abs=1e-8)
    assert sn_smaller(10.0) == pytest.approx(-20.0)
    # eq. 36: -10 log10((1 + 1/4) / 2) = -10 log10(0.625)
    assert sn_larger([1.0, 2.0]) == pytest.approx(2.04119983, abs=1e-8)
    assert sn_larger(10.0) == pytest.approx(20.0)
    # eq. 37 as printed: -10 log10((1 + 4) / 4) = -10 log10(1.25); no 1/n
    assert sn_nominal([1.0, 2.0], target=2.0) == pytest.approx(-0.96910013, abs=1e-8)
    assert sn_nominal([2.0, 2.0], target=2.0) == pytest.approx(-10 * math.log10(2.0))
    assert sn_nominal(5.0, target=5.0) == pytest.approx(0.0)


def test_sn_rejects_undefined_logs_and_names_the_run() -> None:
    with pytest.raises(TaguchiError, match="run 3"):
        sn_smaller([float("nan")], run=3)
    with pytest.raises(TaguchiError, match="run 4"):
        sn_smaller([0.0, 0.0], run=4)
    with pytest.raises(TaguchiError, match="run 2"):
        sn_larger([1.0, 0.0], run=2)
    with pytest.raises(TaguchiError, match="target"):
        sn_nominal([1.0], target=0.0)
    with pytest.raises(TaguchiError, match="run 22"):
        analyze(orthogonal_array("L25"), [1.0] * 21 + [0.0] + [1.0] * 3, goal="larger")


def test_papers_table4_and_table6_sn_is_50_minus_20_log10_sae() -> None:
    _, _, sae = read_design_csv(TABLE4)
    ours = np.array([sn_smaller(y) for y in sae])
    np.testing.assert_allclose(ours + PAPER_SN_OFFSET_DB, TABLE4_SN, atol=0.01)
    assert ours[0] + PAPER_SN_OFFSET_DB == pytest.approx(4.51, abs=0.01)   # run 1, SAE 188.11
    assert ours[21] + PAPER_SN_OFFSET_DB == pytest.approx(0.06, abs=0.01)  # run 22, SAE 314
    for *_, y, sn in TABLE6_PHYSICAL:
        assert sn_smaller(y) + PAPER_SN_OFFSET_DB == pytest.approx(sn, abs=1e-4)


# --------------------------------------------------------------------------- Tables 5 and 7


def test_table4_level_sums_reproduce_table5() -> None:
    result = analyze_csv(TABLE4)
    assert result.factor_names == tuple(TABLE5)
    offset = 5 * PAPER_SN_OFFSET_DB  # 5 runs per level x 50 dB = 250 dB
    for factor, expected in TABLE5.items():
        got = np.array(result.level_sums[factor]) + offset
        # No exception needed: every entry reproduces (largest |difference| measured 0.005 dB).
        np.testing.assert_allclose(got, expected, atol=TOL_DB, err_msg=factor)
        assert sum(got) == pytest.approx(TABLE5_TOTAL, abs=TOL_DB)
        np.testing.assert_allclose(result.level_means[factor], np.array(result.level_sums[factor]) / 5)


def test_table4_best_levels_are_the_papers_gains() -> None:
    result = analyze_csv(TABLE4, response="SAE")
    assert result.best_levels == {"KPx": 4, "KPpitch": 5, "KPyaw": 5, "KDx": 2, "KDpitch": 1, "KDyaw": 5}
    kp = [P_GAINS[result.best_levels[f] - 1] for f in ("KPx", "KPpitch", "KPyaw")]
    kd = [D_GAINS[result.best_levels[f] - 1] for f in ("KDx", "KDpitch", "KDyaw")]
    assert kp == [16, 20, 20]   # K_P = diag(16, 20, 20)
    assert kd == [4, 2, 10]     # K_D = diag(4, 2, 10)


def test_table6_level_sums_reproduce_table7_and_best_levels() -> None:
    result = analyze_csv(TABLE6)
    assert result.factor_names == ("kp", "kd", "ki")
    offset = 3 * PAPER_SN_OFFSET_DB  # 3 runs per level x 50 dB = 150 dB
    for factor, expected in TABLE7.items():
        # No exception needed: every entry reproduces (largest |difference| measured 0.005 dB).
        np.testing.assert_allclose(np.array(result.level_sums[factor]) + offset, expected,
                                   atol=TOL_DB, err_msg=factor)
    assert result.best_levels == {"kp": 3, "kd": 2, "ki": 2}
    gains = (KP_LEVELS[result.best_levels["kp"] - 1], KD_LEVELS[result.best_levels["kd"] - 1],
             KI_LEVELS[result.best_levels["ki"] - 1])
    assert gains == (250, 500, 0.1)


def test_analysis_of_the_full_table6_design_with_the_error_column() -> None:
    levels = _table6_levels()
    sae = [row[4] for row in TABLE6_PHYSICAL]
    result = analyze(levels, sae, factor_names=["kp", "kd", "ki", "Error"])
    assert result.best_levels["kp"] == 3 and set(result.best_levels) == {"kp", "kd", "ki", "Error"}
    assert sum(result.level_sums["Error"]) == pytest.approx(sum(result.sn))


# --------------------------------------------------------------------------- prediction, dict


def test_predicted_sn_is_exact_for_an_additive_response() -> None:
    levels = design("L9", 2)
    grand, eff_a, eff_b = 10.0, [-2.0, 0.5, 1.5], [1.0, -3.0, 2.0]
    sn_true = [grand + eff_a[a - 1] + eff_b[b - 1] for a, b in levels]
    y = [predicted_response_smaller(s) for s in sn_true]
    result = analyze(levels, y, factor_names=["A", "B"])
    np.testing.assert_allclose(result.sn, sn_true, atol=1e-12)
    assert result.best_levels == {"A": 3, "B": 3}
    assert predicted_sn(result) == pytest.approx(grand + 1.5 + 2.0)
    assert predicted_response_smaller(predicted_sn(result)) == pytest.approx(10 ** (-13.5 / 20))
    assert sn_smaller(predicted_response_smaller(7.3)) == pytest.approx(7.3)


def test_repeated_responses_and_larger_and_nominal_goals() -> None:
    levels = design("L9", 3)
    reps = [[1.0 + 0.1 * i, 1.2 + 0.1 * i] for i in range(9)]
    larger = analyze(levels, reps, goal="larger")
    assert larger.sn[0] == pytest.approx(sn_larger([1.0, 1.2]))
    assert larger.factor_names == ("F1", "F2", "F3")
    nominal = analyze(levels, reps, goal="nominal", target=1.5)
    assert nominal.sn[8] == pytest.approx(sn_nominal([1.8, 2.0], 1.5))
    with pytest.raises(TaguchiError, match="target"):
        analyze(levels, reps, goal="nominal")
    with pytest.raises(TaguchiError, match="median"):
        analyze(levels, reps, goal="median")


def test_to_dict_is_json_ready() -> None:
    result = analyze_csv(TABLE6)
    assert isinstance(result, TaguchiAnalysis)
    d = json.loads(json.dumps(result.to_dict()))
    assert set(d) == {"goal", "sn", "level_sums", "level_means", "best_levels"}
    assert d["goal"] == "smaller"
    assert len(d["sn"]) == 9
    assert d["best_levels"] == {"kp": 3, "kd": 2, "ki": 2}
    assert d["level_sums"]["kd"] == pytest.approx(list(result.level_sums["kd"]))


def test_analyze_rejects_bad_designs() -> None:
    with pytest.raises(TaguchiError, match="'B'.*level 2"):
        analyze([[1, 1], [2, 3], [1, 3], [2, 1]], [1.0, 2.0, 3.0, 4.0], factor_names=["A", "B"])
    with pytest.raises(TaguchiError, match="3 entries for 4 runs"):
        analyze([[1], [2], [1], [2]], [1.0, 2.0, 3.0])
    with pytest.raises(TaguchiError, match="not an integer"):
        analyze([[1.5], [2.0]], [1.0, 2.0])
    with pytest.raises(TaguchiError, match="'A'.*level 0"):
        analyze([[0], [1]], [1.0, 2.0], factor_names=["A"])


# --------------------------------------------------------------------------- CSV errors


def test_csv_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.csv"
    with pytest.raises(TaguchiError, match="nope.csv"):
        read_design_csv(path)


def test_csv_non_integer_level_names_column_and_row(tmp_path: Path) -> None:
    path = _write(tmp_path, "kp,kd,SAE\n1,1,10\n1,2.5,11\n")
    with pytest.raises(TaguchiError, match=r"design\.csv.*'kd'.*row 2.*2\.5"):
        read_design_csv(path)
    path = _write(tmp_path, "kp,kd,SAE\n1,1,10\nhigh,2,11\n", "word.csv")
    with pytest.raises(TaguchiError, match=r"'kp'.*row 2.*'high'"):
        analyze_csv(path)


def test_csv_level_below_one(tmp_path: Path) -> None:
    path = _write(tmp_path, "kp,kd,SAE\n0,1,10\n1,2,11\n")
    with pytest.raises(TaguchiError, match=r"'kp'.*row 1.*below 1"):
        read_design_csv(path)


@pytest.mark.parametrize("bad", ["nan", "NaN", "", "-3", "0", "abc", "inf"])
def test_csv_bad_response_names_column_and_row(tmp_path: Path, bad: str) -> None:
    path = _write(tmp_path, f"kp,kd,SAE\n1,1,10\n1,2,11\n2,1,{bad}\n2,2,12\n")
    with pytest.raises(TaguchiError, match=r"'SAE'.*row 3"):
        read_design_csv(path)


def test_csv_unknown_response_column(tmp_path: Path) -> None:
    with pytest.raises(TaguchiError, match=r"'IAE'.*not found"):
        read_design_csv(TABLE4, response="IAE")
    with pytest.raises(TaguchiError, match=r"'IAE'"):
        analyze_csv(TABLE4, response="IAE")


def test_csv_empty_and_headers_only(tmp_path: Path) -> None:
    with pytest.raises(TaguchiError, match="empty"):
        read_design_csv(_write(tmp_path, ""))
    with pytest.raises(TaguchiError, match="no data rows"):
        read_design_csv(_write(tmp_path, "kp,SAE\n", "header.csv"))
    with pytest.raises(TaguchiError, match=r"row 2.*2 cells"):
        read_design_csv(_write(tmp_path, "kp,kd,SAE\n1,1,3\n1,2\n", "short.csv"))


def test_csv_named_response_column_makes_all_others_factors(tmp_path: Path) -> None:
    path = _write(tmp_path, "SAE,kp,note_level\n10,1,1\n12,2,2\n11,1,2\n13,2,1\n")
    names, levels, responses = read_design_csv(path, response="SAE")
    assert names == ("kp", "note_level")
    np.testing.assert_array_equal(levels, [[1, 1], [2, 2], [1, 2], [2, 1]])
    np.testing.assert_array_equal(responses, [10, 12, 11, 13])
    result = analyze_csv(path, response="SAE")
    assert result.best_levels["kp"] == 1


def test_analyze_csv_error_names_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "kp,SAE\n1,1\n3,2\n", "gap.csv")
    with pytest.raises(TaguchiError, match=r"gap\.csv.*'kp'.*level 2"):
        analyze_csv(path)


# --------------------------------------------------------------------------- plot


def test_main_effects_plot_writes_png_and_svg(tmp_path: Path) -> None:
    result = analyze_csv(TABLE4)
    png = main_effects_plot(result, tmp_path / "effects.png")
    data = png.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    svg = main_effects_plot(result, tmp_path / "effects.svg")
    assert b"<svg" in svg.read_bytes()[:2000]
    with pytest.raises(TaguchiError, match="suffix"):
        main_effects_plot(result, tmp_path / "effects.txt")
