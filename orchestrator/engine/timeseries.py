"""A recorded run: named columns with units over a time grid, allocated as it fills.

Rows are communication points t_n = n h (computed from the step index, never
accumulated). The CSV has one header row of column names (the first column is
``time``) and full-precision values, readable by pandas (``pd.read_csv``) and by fmpy
(``fmpy.util.read_csv``); the units go to a side file (``units.json``: column -> unit).

A signal recorded from a co-simulation carries the instance that produced it, and its
column is qualified by it (``vehicle.eta.x``), so that a system with two instances of
one FMU stays unambiguous. The variable's own name (``eta.x``) still selects the column
whenever only one instance has that variable.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

#: Rows allocated at first; the table doubles when full, up to its capacity.
_FIRST_ROWS = 1 << 14


@dataclass(frozen=True)
class Signal:
    """A recorded column: variable name (``eta.x``), SI unit, and the instance that
    produced it (``vehicle``; empty for ``time`` and for in-process records)."""

    name: str
    unit: str
    instance: str = ""

    @property
    def column(self) -> str:
        """The column name: ``instance.name``, or the name alone without an instance."""
        return f"{self.instance}.{self.name}" if self.instance else self.name


class TimeSeries:
    """A table of signals filled row by row into a preallocated array."""

    def __init__(self, signals: Sequence[Signal], capacity: int) -> None:
        self.signals = tuple(signals)
        columns = [s.column for s in self.signals]
        if len(set(columns)) != len(columns):
            raise ValueError("duplicate signal names")
        self.capacity = int(capacity)
        self.index = {c: i for i, c in enumerate(columns)}
        # a variable name alone selects its column when one instance alone has it
        short: dict[str, list[int]] = {}
        for i, s in enumerate(self.signals):
            short.setdefault(s.name, []).append(i)
        for name, where in short.items():
            if len(where) == 1:
                self.index.setdefault(name, where[0])
        self._data = np.full((min(self.capacity, _FIRST_ROWS), len(self.signals)), np.nan)
        self.rows = 0

    @property
    def names(self) -> tuple[str, ...]:
        """The column names, in order (qualified by instance where there is one)."""
        return tuple(s.column for s in self.signals)

    @property
    def data(self) -> np.ndarray:
        """The filled rows (a read-only view)."""
        view = self._data[:self.rows]
        view.flags.writeable = False
        return view

    def _grow_to(self, rows: int) -> None:
        """Room for ``rows`` rows (at most the capacity), the table grown by doubling: memory
        follows the run."""
        while len(self._data) < min(rows, self.capacity):
            more = np.full((min(len(self._data), self.capacity - len(self._data)), len(self.signals)), np.nan)
            self._data = np.concatenate((self._data, more))

    def append(self, row: np.ndarray) -> None:
        if self.rows == self.capacity:
            raise IndexError(f"time series full ({self.capacity} rows)")
        self._grow_to(self.rows + 1)
        self._data[self.rows] = row
        self.rows += 1

    def reserve(self, n: int) -> np.ndarray:
        """The next ``n`` rows (fewer at the capacity), writable, for a writer that fills
        them in place and then calls :meth:`commit`."""
        n = max(0, min(int(n), self.capacity - self.rows))
        self._grow_to(self.rows + n)
        return self._data[self.rows:self.rows + n]

    def commit(self, n: int) -> None:
        """Count ``n`` rows filled after :meth:`reserve` as appended."""
        if not 0 <= n <= len(self._data) - self.rows:
            raise IndexError(f"{n} rows cannot be committed ({len(self._data) - self.rows} reserved)")
        self.rows += n

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.index[name]]

    def __contains__(self, name: str) -> bool:
        return name in self.index

    def columns(self, prefix: str) -> np.ndarray:
        """The columns whose variable (or column) names start with ``prefix`` (e.g. ``"eta."``), in order."""
        idx = [i for i, s in enumerate(self.signals) if s.name.startswith(prefix) or s.column.startswith(prefix)]
        return self.data[:, idx]

    def every(self, k: int) -> "TimeSeries":
        """A copy holding every k-th row (row 0, k, 2k, ...)."""
        rows = self.data[::k]
        out = TimeSeries(self.signals, len(rows))
        out._data[:] = rows
        out.rows = len(rows)
        return out

    def write_csv(self, path: Path, every: int = 1) -> None:
        """Write the filled rows (or every ``every``-th) as CSV: column names in the header,
        17 significant digits."""
        np.savetxt(Path(path), self.data[::every], delimiter=",", fmt="%.17g",
                   header=",".join(self.names), comments="")

    @classmethod
    def read_csv(cls, path: Path, units: Mapping[str, str] | None = None) -> "TimeSeries":
        """A co-simulation's record written by :meth:`write_csv` read back, every value exactly
        (17 significant digits give a float back bit for bit); a column ``instance.name`` is
        that instance's signal; ``units``: the units by column (``units.json``)."""
        path = Path(path)
        with open(path) as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).reshape(-1, len(header))
        units = units or {}
        signals = []
        for column in header:
            instance, dot, name = column.partition(".")
            signals.append(Signal(name, units.get(column, ""), instance) if dot
                           else Signal(column, units.get(column, "")))
        out = cls(signals, max(1, len(data)))
        out._data = data.copy()
        out.rows = len(data)
        return out

    def write_units(self, path: Path) -> None:
        """Write the side file of units: a JSON object column -> SI unit."""
        Path(path).write_text(json.dumps({s.column: s.unit for s in self.signals}, indent=1) + "\n")

