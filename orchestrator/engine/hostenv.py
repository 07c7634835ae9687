"""What a non-Python FMI host (a C program, cosim-cli, OMSimulator, Simulink, Dymola) needs in
its environment to run the FMUs, as shell lines (``auv-cosim host-env``).

FMUs with the project's own binary need nothing: they find libpython, the Python home and
the site-packages from the locations recorded at build time; the lines then only show
those locations and the variables that override them. FMUs with PythonFMU's prebuilt
binary need libpython preloaded, PYTHONHOME (else the interpreter takes its home from the
first python3 on PATH) and PYTHONPATH (for numpy): the values of the Python running this.
"""
from __future__ import annotations

import os
import shlex
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from auv_cosim.models.errors import AuvCosimError

from . import native
from .build import FMUS, built_binary

SHELLS = ("sh", "csh", "fish")


class HostEnvError(AuvCosimError, ValueError):
    """The host environment cannot be described (no FMUs, no shared libpython)."""


@dataclass(frozen=True)
class HostEnvironment:
    """The variables a non-Python host must set (``needed``) and, as information, the
    recorded locations and what overrides them (``overrides``: variable -> value)."""

    binary: str
    fmus: tuple[str, ...]
    needed: dict[str, str] = field(default_factory=dict)
    overrides: dict[str, str] = field(default_factory=dict)


def _recorded(fmu: Path) -> dict[str, list[str]]:
    values: dict[str, list[str]] = {}
    with zipfile.ZipFile(fmu) as z:
        text = z.read(f"resources/{native.CONFIG_NAME}").decode()
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and not key.startswith("#"):
            values.setdefault(key, []).append(value)
    return values


def host_environment(fmu_dir: Path) -> HostEnvironment:
    """The environment for the FMUs in ``fmu_dir``."""
    fmus = [Path(fmu_dir) / f"{spec.name}.fmu" for spec in FMUS]
    present = [f for f in fmus if f.is_file()]
    if not present:
        raise HostEnvError(f"no FMUs in {str(fmu_dir)!r} (build them with: auv-cosim build)")
    stock = [f.stem for f in present if built_binary(f) != native.NATIVE]
    names = tuple(f.stem for f in present)
    if not stock:
        recorded = _recorded(present[0])
        overrides = {"AUV_COSIM_LIBPYTHON": recorded.get("libpython", [""])[0],
                     "PYTHONHOME": recorded.get("home", [""])[0],
                     "PYTHONPATH": os.pathsep.join(recorded.get("site", []))}
        return HostEnvironment(native.NATIVE, names, {}, overrides)
    where = native.python_locations()
    if not where.libpython:
        raise HostEnvError("this Python has no shared libpython (built without --enable-shared): a non-Python "
                           f"host cannot load the FMUs with PythonFMU's binary ({', '.join(stock)})")
    needed = {"LD_PRELOAD": where.libpython, "PYTHONHOME": where.home, "PYTHONPATH": os.pathsep.join(where.site)}
    return HostEnvironment(native.STOCK, tuple(stock), needed, {})


def _assignment(shell: str, name: str, value: str) -> str:
    quoted = shlex.quote(value)
    return {"sh": f"export {name}={quoted}", "csh": f"setenv {name} {quoted}",
            "fish": f"set -gx {name} {quoted}"}[shell]


def shell_lines(env: HostEnvironment, shell: str = "sh") -> list[str]:
    """The lines to paste into ``shell`` (comments start with #, valid in all three shells)."""
    if shell not in SHELLS:
        raise HostEnvError(f"shell {shell!r}: one of {', '.join(SHELLS)}")
    if env.binary == native.NATIVE:
        lines = [f"# {', '.join(env.fmus)} carry the project's FMI binary: a non-Python host needs nothing "
                 "in its environment.",
                 "# They use the Python recorded at build time (the values below); these variables override it:"]
        for name, value in env.overrides.items():
            lines.append(f"#   {_assignment(shell, name, value)}    # {native.OVERRIDES[name]}")
        return lines
    lines = [f"# {', '.join(env.fmus)} carry PythonFMU's prebuilt binary (no C compiler at build time); a "
             "non-Python host needs:"]
    lines += [_assignment(shell, name, value) for name, value in env.needed.items()]
    lines.append("# (PythonFMU's binary can still abort such a host at exit; rebuild with a C compiler to avoid it)")
    return lines
