"""Build the FMUs with PythonFMU, cached by source hash, and validate them with fmpy.

Each FMU bundles its slave module, the ``fmus`` support package and the ``models``
package in its resources, under names unique to the build (see :func:`bundle_names`),
so that it runs on any Python 3 with numpy, independent of this project being
installed, and never picks up another copy of the code. Options: no external tool needed (``needsExecutionTool
= false``), FMU state get/set and serialisation. The hash of the sources goes into
``resources/build_info.json``; a build is skipped while the hash is unchanged.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pythonfmu

ROOT = Path(__file__).resolve().parents[2]
FMU_SOURCES = ROOT / "fmus"
MODELS = ROOT / "models"
DEFAULT_OUT = Path("build") / "fmus"
BUILD_INFO = "resources/build_info.json"


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model name (FMU file name) and the slave module that defines it."""

    name: str
    module: str


FMUS: tuple[FmuSpec, ...] = (
    FmuSpec("Vehicle", "auv_vehicle"),
    FmuSpec("OceanCurrent", "auv_current"),
    FmuSpec("Reference", "auv_reference"),
    FmuSpec("Guidance", "auv_guidance"),
    FmuSpec("MBC", "auv_mbc"),
    FmuSpec("PID", "auv_pid"),
    FmuSpec("SMC", "auv_smc"),
)
CONTROLLER_FMUS = {"mbc": "MBC", "pid": "PID", "smc": "SMC"}


class BuildError(ValueError):
    """An FMU could not be built or fails validation."""


def _package_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                  and p.suffix in (".py", ".toml"))


def source_hash() -> str:
    """Hash of everything an FMU is made of: fmus/, models/, this recipe, the PythonFMU version."""
    digest = hashlib.sha256(pythonfmu.__version__.encode())
    digest.update(Path(__file__).read_bytes())  # the recipe is part of the product
    for folder in (FMU_SOURCES, MODELS):
        for path in _package_files(folder):
            digest.update(path.relative_to(ROOT).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def built_hash(fmu: Path) -> str | None:
    """The source hash recorded in a built FMU, or None."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(BUILD_INFO))["source_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


_IMPORT = re.compile(r"^(\s*)(from|import) (models|fmus)(?=[\s.])", re.MULTILINE)


def bundle_names(digest: str) -> dict[str, str]:
    """Package names inside the FMUs of one build: unique per source hash.

    Python keeps one module per name per process, and a Python host shares its
    interpreter with every FMU it loads; with names unique to the build, FMUs of one
    build share one copy of the code while FMUs of another build, or an installed
    ``models`` package of the host, can never be mixed in silently.
    """
    tag = digest[:10]
    return {"models": f"auv_models_{tag}", "fmus": f"auv_fmus_{tag}"}


#: Code the build puts at the top of each staged slave: if another FMU of this build
#: already loaded the shared packages, its extracted folder may be gone since (fmpy's
#: simulate_fmu removes it), so this FMU adds its own identical copy to their search path.
_PROLOGUE = """
import sys as _sys
from pathlib import Path as _Path
for _name in {packages!r}:
    if _name in _sys.modules:
        _sys.modules[_name].__path__.insert(0, str(_Path(__file__).resolve().parent / _name))
"""


def _stage(staging: Path, spec: FmuSpec, digest: str) -> Path:
    """Copy models/, the shared part of fmus/ and the FMU's slave into a staging folder,
    under the build's package names; returns the staged slave script."""
    names = bundle_names(digest)
    slaves = {s.module + ".py" for s in FMUS}

    def rename_imports(text: str) -> str:
        return _IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)} {names[m.group(3)]}", text)

    for folder in (FMU_SOURCES, MODELS):
        for path in _package_files(folder):
            if folder is FMU_SOURCES and path.name in slaves:
                continue
            target = staging / names[folder.name] / path.relative_to(folder)
            target.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix == ".py":
                target.write_text(rename_imports(path.read_text()))
            else:
                shutil.copy2(path, target)
    script = staging / f"{spec.module}_{digest[:10]}.py"
    code = rename_imports((FMU_SOURCES / f"{spec.module}.py").read_text())
    future = "from __future__ import annotations\n"
    if future not in code:
        raise BuildError(f"{spec.module}.py must start with {future.strip()!r}")
    script.write_text(code.replace(future, future + _PROLOGUE.format(packages=sorted(names.values())), 1))
    return script


def build_fmu(spec: FmuSpec, out: Path, digest: str) -> Path:
    """Build one FMU into ``out`` and record the source hash in it."""
    from pythonfmu.builder import FmuBuilder
    names = bundle_names(digest)
    with tempfile.TemporaryDirectory(prefix="auv_fmu_") as tmp:
        staging = Path(tmp) / "src"
        script = _stage(staging, spec, digest)
        info = Path(tmp) / "build_info.json"
        info.write_text(json.dumps({"source_hash": digest, "fmu": spec.name, "packages": names,
                                    "pythonfmu": pythonfmu.__version__}, indent=1))
        try:
            path = FmuBuilder.build_FMU(
                script, dest=out, project_files=[staging / names["fmus"], staging / names["models"], info],
                needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        except Exception as exc:  # noqa: BLE001 - report any builder failure as one error
            raise BuildError(f"building {spec.name} failed: {type(exc).__name__}: {exc}") from exc
        finally:
            for name in [m for m in sys.modules if m.startswith(tuple(names.values()))
                         or m == script.stem]:
                del sys.modules[name]  # the build process imported the staged copy
    path = Path(path)
    if path.name != f"{spec.name}.fmu":
        raise BuildError(f"building {spec.name} produced {path.name}")
    return path


def build_all(out: Path = DEFAULT_OUT, *, force: bool = False, names: tuple[str, ...] | None = None,
              log=None) -> dict[str, Path]:
    """Build the FMUs (all, or ``names``) into ``out``; unchanged ones are skipped."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    digest = source_hash()
    built = {}
    for spec in FMUS:
        if names is not None and spec.name not in names:
            continue
        target = out / f"{spec.name}.fmu"
        if not force and built_hash(target) == digest:
            if log:
                log(f"{spec.name}: up to date")
        else:
            build_fmu(spec, out, digest)
            if log:
                log(f"{spec.name}: built")
        built[spec.name] = target
    return built


def validate(fmu: Path) -> list[str]:
    """fmpy's validation problems of one FMU (empty if none)."""
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(fmu)))
