"""The command line: output formats, and bad input as one line with exit code 2."""
import json
import subprocess
import sys

import pytest

from auv_cosim.cli import main


def test_roll_json_has_the_documented_shape(capsys):
    assert main(["roll", "--paper-values", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["A_U0"][0] == pytest.approx([0.0, -0.1955], abs=5e-5)
    assert report["A_U1.5"][0] == pytest.approx([-1.8566 * 1.5, -0.1955], abs=1e-4)
    assert report["stable"] is True
    assert report["eigenvalues"][0]["U"] == 0.0
    assert report["eigenvalues"][-1]["U"] == 1.5
    first = report["eigenvalues"][0]["values"]
    assert sorted(v[1] for v in first) == pytest.approx([-0.442, 0.442], abs=5e-4)
    assert all(len(v) == 2 for item in report["eigenvalues"] for v in item["values"])


def test_roll_text_and_plot(capsys, tmp_path):
    assert main(["roll", "--plot", str(tmp_path / "locus.png")]) == 0
    out = capsys.readouterr().out
    assert "marginally stable" in out and "asymptotically stable" in out
    assert (tmp_path / "locus.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, message", [
    (["roll", "--vehicle", "submarine"], "unknown vehicle 'submarine'"),
    (["roll", "--vehicle", "/nonexistent/v.toml"], "not found"),
    (["taguchi", "analyze", "/nonexistent.csv"], "nonexistent.csv"),
    (["taguchi", "analyze", "x.csv", "--goal", "nominal"], "--goal nominal needs --target"),
])
def test_bad_input_is_one_line_and_exit_code_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_parameter_file_through_the_installed_script(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\n")
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "roll", "--vehicle", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "not valid TOML" in proc.stderr and "Traceback" not in proc.stderr


def test_unknown_subcommand_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fly"])
    assert exc.value.code == 2


def test_taguchi_analyze_reproduces_the_paper_choice(capsys):
    from pathlib import Path
    table4 = Path(__file__).parent / "data" / "table4_mbc.csv"
    assert main(["taguchi", "analyze", str(table4), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["best_levels"] == {"KPx": 4, "KPpitch": 5, "KPyaw": 5, "KDx": 2, "KDpitch": 1, "KDyaw": 5}
