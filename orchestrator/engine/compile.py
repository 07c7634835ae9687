"""Compiled kernels: the modules of ``models/kernels`` compiled with Cython when the FMUs are built.

Cython compiles the plain ``.py`` files as they are (its pure-Python mode; type annotations
are not C types). Where a module has a ``.pxd`` file next to it (Cython's "augmenting"
declarations, e.g. the generated ``plant_forms.pxd``), the locals and arguments it declares
``double`` are C doubles in the compiled module: its arithmetic runs on C doubles instead of
Python float objects, which is where the speed comes from. Either way the compiled module
does the same IEEE operations in the same order as the source: the C code is compiled
without fast-math and without contraction into fused multiply-adds (``-ffp-contract=off``),
so that a C double operation is CPython's float operation, and results are bit-identical.
Division by zero, ``min``/``max``/``abs``, comparisons with NaN and exceptions keep their
Python semantics (Cython's defaults: ``cdivision`` off, ``cpow`` off), except that a division
of C doubles by zero raises ZeroDivisionError with Cython's shorter message ("float
division"); ``math`` functions stay the ``math`` module's, with their errors. A power ``**``
of C doubles is not Python's (Cython writes ``x ** 0.5`` as ``sqrt`` and ``**`` gives inf
where Python raises): a module with a ``.pxd`` that uses ``**`` is not compiled
(:func:`typed_power_hazards`). The extension module needs neither Cython nor a compiler at run time.

Every module in ``models/kernels`` except the package's ``__init__`` and the generator of
``plant_forms`` is compiled (:data:`KERNELS`, :data:`NOT_COMPILED`); a module that Cython or
the compiler refuses stays pure Python and the build says why. The compiled modules go into the
staged package of the build under its own names (they are compiled from the staged sources,
whose imports name the build's packages), next to a manifest (:data:`MANIFEST`) that
:mod:`auv_cosim.models.compiled` reads when the FMU loads: where a compiled module cannot load (another
platform or Python, a missing or broken file) the source next to it runs instead and the FMU
logs one notice.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import sys
import sysconfig
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from auv_cosim.models.compiled import MANIFEST

from . import native

#: The modules compiled, relative to the ``models`` package: every kernel module.
KERNELS = "kernels/*.py"
#: Files matching :data:`KERNELS` that are not compiled: the package, and the generator of
#: ``plant_forms`` (run by hand, never imported by an FMU).
NOT_COMPILED = frozenset({"__init__.py", "plant_codegen.py"})
#: What the kernels of an FMU are, as recorded in its build_info.json.
COMPILED, PYTHON = "compiled", "python"
#: Cython's directives: Python semantics everywhere, annotations are not C types (a ``.pxd`` declares them).
DIRECTIVES = ("language_level=3", "annotation_typing=False", "cdivision=False", "cpow=False",
              "binding=True", "embedsignature=False")
#: C options: no fast-math, no fused multiply-adds; Python's own -fwrapv, no strict aliasing; stripped.
CFLAGS = ("-O2", "-fPIC", "-shared", "-fwrapv", "-fno-strict-aliasing", "-ffp-contract=off",
          "-fno-fast-math", "-DNDEBUG", "-w", "-s")
#: Seconds one module may take to translate or to compile.
TIMEOUT = 600.0


class KernelCompileWarning(UserWarning):
    """Some or all kernels stay pure Python in the FMUs (the build says why)."""


@dataclass(frozen=True)
class CompiledKernels:
    """The outcome of :func:`compile_kernels`: the extension modules by module name
    (e.g. ``plant``), and why the others stay pure Python."""

    modules: dict[str, Path] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)

    def manifest(self) -> dict:
        """The manifest written next to the compiled modules (see :mod:`auv_cosim.models.compiled`)."""
        return {"modules": sorted(self.modules), "suffix": extension_suffix(), "platform": sysconfig.get_platform(),
                "python": sys.implementation.cache_tag, "cython": cython_version()}


def extension_suffix() -> str:
    """The file suffix of an extension module of this Python (e.g. ``.cpython-311-x86_64-linux-gnu.so``)."""
    return sysconfig.get_config_var("EXT_SUFFIX") or ".so"


def cython_version() -> str | None:
    """The version of the installed Cython, or None."""
    if importlib.util.find_spec("Cython") is None:
        return None
    try:
        return importlib.metadata.version("Cython")
    except importlib.metadata.PackageNotFoundError:
        return None


def unavailable() -> str:
    """Why kernels cannot be compiled here ("" if they can)."""
    if cython_version() is None:
        return "Cython is not installed (pip install cython)"
    if native.compiler() is None:
        return native.NO_COMPILER
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        return f"the Python headers are not installed ({include}/Python.h is missing)"
    return ""


def intended_kernels(wanted: bool = True) -> str:
    """What a build here puts into the FMUs: compiled kernels where asked for and possible."""
    return COMPILED if wanted and not unavailable() else PYTHON


def signature(kind: str) -> bytes:
    """What the kernels of a build are made of, for the build cache: their kind, and for
    compiled ones this recipe, Cython's version and the extension suffix."""
    digest = hashlib.sha256(kind.encode())
    if kind == COMPILED:
        digest.update(Path(__file__).read_bytes())
        digest.update(f"{cython_version()} {extension_suffix()} {native.compiler()}".encode())
    return digest.digest()


def kernel_sources(package: Path) -> list[Path]:
    """The modules of a ``models`` package folder that are compiled (:data:`KERNELS`)."""
    return sorted(p for p in package.glob(KERNELS) if p.name not in NOT_COMPILED)


def _constant(node: ast.AST) -> bool:
    """A number written in the source (with its sign), or an operation on such numbers."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return _constant(node.operand)
    if isinstance(node, ast.BinOp):
        return _constant(node.left) and _constant(node.right)
    return isinstance(node, ast.Constant) and type(node.value) in (int, float)


def _zero(node: ast.AST) -> bool:
    """Whether a constant expression (see :func:`_constant`) is zero, or fails (a power: not evaluated)."""
    if any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) for n in ast.walk(node)):
        return True
    try:
        return eval(compile(ast.Expression(node), "<constant>", "eval"), {"__builtins__": {}}) == 0  # noqa: S307
    except ArithmeticError:
        return True


def c_constant_hazards(text: str) -> list[str]:
    """The places where Cython would not keep Python's semantics: it evaluates an operation
    on numbers written in the source as C doubles, so that ``10.0 ** 400`` gives inf (Python:
    OverflowError), ``0.0 ** -1.0`` inf (ZeroDivisionError), a negative number to a
    fractional power another complex number, and a division by a literal zero another
    message. Each entry names the line and the expression."""
    hazards = []
    for node in ast.walk(ast.parse(text)):
        if not (isinstance(node, ast.BinOp) and _constant(node.left) and _constant(node.right)):
            continue
        if isinstance(node.op, ast.Pow) or (isinstance(node.op, (ast.Div, ast.FloorDiv, ast.Mod))
                                            and _zero(node.right)):
            hazards.append(f"line {node.lineno}: {ast.unparse(node)}")
    return hazards


def typed_power_hazards(text: str) -> list[str]:
    """The powers ``**`` of a module that a ``.pxd`` types: on C doubles Cython computes a
    power in C, which is not Python's (``x ** 0.5`` as ``sqrt``, another rounding than
    Python's ``pow``; no OverflowError or ZeroDivisionError). Each entry names the line and
    the expression; ``math.pow`` (a call of Python's ``math``) or a product is the remedy."""
    return [f"line {node.lineno}: {ast.unparse(node)}" for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.Pow)]


def refusal(source: Path) -> str:
    """Why a kernel module is not compiled ("" where it may be): numbers written in the source
    that Cython would evaluate in C (:func:`c_constant_hazards`), or powers in a module that a
    ``.pxd`` types (:func:`typed_power_hazards`)."""
    text = source.read_text()
    hazards = c_constant_hazards(text)
    if hazards:
        return (f"{source.name} computes with numbers written in the source ({'; '.join(hazards)}), which "
                "Cython evaluates in C: write the result, or compute it from a named constant")
    declarations = source.with_suffix(".pxd")
    powers = typed_power_hazards(text) if declarations.is_file() else []
    if powers:
        return (f"{source.name} is typed by {declarations.name} and raises to a power ({'; '.join(powers)}), "
                "which Cython computes in C on typed doubles, not as Python does: use math.pow or a product")
    return ""


def compile_module(source: Path, module: str, out: Path, *, checked: bool = False) -> tuple[Path | None, str]:
    """Compile one module (its full dotted name ``module``) into ``out``; returns
    (the extension module, "") or (None, why not). ``checked``: :func:`refusal` was already
    asked (by the caller's thread: CPython 3.11's ``ast.parse`` is not safe in several
    threads at once, it can fail with "AST constructor recursion depth mismatch")."""
    why = "" if checked else refusal(source)
    if why:
        return None, why
    c_file = out / f"{module}.c"
    target = out / module.replace(".", "_") / (source.stem + extension_suffix())
    target.parent.mkdir(parents=True, exist_ok=True)
    why = native.run_tool([sys.executable, "-m", "cython", "--module-name", module, "-X", ",".join(DIRECTIVES),
                           "-o", str(c_file), str(source)], f"cython {source.name}", TIMEOUT)
    if why:
        return None, why
    include = sysconfig.get_paths()["include"]
    why = native.run_tool([*native.compiler(), *CFLAGS, f"-I{include}", str(c_file), "-o", str(target)],
                          f"compiling {c_file.name}", TIMEOUT)
    if why or not target.is_file():
        return None, why or f"compiling {c_file.name} produced no {target.name}"
    return target, ""


def compile_kernels(package: Path, out: Path) -> CompiledKernels:
    """Compile the kernel modules of a staged ``models`` package (the folder named as the
    build's package, see :func:`auv_cosim.engine.build.bundle_names`) into ``out``.

    Nothing is compiled where :func:`unavailable` says why (every module is then in
    ``failed`` with that reason); the modules are translated and compiled in parallel.
    """
    sources = kernel_sources(package)
    why = unavailable()
    if why:
        return CompiledKernels(failed={s.stem: why for s in sources})
    out.mkdir(parents=True, exist_ok=True)
    names = {s.stem: f"{package.name}.{s.parent.relative_to(package).as_posix().replace('/', '.')}.{s.stem}"
             for s in sources}
    results = {s.stem: (None, why) for s in sources if (why := refusal(s))}  # ast in this thread only
    allowed = [s for s in sources if s.stem not in results]
    with ThreadPoolExecutor(max_workers=max(1, min(len(allowed), os.cpu_count() or 1))) as pool:
        results.update(zip((s.stem for s in allowed),
                           pool.map(lambda s: compile_module(s, names[s.stem], out, checked=True), allowed)))
    return CompiledKernels(modules={n: path for n, (path, _) in results.items() if path is not None},
                           failed={n: why for n, (path, why) in results.items() if path is None})


def install(kernels: CompiledKernels, folder: Path) -> None:
    """Put the compiled modules and their manifest into a staged kernels package folder."""
    for path in kernels.modules.values():
        (folder / path.name).write_bytes(path.read_bytes())
    (folder / MANIFEST).write_text(json.dumps(kernels.manifest(), indent=1))
