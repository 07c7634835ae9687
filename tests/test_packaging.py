"""What ``pip install .`` puts into the installed packages: one top-level package,
``auv_cosim`` (from orchestrator/, with models/ as ``auv_cosim.models`` and fmus/ as
``auv_cosim.fmus``), and every file other than Python source that the code reads beside its
modules (a vehicle's parameters, the FMUs' C layer, the compiled kernels' declarations, the
master's C step) as package data. The installed distribution is checked as it is installed
here: a regular install (CI) or an editable one (a developer's)."""
import fnmatch
import importlib
import importlib.metadata
import importlib.resources
import json
import os
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
#: The installed packages and the repository folder each comes from.
PACKAGES = {"auv_cosim": "orchestrator", "auv_cosim.models": "models", "auv_cosim.fmus": "fmus"}
#: The names that must not be importable: the folders' own names.
FOLDER_NAMES = ("models", "fmus", "orchestrator")
#: Files in the package folders that are not installed on purpose.
NOT_DATA = (".py", ".pyc")
DISTRIBUTION = "auv-cosim"


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _data_files(folder_name: str) -> list[str]:
    folder = ROOT / folder_name
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix not in NOT_DATA
                  and not p.name.startswith("."))


def _editable() -> bool:
    """Whether the project is installed here in editable mode (``pip install -e``)."""
    text = importlib.metadata.distribution(DISTRIBUTION).read_text("direct_url.json")
    return bool(text) and bool(json.loads(text).get("dir_info", {}).get("editable"))


def test_every_file_the_packages_read_is_package_data():
    patterns = _config()["package-data"]
    assert sorted(patterns) == sorted(PACKAGES)
    missing = {package: [f for f in _data_files(folder)
                         if not any(fnmatch.fnmatch(f, pattern) for pattern in patterns.get(package, []))]
               for package, folder in PACKAGES.items()}
    assert {k: v for k, v in missing.items() if v} == {}
    assert "kernels/plant_forms.pxd" in _data_files("models") and "engine/stepper.c" in _data_files("orchestrator")


def test_every_package_folder_is_listed_under_its_installed_name():
    config = _config()
    assert config["package-dir"] == PACKAGES
    folders = {}
    for package, folder in PACKAGES.items():
        for init in sorted((ROOT / folder).rglob("__init__.py")):
            parts = init.parent.relative_to(ROOT / folder).parts
            folders[".".join((package, *parts))] = init.parent
    assert sorted(config["packages"]) == sorted(folders)


def test_the_installed_package_data_is_there():
    for package, folder in PACKAGES.items():
        installed = importlib.resources.files(package)
        missing = [f for f in _data_files(folder) if not installed.joinpath(f).is_file()]
        assert missing == [], package


def test_the_distribution_installs_one_top_level_package():
    dist = importlib.metadata.distribution(DISTRIBUTION)
    assert dist.read_text("top_level.txt").split() == ["auv_cosim"]
    assert [(e.name, e.value) for e in dist.entry_points] == [("auv-cosim", "auv_cosim.__main__:entry")]
    files = dist.files or []
    tops = {f.parts[0] for f in files if f.parts[0] != ".." and not f.parts[0].endswith(".dist-info")}
    scripts = [f for f in files if f.parts[0] == ".."]
    assert [f.name for f in scripts] == ["auv-cosim"]
    if _editable():
        # a .pth file and setuptools' finder, which maps the package names to the folders
        assert {f.parts[0] for f in files if f.parts[0] != ".." and not f.parts[0].endswith(".dist-info")
                and not f.name.startswith("__editable__")} == set()
        finder = next(f for f in files if f.name.startswith("__editable__") and f.suffix == ".py")
        mapping = importlib.import_module(finder.stem).MAPPING
        assert {name.split(".")[0] for name in mapping} == {"auv_cosim"}
        assert {name: Path(path) for name, path in mapping.items()} == {
            package: ROOT / folder for package, folder in PACKAGES.items() if package in mapping}
    else:
        assert tops == {"auv_cosim"}
        installed = {f.as_posix() for f in files}
        for package, folder in PACKAGES.items():
            prefix = package.replace(".", "/")
            assert {f"{prefix}/__init__.py"} | {f"{prefix}/{f}" for f in _data_files(folder)} <= installed


def test_a_fresh_process_outside_the_repository_imports_auv_cosim_only(tmp_path):
    script = textwrap.dedent("""
        import importlib.util, json, sys
        import auv_cosim, auv_cosim.models, auv_cosim.fmus, auv_cosim.engine.master, auv_cosim.fmus.support
        print(json.dumps({"files": {m.__name__: m.__file__ for m in (auv_cosim, auv_cosim.models, auv_cosim.fmus)},
                          "absent": {n: importlib.util.find_spec(n) is None for n in ("models", "fmus", "orchestrator")}}))
    """)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["absent"] == {"models": True, "fmus": True, "orchestrator": True}
    files = {name: Path(file) for name, file in out["files"].items()}
    if _editable():
        assert files == {package: ROOT / folder / "__init__.py" for package, folder in PACKAGES.items()}
    else:
        site = Path(sysconfig.get_paths()["purelib"])
        assert files == {package: site / package.replace(".", "/") / "__init__.py" for package in PACKAGES}
    light = subprocess.run([sys.executable, "-c", "import auv_cosim, json, sys; print(json.dumps("
                            "sorted(n for n in ('numpy', 'fmpy', 'matplotlib', 'auv_cosim.models') if n in sys.modules)))"],
                           capture_output=True, text=True, cwd=tmp_path, env=env)
    assert light.returncode == 0 and json.loads(light.stdout) == [], light.stderr  # the package's face is light


def test_python_m_auv_cosim_and_the_console_script_give_the_version(tmp_path):
    version = importlib.metadata.version(DISTRIBUTION)
    script = Path(sysconfig.get_paths()["scripts"]) / "auv-cosim"
    for command in ([sys.executable, "-m", "auv_cosim", "--version"], [str(script), "--version"]):
        proc = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith(f"auv-cosim {version} (fmpy "), command


def test_a_missing_c_step_source_leaves_the_python_step_with_the_reason(monkeypatch, tmp_path):
    from auv_cosim.engine import stepper
    monkeypatch.setattr(stepper, "_STATE", {})
    monkeypatch.setattr(stepper, "SOURCE", tmp_path / "stepper.c")
    lib, why = stepper.library()
    assert lib is None and why.startswith("stepper.c cannot be read: [Errno 2] No such file or directory")
