"""The FMUs' own FMI 2.0 binary: compiling ``fmus/native/fmi2_python.c`` and what it records.

Every FMU carries a shared library that implements the FMI 2.0 C functions and calls its
Python slave class. The project compiles its own (``fmus/native/fmi2_python.c``) with the
system C compiler when the FMUs are built, against the FMI 2.0 headers that fmpy ships
and the Python headers of the building interpreter (``sysconfig``). Where no compiler
works, the FMUs keep PythonFMU's prebuilt binary and the build warns.

The library needs nothing in a host's environment: in a Python host it uses the running
interpreter; elsewhere it loads libpython and sets up Python from the locations written to
``resources/fmi2_python.cfg`` at build time (:func:`python_locations`). The environment
can override them (the rule is in :data:`OVERRIDES`).
"""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import site
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import auv_cosim.fmus

#: The layer's C source: package data of ``auv_cosim.fmus`` (the repository's fmus/native/).
SOURCE = Path(auv_cosim.fmus.__file__).resolve().parent / "native" / "fmi2_python.c"
#: Where the library reads the recorded locations and the GUID (in the FMU's resources).
CONFIG_NAME = "fmi2_python.cfg"
#: The binary an FMU carries, as recorded in its build_info.json.
NATIVE, STOCK = "native", "pythonfmu"
#: Environment variables that override the recorded locations, and how.
OVERRIDES = {
    "AUV_COSIM_LIBPYTHON": "the libpython to load (one already in the process, e.g. by LD_PRELOAD, is used first)",
    "PYTHONHOME": "replaces the recorded Python home",
    "PYTHONPATH": "searched before the recorded site-packages",
}
#: Compiler options: C99, position independent, only the FMI functions exported.
_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off", "-Wall",
           "-Wno-format-truncation")
_LIBS = ("-ldl", "-lpthread", "-lm")


class NativeBuildWarning(UserWarning):
    """The FMUs fall back to PythonFMU's prebuilt binary."""


@dataclass(frozen=True)
class PythonLocations:
    """Where a non-Python host finds the Python that built the FMUs."""

    libpython: str   #: the shared libpython ("" if this Python has none)
    home: str        #: sys.base_prefix, the standard library's prefix
    stdlib: str      #: the standard library folder
    site: tuple[str, ...]  #: site-packages folders with numpy, first the one numpy is in

    def config_lines(self) -> list[str]:
        return ([f"libpython={self.libpython}", f"home={self.home}", f"stdlib={self.stdlib}"]
                + [f"site={s}" for s in self.site])


def python_locations() -> PythonLocations:
    """The building interpreter's libpython, home, standard library and site-packages."""
    import numpy
    libpython = ""
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        candidate = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
        if candidate.is_file():
            libpython = str(candidate)
    numpy_site = str(Path(numpy.__file__).resolve().parents[1])
    sites = [numpy_site] + [s for s in site.getsitepackages() if Path(s).is_dir()]
    return PythonLocations(libpython=libpython, home=sys.base_prefix, stdlib=sysconfig.get_paths()["stdlib"],
                           site=tuple(dict.fromkeys(sites)))


def fmi_headers() -> Path:
    """The FMI 2.0 headers that fmpy ships (fmi2Functions.h and the files it includes)."""
    import fmpy
    return Path(fmpy.__file__).resolve().parent / "c-code"


#: Why nothing can be compiled where :func:`compiler` finds no compiler.
NO_COMPILER = "no C compiler found ($CC, cc, gcc or clang)"


#: Lines of a failed tool's output in its message: the last ones, and the first error lines before them.
TOOL_LINES, TOOL_ERROR_LINES = 6, 2


def run_tool(command: list[str], what: str, timeout: float) -> str:
    """Run a compiler (or another build tool): "" on success, else why ``what`` failed, with
    its first error lines and the last lines of its output (a compiler's last lines are
    often the quoted source of the error, not its message)."""
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{what} failed: {exc}"
    if proc.returncode != 0:
        lines = (proc.stderr or proc.stdout).strip().splitlines()
        errors = [line for line in lines[:-TOOL_LINES] if "error" in line.lower()][:TOOL_ERROR_LINES]
        detail = " | ".join(errors + lines[-TOOL_LINES:])
        return f"{what} failed (exit status {proc.returncode})" + (f": {detail}" if detail else "")
    return ""


def compiler() -> list[str] | None:
    """The system C compiler command ($CC, else cc, gcc, clang), or None."""
    wanted = os.environ.get("CC")
    for name in ([wanted] if wanted else ["cc", "gcc", "clang"]):
        words = shlex.split(name)
        if words and shutil.which(words[0]):
            return words
    return None


def platform_folder() -> str | None:
    """The FMI binaries folder this library is built for, or None where it is not supported."""
    if sys.platform.startswith("linux") and sys.maxsize > 2**32:
        return "linux64"
    return None


def intended_binary() -> str:
    """What a build here would put into the FMUs: the native layer where it can be compiled."""
    return NATIVE if platform_folder() and compiler() else STOCK


def signature() -> bytes:
    """What the native binary is made of, for the build cache: the C source, the recorded
    Python locations and the binary kind."""
    digest = hashlib.sha256(SOURCE.read_bytes())
    kind = intended_binary()
    digest.update(kind.encode())
    if kind == NATIVE:
        digest.update("\n".join(python_locations().config_lines()).encode())
    return digest.digest()


def compile_library(out: Path) -> tuple[Path | None, str]:
    """Compile the layer into ``out``; returns (the library, "") or (None, why not)."""
    if platform_folder() is None:
        return None, f"the project's FMI layer is built for 64-bit Linux only, not {sys.platform}"
    cc = compiler()
    if cc is None:
        return None, NO_COMPILER
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        return None, f"the Python headers are not installed ({include}/Python.h is missing)"
    out.mkdir(parents=True, exist_ok=True)
    library = out / "fmi2_python.so"
    command = [*cc, *_CFLAGS, f"-I{fmi_headers()}", f"-I{include}", str(SOURCE), "-o", str(library), *_LIBS]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"compiling {SOURCE.name} failed: {exc}"
    if proc.returncode != 0 or not library.is_file():
        return None, f"compiling {SOURCE.name} failed ({' '.join(command)}):\n{proc.stderr.strip()}"
    return library, ""


def config_text(guid: str, locations: PythonLocations) -> str:
    """The content of resources/fmi2_python.cfg."""
    lines = ["# read by the FMU's binary (fmus/native/fmi2_python.c) at fmi2Instantiate",
             f"guid={guid}", *locations.config_lines()]
    return "\n".join(lines) + "\n"
