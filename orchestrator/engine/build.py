"""Build the FMUs with PythonFMU, cached by source hash, and validate them with fmpy.

Each FMU bundles its slave module, the ``auv_cosim.fmus`` support package and the
``auv_cosim.models`` package in its resources, under names unique to the build (see
:func:`bundle_names`), so that it runs on any Python 3 with numpy, independent of this
project being installed, and never picks up another copy of the code. Options: no external tool needed (``needsExecutionTool
= false``), FMU state get/set and serialisation. The hash of the sources goes into
``resources/build_info.json``; a build is skipped while the hash is unchanged.

The binary: the project's own FMI layer (:mod:`auv_cosim.engine.native`), compiled once
per build and put in place of PythonFMU's prebuilt library under the same name; where it
cannot be compiled, PythonFMU's binary stays and the build warns (``binary`` in
build_info.json says which one an FMU carries).

The kernels (``models/kernels``): compiled with Cython once per build where it is
installed (:mod:`auv_cosim.engine.compile`) and carried next to their source in each
FMU, which falls back to the source where they cannot load; ``kernels`` in
build_info.json says which modules are compiled and for which Python. Without Cython or a
compiler the FMUs run the source and the build warns; ``compiled=False`` skips the step.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import sys
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import pythonfmu

import auv_cosim.fmus
import auv_cosim.models
from auv_cosim.models.errors import AuvCosimError

from . import compile as kernel_compile
from . import native, scratch

#: The folders of the two packages an FMU bundles (``auv_cosim.fmus`` and ``auv_cosim.models``,
#: the repository's fmus/ and models/), wherever they are installed.
FMU_SOURCES = Path(auv_cosim.fmus.__file__).resolve().parent
MODELS = Path(auv_cosim.models.__file__).resolve().parent
#: The name under which each folder's files go into the source hash.
_HASHED = ((FMU_SOURCES, "fmus"), (MODELS, "models"))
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


class BuildError(AuvCosimError, ValueError):
    """An FMU could not be built or fails validation."""


def _package_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                  and p.suffix in (".py", ".pxd", ".toml"))  # .pxd: Cython's C types of a kernel


def source_hash(kernels: str | None = None) -> str:
    """Hash of everything an FMU is made of: fmus/, models/, this recipe, the PythonFMU version,
    the native layer (its C source, the recorded Python locations, whether it is used), the
    kernels' kind (``compiled`` or ``python``; default: what a build here makes of them) and
    for compiled ones the compile recipe and Cython's version."""
    digest = hashlib.sha256(pythonfmu.__version__.encode())
    digest.update(Path(__file__).read_bytes())  # the recipe is part of the product
    digest.update(Path(native.__file__).read_bytes())
    digest.update(native.signature())
    digest.update(kernel_compile.signature(kernels or kernel_compile.intended_kernels()))
    for folder, name in _HASHED:
        for path in _package_files(folder):
            digest.update(f"{name}/{path.relative_to(folder).as_posix()}".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def build_info(fmu: Path) -> dict:
    """The build_info.json of a built FMU (empty if there is none)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            info = json.loads(z.read(BUILD_INFO))
        return info if isinstance(info, dict) else {}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}


def built_hash(fmu: Path) -> str | None:
    """The source hash recorded in a built FMU, or None."""
    return build_info(fmu).get("source_hash")


def built_binary(fmu: Path) -> str:
    """Which FMI binary a built FMU carries: ``native`` (the project's layer) or ``pythonfmu``."""
    return build_info(fmu).get("binary", native.STOCK)


def built_kernels(fmu: Path) -> str:
    """What kernels a built FMU carries: ``compiled`` (some or all modules) or ``python``."""
    kernels = build_info(fmu).get("kernels")
    return kernels.get("kind", kernel_compile.PYTHON) if isinstance(kernels, dict) else kernel_compile.PYTHON


#: An import of one of the two bundled packages (``auv_cosim.models``, ``auv_cosim.fmus``):
#: renamed to the build's package (see :func:`bundle_names`).
_IMPORT = re.compile(r"^(\s*)(from|import) auv_cosim\.(models|fmus)(?=[\s.])", re.MULTILINE)
#: Any import of the project's namespace left after the renaming: the bundled code must run
#: where the project is not installed (a ``from auv_cosim import models`` would not be renamed).
_PROJECT_IMPORT = re.compile(r"^\s*(from|import) auv_cosim\b", re.MULTILINE)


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


def _rename_imports(text: str, names: dict[str, str], where: Path) -> str:
    renamed = _IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)} {names[m.group(3)]}", text)
    left = _PROJECT_IMPORT.search(renamed)
    if left is not None:
        line = renamed.count("\n", 0, left.start()) + 1
        raise BuildError(f"{where.name}:{line} imports auv_cosim other than as auv_cosim.models or "
                         "auv_cosim.fmus; an FMU cannot bundle that")
    return renamed


def _stage_package(folder: Path, target: Path, names: dict[str, str], skip: frozenset[str] = frozenset()) -> None:
    """Copy one package (fmus/ or models/) to ``target`` with its imports renamed to ``names``."""
    for path in _package_files(folder):
        if path.name in skip:
            continue
        staged = target / path.relative_to(folder)
        staged.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".py":
            staged.write_text(_rename_imports(path.read_text(), names, path))
        else:
            shutil.copy2(path, staged)


def _stage(staging: Path, spec: FmuSpec, digest: str,
           kernels: kernel_compile.CompiledKernels | None = None) -> Path:
    """Copy models/ (with the compiled ``kernels``, if any), the shared part of fmus/ and the
    FMU's slave into a staging folder, under the build's package names; returns the staged
    slave script."""
    names = bundle_names(digest)
    _stage_package(FMU_SOURCES, staging / names["fmus"], names, frozenset(s.module + ".py" for s in FMUS))
    _stage_package(MODELS, staging / names["models"], names)
    if kernels is not None and kernels.modules:
        kernel_compile.install(kernels, staging / names["models"] / Path(kernel_compile.KERNELS).parent)
    script = staging / f"{spec.module}_{digest[:10]}.py"
    code = _rename_imports((FMU_SOURCES / f"{spec.module}.py").read_text(), names, FMU_SOURCES / f"{spec.module}.py")
    future = "from __future__ import annotations\n"
    if future not in code:
        raise BuildError(f"{spec.module}.py must start with {future.strip()!r}")
    script.write_text(code.replace(future, future + _PROLOGUE.format(packages=sorted(names.values())), 1))
    return script


def _install_native(fmu: Path, library: Path) -> None:
    """Put the native layer in place of PythonFMU's library of this platform and record the
    GUID and the Python locations for it (rewrites the archive)."""
    folder = native.platform_folder()
    with zipfile.ZipFile(fmu) as z:
        entries = [(item, z.read(item.filename)) for item in z.infolist()]
    md = next(data for item, data in entries if item.filename == "modelDescription.xml")
    root = ElementTree.fromstring(md)
    binary = f"binaries/{folder}/{root.find('CoSimulation').get('modelIdentifier')}.so"
    config = native.config_text(root.get("guid"), native.python_locations())
    replaced = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(replaced, "w", zipfile.ZIP_DEFLATED) as z:
        for item, data in entries:
            if item.filename != binary:
                z.writestr(item, data)
        z.write(library, binary)
        z.writestr(f"resources/{native.CONFIG_NAME}", config)
    replaced.replace(fmu)


def kernels_info(kernels: kernel_compile.CompiledKernels | None) -> dict:
    """The ``kernels`` record of build_info.json: the kind, and for compiled kernels the
    manifest (modules, extension suffix, platform, Python, Cython) and what was not compiled."""
    if kernels is None or not kernels.modules:
        return {"kind": kernel_compile.PYTHON}
    return {"kind": kernel_compile.COMPILED, **kernels.manifest(), "not_compiled": dict(sorted(kernels.failed.items()))}


def build_fmu(spec: FmuSpec, out: Path, digest: str, library: Path | None = None,
              kernels: kernel_compile.CompiledKernels | None = None) -> Path:
    """Build one FMU into ``out`` and record the source hash in it; ``library`` is the
    compiled native layer (None: PythonFMU's binary stays), ``kernels`` the compiled
    kernels (None: the kernels run as Python source)."""
    from pythonfmu.builder import FmuBuilder
    names = bundle_names(digest)
    with tempfile.TemporaryDirectory(prefix="auv_fmu_") as tmp:
        staging = Path(tmp) / "src"
        script = _stage(staging, spec, digest, kernels)
        info = Path(tmp) / "build_info.json"
        info.write_text(json.dumps({"source_hash": digest, "fmu": spec.name, "packages": names,
                                    "pythonfmu": pythonfmu.__version__,
                                    "binary": native.NATIVE if library else native.STOCK,
                                    "kernels": kernels_info(kernels)}, indent=1))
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
    if library is not None:
        _install_native(path, library)
    return path


def _warn(message: str, category: type[Warning], log) -> None:
    warnings.warn(message, category, stacklevel=3)
    if log:
        log(f"warning: {message}")


#: Kernels compiled in this process, by source hash (builds into other folders reuse them).
_COMPILED: dict[str, kernel_compile.CompiledKernels] = {}
_COMPILED_DIR: list[Path] = []


def compile_kernels(digest: str, log=None) -> kernel_compile.CompiledKernels:
    """Compile the kernels of a build (its source hash) from their staged source, once per
    process; a line to ``log`` (without one, a :class:`~auv_cosim.engine.compile.
    KernelCompileWarning`) says which stay Python source."""
    kernels = _COMPILED.get(digest)
    if kernels is None or not all(path.is_file() for path in kernels.modules.values()):
        if not _COMPILED_DIR or not _COMPILED_DIR[0].is_dir():
            _COMPILED_DIR[:] = [scratch.folder("auv_kernels_")]  # removed before the process ends
        work = _COMPILED_DIR[0] / digest[:16]
        shutil.rmtree(work, ignore_errors=True)
        names = bundle_names(digest)
        package = work / "src" / names["models"]
        _stage_package(MODELS, package, names)
        kernels = _COMPILED[digest] = kernel_compile.compile_kernels(package, work / "out")
    if kernels.failed:
        reasons = set(kernels.failed.values())
        why = (reasons.pop() if len(reasons) == 1 and not kernels.modules
               else "; ".join(f"{n}: {w}" for n, w in sorted(kernels.failed.items())))
        which = "the kernels" if not kernels.modules else ", ".join(sorted(kernels.failed))
        message = (f"{which} stay Python source in the FMUs (same results, slower): {why}; "
                   "auv-cosim build --no-compile skips compiling")
        if log:  # one notice: to the log where there is one, else a warning
            log(f"warning: {message}")
        else:
            warnings.warn(message, kernel_compile.KernelCompileWarning, stacklevel=3)
    if log and kernels.modules:
        log(f"kernels compiled ({kernel_compile.extension_suffix()}): {', '.join(sorted(kernels.modules))}")
    return kernels


def _built_as_source(out: Path, specs: list[FmuSpec]) -> bool:
    """Whether FMUs in ``out`` were built without compiled kernels and are up to date."""
    digest = source_hash(kernel_compile.PYTHON)
    return any(built_hash(out / f"{s.name}.fmu") == digest and built_kernels(out / f"{s.name}.fmu")
               == kernel_compile.PYTHON for s in specs)


def _intended(out: Path, specs: list[FmuSpec], compiled: bool | None) -> tuple[bool, str]:
    """Whether :func:`build_all` compiles the kernels of ``specs`` in ``out`` (``compiled``
    None: as the FMUs there are while their sources are unchanged, else yes), and the source
    hash of what it makes."""
    if compiled is None:
        compiled = not _built_as_source(out, specs)
    return compiled, source_hash(kernel_compile.intended_kernels(compiled))


def intended_hash(out: Path = DEFAULT_OUT, compiled: bool | None = None) -> str:
    """The source hash the FMUs in ``out`` carry after :func:`build_all`: what names their
    build before it is made (a result's inputs), without building anything."""
    return _intended(Path(out), list(FMUS), compiled)[1]


def build_all(out: Path = DEFAULT_OUT, *, force: bool = False, names: tuple[str, ...] | None = None,
              log=None, compiled: bool | None = None) -> dict[str, Path]:
    """Build the FMUs (all, or ``names``) into ``out``; unchanged ones are skipped.

    The native layer is compiled once for the FMUs that need building; if that is not
    possible they keep PythonFMU's binary, with a :class:`~auv_cosim.engine.native.
    NativeBuildWarning` (and a line to ``log``) that says why. The kernels are compiled
    once too (``compiled=False``: not at all; None: as the FMUs in ``out`` are while their
    sources are unchanged, compiled for a new build); where they cannot be, the FMUs run their
    Python source, with a line to ``log`` or else a :class:`~auv_cosim.engine.compile.
    KernelCompileWarning`.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = [spec for spec in FMUS if names is None or spec.name in names]
    compiled, digest = _intended(out, todo, compiled)
    kind = native.intended_binary()
    built, library, kernels = {}, None, None
    with tempfile.TemporaryDirectory(prefix="auv_native_") as tmp:
        for spec in todo:
            target = out / f"{spec.name}.fmu"
            if not force and built_hash(target) == digest and built_binary(target) == kind:
                if log:
                    log(f"{spec.name}: up to date")
                built[spec.name] = target
                continue
            if library is None:
                library, why = native.compile_library(Path(tmp))
                if library is None:
                    _warn(f"the FMUs keep PythonFMU's prebuilt binary ({why}); it needs LD_PRELOAD, "
                          "PYTHONHOME and PYTHONPATH in non-Python hosts (auv-cosim host-env) and can "
                          "crash them at exit", native.NativeBuildWarning, log)
                    library = False
            if kernels is None:
                kernels = (compile_kernels(digest, log) if compiled
                           else kernel_compile.CompiledKernels())
            build_fmu(spec, out, digest, library or None, kernels)
            if log:
                log(f"{spec.name}: built" + ("" if library else " (PythonFMU's binary)")
                    + ("" if kernels.modules else " (kernels as Python source)"))
            built[spec.name] = target
    return built


def validate(fmu: Path) -> list[str]:
    """fmpy's validation problems of one FMU (empty if none)."""
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(fmu)))
