"""``auv-cosim validate PATH``: one FMU, a folder of FMUs, an exported OSP folder or an
.ssp; exit code 0 without problems, 1 with problems found, 2 for a path that cannot be
read as any of these (one line on stderr, no traceback)."""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from auv_cosim.cli import main
from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.interop.export import write_osp, write_ssp

SCENARIO = "fig13"  # String and Boolean parameters, parameters that differ from the start values


@pytest.fixture(scope="module")
def system():
    return load_scenario(SCENARIO).system()


@pytest.fixture(scope="module")
def exported(fmu_dir, system, tmp_path_factory):
    folder = tmp_path_factory.mktemp("exported")
    ssp = write_ssp(system, fmu_dir, folder / f"{SCENARIO}.ssp", name=SCENARIO, stop_time=10.0)
    write_osp(system, fmu_dir, folder / "osp")
    return ssp, folder / "osp"


def _validate(path, capsys) -> tuple[int, list[str], str]:
    code = main(["validate", str(path)])
    out, err = capsys.readouterr()
    return code, out.splitlines(), err


def _rezip(source: Path, target: Path, edit) -> Path:
    """A copy of a zip archive with ``edit(name, data)`` applied to each member (None drops it)."""
    with zipfile.ZipFile(source) as z, zipfile.ZipFile(target, "w") as out:
        for item in z.infolist():
            data = edit(item.filename, z.read(item.filename))
            if data is not None:
                out.writestr(item, data)
    return target


def _replace_in(member: str, old: bytes, new: bytes):
    def edit(name, data):
        if name != member:
            return data
        assert old in data, f"{old!r} not in {member}"
        return data.replace(old, new, 1)
    return edit


def _copy_tree(folder: Path, target: Path) -> Path:
    shutil.copytree(folder, target)
    return target


# --------------------------------------------------------------------------- clean

def test_a_folder_of_fmus_validates_each_fmu(fmu_dir, capsys):
    code, lines, err = _validate(fmu_dir, capsys)
    assert code == 0, lines
    assert lines == [f"{f.name}: no problems" for f in sorted(fmu_dir.glob("*.fmu"))]


def test_one_fmu(fmu_dir, capsys):
    code, lines, _ = _validate(fmu_dir / "Vehicle.fmu", capsys)
    assert (code, lines) == (0, ["Vehicle.fmu: no problems"])


def test_an_ssp_validates_the_ssd_the_system_and_each_fmu_inside(exported, system, capsys):
    code, lines, _ = _validate(exported[0], capsys)
    assert code == 0, lines
    fmus = sorted({c.fmu for c in system.components})
    assert lines == ["SystemStructure.ssd: no problems", "system (components, parameters, connections): no problems"] \
        + [f"resources/{f}.fmu: no problems" for f in fmus]


@pytest.mark.parametrize("given", ["folder", "structure file"])
def test_an_osp_folder_validates_its_structure_fmus_and_model_descriptions(exported, system, capsys, given):
    osp = exported[1]
    code, lines, _ = _validate(osp if given == "folder" else osp / "OspSystemStructure.xml", capsys)
    assert code == 0, lines
    fmus = [c.fmu for c in system.components]
    assert lines == ["OspSystemStructure.xml: no problems"] + [f"{f}.fmu: no problems" for f in fmus] \
        + [f"{f}_OspModelDescription.xml: no problems" for f in sorted(fmus)]


# --------------------------------------------------------------------------- unusable input: exit 2

def _text_file(tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    path.write_text("not an archive\n")
    return path


def _zip_without(tmp_path: Path, name: str, member: str = "hello.txt") -> Path:
    with zipfile.ZipFile(tmp_path / name, "w") as z:
        z.writestr(member, "hello")
    return tmp_path / name


@pytest.mark.parametrize("make, message", [
    (lambda tmp: tmp / "missing.fmu", "'{path}' not found"),
    (lambda tmp: _text_file(tmp, "Vehicle.fmu"), "{path}: not an FMU: not a zip archive"),
    (lambda tmp: _zip_without(tmp, "Vehicle.fmu"), "{path}: not an FMU: no modelDescription.xml in the archive"),
    (lambda tmp: _text_file(tmp, "system.ssp"), "{path}: not an SSP archive: not a zip archive"),
    (lambda tmp: _zip_without(tmp, "system.ssp"), "{path}: not an SSP archive: no SystemStructure.ssd in it"),
    (lambda tmp: _text_file(tmp, "notes.txt"), "'{path}': not an .fmu, an .ssp, a folder of FMUs or an OSP folder"),
    (lambda tmp: tmp, "'{path}': no .fmu files and no OspSystemStructure.xml in the folder "
                     "(build the FMUs with: auv-cosim build)"),
], ids=["missing", "text-file-named-fmu", "zip-without-model-description", "text-file-named-ssp",
        "zip-without-ssd", "other-file", "empty-folder"])
def test_unusable_paths_are_one_line_and_exit_2(tmp_path, capsys, make, message):
    path = make(tmp_path)
    code, lines, err = _validate(path, capsys)
    assert code == 2 and lines == []
    assert err == f"auv-cosim: error: {message.format(path=path)}\n"


def test_the_console_script_on_a_text_file_named_like_an_fmu(tmp_path):
    path = _text_file(tmp_path, "Vehicle.fmu")
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "validate", str(path)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == f"auv-cosim: error: {path}: not an FMU: not a zip archive\n" and proc.stdout == ""


def test_an_ssp_without_the_schema_tools_is_refused_naming_them(exported, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyssp_standard", None)  # import fails as if not installed
    code, lines, err = _validate(exported[0], capsys)
    assert code == 2 and lines == []
    assert "needs lxml and pyssp-standard" in err and "pip install lxml pyssp-standard" in err
    assert len(err.splitlines()) == 1


# --------------------------------------------------------------------------- problems found: exit 1

def test_a_broken_fmu_in_a_folder_is_a_problem_of_that_fmu(fmu_dir, tmp_path, capsys):
    folder = tmp_path / "fmus"
    folder.mkdir()
    shutil.copy2(fmu_dir / "MBC.fmu", folder)
    _text_file(folder, "Vehicle.fmu")
    code, lines, _ = _validate(folder, capsys)
    assert (code, lines) == (1, ["MBC.fmu: no problems", "Vehicle.fmu: not an FMU: not a zip archive"])


def test_an_fmu_breaking_the_fmi_schema(fmu_dir, tmp_path, capsys):
    bad = _rezip(fmu_dir / "Vehicle.fmu", tmp_path / "Vehicle.fmu",
                 _replace_in("modelDescription.xml", b'variability="fixed"', b'variability="sometimes"'))
    code, lines, _ = _validate(bad, capsys)
    assert code == 1 and len(lines) == 1
    assert lines[0].startswith("Vehicle.fmu: ") and "sometimes" in lines[0]


def test_an_fmu_without_a_binary_for_this_platform(fmu_dir, tmp_path, capsys):
    import fmpy
    binary = f"binaries/{fmpy.platform}/Vehicle{fmpy.sharedLibraryExtension}"
    bad = _rezip(fmu_dir / "Vehicle.fmu", tmp_path / "Vehicle.fmu", lambda name, data: None if name == binary else data)
    code, lines, _ = _validate(bad, capsys)
    assert (code, lines) == (1, [f"Vehicle.fmu: no binary for this platform ({binary})"])


def _line_of(item: str, lines: list[str]) -> str:
    """The report line of one item."""
    found = [line for line in lines if line.startswith(f"{item}: ")]
    assert len(found) == 1, lines
    return found[0]


def _ssd_edit(old: bytes, new: bytes):
    return _replace_in("SystemStructure.ssd", old, new)


@pytest.mark.parametrize("edit, item, problem", [
    (_ssd_edit(b'kind="parameter"', b'kind="constant"'), "SystemStructure.ssd", "'constant' is not an element"),
    (_ssd_edit(b'<ssv:Parameter name="V_c">', b'<ssv:Parameter name="V_x">'),
     "system (components, parameters, connections)",
     "component 'current': parameter 'V_x' is not a parameter of OceanCurrent.fmu"),
    (_ssd_edit(b'startElement="vehicle" startConnector="eta.theta"', b'startElement="vehicle" startConnector="eta.tilt"'),
     "system (components, parameters, connections)", "connection source vehicle.eta.tilt is not an output"),
    (lambda name, data: b"broken" if name == "resources/MBC.fmu" else data, "resources/MBC.fmu",
     "not an FMU: not a zip archive"),
], ids=["schema", "unknown-parameter", "unknown-connector", "broken-fmu"])
def test_problems_in_an_ssp_name_the_item(exported, tmp_path, capsys, edit, item, problem):
    bad = _rezip(exported[0], tmp_path / "bad.ssp", edit)
    code, lines, _ = _validate(bad, capsys)
    assert code == 1 and problem in _line_of(item, lines), lines


def _osp_edit(file: str, old: str, new: str):
    def edit(folder: Path) -> None:
        path = folder / file
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))
    return edit


@pytest.mark.parametrize("edit, item, problem", [
    (lambda folder: (folder / "MBC.fmu").unlink(), "OspSystemStructure.xml",
     "simulator 'controller': FMU 'MBC.fmu' not found"),
    (_osp_edit("OspSystemStructure.xml", '<Real value="0.8" />', '<String value="0.8" />'),
     "OspSystemStructure.xml", "simulator 'current': parameter 'V_c' must be a Real"),
    (_osp_edit("OspSystemStructure.xml", '<Variable simulator="vehicle" name="eta.theta" />',
               '<Variable simulator="vehicle" name="eta.tilt" />'),
     "OspSystemStructure.xml", "connection source vehicle.eta.tilt is not an output"),
    (_osp_edit("OspSystemStructure.xml", "<Simulators>", "<Simulators"), "OspSystemStructure.xml", "not valid XML"),
    (_osp_edit("Vehicle_OspModelDescription.xml", 'ref="eta.theta" unit="rad"', 'ref="eta.theta" unit="deg"'),
     "Vehicle_OspModelDescription.xml", "variable 'eta.theta' has unit 'deg', but 'rad' in Vehicle.fmu"),
    (lambda folder: (folder / "Vehicle.fmu").write_text("broken"), "Vehicle.fmu", "not an FMU: not a zip archive"),
], ids=["missing-fmu", "wrong-type", "unknown-variable", "bad-xml", "wrong-unit", "broken-fmu"])
def test_problems_in_an_osp_folder_name_the_item(exported, tmp_path, capsys, edit, item, problem):
    folder = _copy_tree(exported[1], tmp_path / "osp")
    edit(folder)
    code, lines, _ = _validate(folder, capsys)
    assert code == 1 and problem in _line_of(item, lines), lines


def test_an_osp_connection_may_name_the_input_first(exported, tmp_path, capsys):
    folder = _copy_tree(exported[1], tmp_path / "osp")
    _osp_edit("OspSystemStructure.xml",
              '<Variable simulator="vehicle" name="eta.theta" />\n      <Variable simulator="guidance" name="eta.theta" />',
              '<Variable simulator="guidance" name="eta.theta" />\n      <Variable simulator="vehicle" name="eta.theta" />'
              )(folder)
    code, lines, _ = _validate(folder, capsys)
    assert code == 0 and _line_of("OspSystemStructure.xml", lines) == "OspSystemStructure.xml: no problems"
