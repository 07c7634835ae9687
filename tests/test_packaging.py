"""What ``pip install .`` puts into the installed packages: every file other than Python
source that the code reads beside its modules (a vehicle's parameters, the FMUs' C layer,
the compiled kernels' declarations, the master's C step) must be package data."""
import fnmatch
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "fmus", "orchestrator")
#: Files in the package folders that are not installed on purpose.
NOT_DATA = (".py", ".pyc")


def _data_files(package: str) -> list[str]:
    folder = ROOT / package
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix not in NOT_DATA
                  and not p.name.startswith("."))


def test_every_file_the_packages_read_is_package_data():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]
    missing = {package: [f for f in _data_files(package)
                         if not any(fnmatch.fnmatch(f, pattern) for pattern in patterns.get(package, []))]
               for package in PACKAGES}
    assert {k: v for k, v in missing.items() if v} == {}
    assert "kernels/plant_forms.pxd" in _data_files("models") and "engine/stepper.c" in _data_files("orchestrator")


def test_a_missing_c_step_source_leaves_the_python_step_with_the_reason(monkeypatch, tmp_path):
    from orchestrator.engine import stepper
    monkeypatch.setattr(stepper, "_STATE", {})
    monkeypatch.setattr(stepper, "SOURCE", tmp_path / "stepper.c")
    lib, why = stepper.library()
    assert lib is None and why.startswith("stepper.c cannot be read: [Errno 2] No such file or directory")
