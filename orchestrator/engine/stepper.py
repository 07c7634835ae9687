"""The master's communication step in C (``stepper.c``), where a C compiler is at hand.

Stepping the FMUs from Python costs a ctypes call per FMI function (three per instance and
step) and a gather of each instance's inputs; the C step makes the same calls in the same
order with the same buffers, in one ctypes call per step. It only moves values between
the FMUs' buffers, so results are bit-identical to the Python step. The library is
compiled once per machine and source version with the system compiler
(:func:`auv_cosim.engine.native.compiler`) into the user's cache folder
(``$XDG_CACHE_HOME/auv-cosim``, else ``~/.cache/auv-cosim``; a temporary folder of the
process where that cannot be written) and loaded with ctypes. Where there is no compiler or
the library does not compile or load, :func:`library` says why and the master steps from
Python (:attr:`auv_cosim.engine.master.CoSimulation.stepper` says which).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
from pathlib import Path

import numpy as np

from . import native, scratch

SOURCE = Path(__file__).with_name("stepper.c")
#: C options (the library is plain C without the Python API).
CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-w")
#: Seconds the compiler may take.
TIMEOUT = 120.0
#: The FMI calls of a step, in the order of the C step's failure codes.
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")

_STATE: dict[str, object] = {}  #: the loaded library (``lib``) or why not (``why``), once per process


class Plan(ctypes.Structure):
    """One instance's part of a step (``Plan`` in stepper.c)."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("in_vr", ctypes.c_void_p), ("n_in", ctypes.c_size_t),
                ("in_val", ctypes.c_void_p), ("gather", ctypes.c_void_p), ("out_vr", ctypes.c_void_p),
                ("n_out", ctypes.c_size_t), ("out_val", ctypes.c_void_p)]


def cache_folder() -> Path:
    """Where the compiled library is kept."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "auv-cosim"


def _library_name() -> str:
    digest = hashlib.sha256(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:16]
    return f"stepper-{platform.system().lower()}-{platform.machine().lower()}-{digest}.so"


def _compile(target: Path) -> str:
    """Compile stepper.c into ``target`` (atomically); "" or why not."""
    cc = native.compiler()
    if cc is None:
        return native.NO_COMPILER
    partial = target.with_name(f"{target.name}.{os.getpid()}.partial")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        why = native.run_tool([*cc, *CFLAGS, str(SOURCE), "-o", str(partial)], f"compiling {SOURCE.name}", TIMEOUT)
        if why or not partial.is_file():
            return why or f"compiling {SOURCE.name} produced no {partial.name}"
        os.replace(partial, target)  # several processes may compile at once: one file wins
    except OSError as exc:
        return f"compiling {SOURCE.name} failed: {exc}"
    finally:
        try:
            partial.unlink(missing_ok=True)
        except OSError:
            pass  # its folder could not be made
    return ""


def _load(target: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(target))
    for name in ("auv_step_gauss_seidel", "auv_step_jacobi"):
        function = getattr(lib, name)
        function.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.POINTER(ctypes.c_int)]
        function.restype = ctypes.c_int
    lib.auv_run.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int,
                            ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long, ctypes.c_long,
                            ctypes.c_void_p, ctypes.c_long, ctypes.POINTER(ctypes.c_long),
                            ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    lib.auv_run.restype = ctypes.c_long
    return lib


def library() -> tuple[ctypes.CDLL | None, str]:
    """The compiled step (compiled at the first call on a machine), or (None, why not)."""
    if not _STATE:
        _STATE["lib"], _STATE["why"] = None, ""
        try:
            name = _library_name()
        except OSError as exc:
            _STATE["why"] = f"{SOURCE.name} cannot be read: {exc}"
            return None, str(_STATE["why"])
        for folder in (cache_folder(), None):
            if folder is None:  # the cache cannot be written: a folder of this process
                folder = scratch.folder("auv_stepper_")
            target = folder / name
            why = "" if target.is_file() else _compile(target)
            if not why:
                try:
                    _STATE["lib"], _STATE["why"] = _load(target), ""
                    break
                except OSError as exc:
                    why = f"{target} does not load: {exc}"
            _STATE["why"] = why
    return _STATE["lib"], str(_STATE["why"])  # type: ignore[return-value]


def address(obj: object) -> int | None:
    """The address of a ctypes object or function, or None for None."""
    return None if obj is None else ctypes.cast(obj, ctypes.c_void_p).value


class CStep:
    """The C step over the plans of a :class:`~auv_cosim.engine.master.CoSimulation`
    (the instances' prepared functions and buffers, and the output vector Y they write into)."""

    def __init__(self, lib: ctypes.CDLL, plans: list[tuple], Y: np.ndarray, coupling: str) -> None:
        self._plans = (Plan * len(plans))()
        self._keep = []  # the gather index arrays the plans point into
        for k, (_, c_set, c_do, c_get, comp, in_vr, n_in, in_val, _, gather, out_vr, n_out, out_val) in \
                enumerate(plans):
            index = np.ascontiguousarray(gather if n_in else np.zeros(0), dtype=np.intp)
            self._keep.append(index)
            self._plans[k] = Plan(comp, address(c_set), address(c_do), address(c_get),
                                  address(in_vr) if n_in else None, n_in, address(in_val) if n_in else None,
                                  index.ctypes.data if n_in else None, address(out_vr), n_out, address(out_val))
        self._n = len(plans)
        self._Y = Y  # kept: the plans' output buffers are views of it
        self._y = Y.ctypes.data
        self._status = ctypes.c_int(0)
        self._function = lib.auv_step_gauss_seidel if coupling == "gauss-seidel" else lib.auv_step_jacobi
        self._run, self._jacobi = lib.auv_run, int(coupling != "gauss-seidel")
        self._recorded, self._failed = ctypes.c_long(0), ctypes.c_int(-1)

    def __call__(self, t: float, h: float) -> tuple[int, str, int] | None:
        """One step; None, or (the instance's index, the FMI function, its status) of the
        first call that failed."""
        failed = self._function(self._plans, self._n, self._y, t, h, self._status)
        if failed < 0:
            return None
        return failed // 3, CALLS[failed % 3], self._status.value

    def run(self, row: np.ndarray, t0: float, h: float, first: int, count: int, record_every: int,
            rows: np.ndarray) -> tuple[int, int, tuple[int, str, int] | None | str]:
        """Steps ``first`` .. ``first + count - 1`` (t_n = t0 + n h) in one call. ``row`` is
        [time, Y] (Y must be the array given at construction); after every step n with
        (n + 1) % record_every == 0 the row, with the time t0 + (n + 1) h, is copied into the
        next row of ``rows`` (C-contiguous, as wide as ``row``). Returns (the steps done, the
        rows copied, None or the failed call as from :meth:`__call__`, or "nonfinite" where
        a step's outputs were not all finite: that step is not counted)."""
        if row.ctypes.data + row.itemsize != self._y or not (rows.flags.c_contiguous and rows.shape[1:] == row.shape):
            raise ValueError("the row must be [time, Y] and the rows as wide")
        done = self._run(self._plans, self._n, row.ctypes.data, row.size, self._jacobi, t0, h, first, count,
                         record_every, rows.ctypes.data, len(rows), self._recorded, self._failed, self._status)
        failed = self._failed.value
        outcome = None if failed == -1 else "nonfinite" if failed == -2 else (
            failed // 3, CALLS[failed % 3], self._status.value)
        return done, self._recorded.value, outcome
