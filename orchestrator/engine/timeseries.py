"""A recorded run: named columns with units over a time grid, allocated as it fills.

Rows are communication points t_n = n h (computed from the step index, never
accumulated). The CSV has one header row of signal names (the first column is
``time``) and full-precision values, readable by pandas (``pd.read_csv``) and by fmpy
(``fmpy.util.read_csv``); the units go to a side file (``units.json``: name -> unit).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

#: Rows allocated at first; the table doubles when full, up to its capacity.
_FIRST_ROWS = 1 << 14


@dataclass(frozen=True)
class Signal:
    """A recorded column: structured name (``eta.x``) and SI unit."""

    name: str
    unit: str


class TimeSeries:
    """A table of signals filled row by row into a preallocated array."""

    def __init__(self, signals: Sequence[Signal], capacity: int) -> None:
        self.signals = tuple(signals)
        self.index = {s.name: i for i, s in enumerate(self.signals)}
        if len(self.index) != len(self.signals):
            raise ValueError("duplicate signal names")
        self.capacity = int(capacity)
        self._data = np.full((min(self.capacity, _FIRST_ROWS), len(self.signals)), np.nan)
        self.rows = 0

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)

    @property
    def data(self) -> np.ndarray:
        """The filled rows (a read-only view)."""
        view = self._data[:self.rows]
        view.flags.writeable = False
        return view

    def append(self, row: np.ndarray) -> None:
        if self.rows == len(self._data):  # grown by doubling up to the capacity: memory follows the run
            more = np.full((min(len(self._data), self.capacity - self.rows), len(self.signals)), np.nan)
            if not len(more):
                raise IndexError(f"time series full ({self.capacity} rows)")
            self._data = np.concatenate((self._data, more))
        self._data[self.rows] = row
        self.rows += 1

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.index[name]]

    def columns(self, prefix: str) -> np.ndarray:
        """The columns whose names start with ``prefix`` (e.g. ``"eta."``), in order."""
        idx = [i for i, s in enumerate(self.signals) if s.name.startswith(prefix)]
        return self.data[:, idx]

    def write_csv(self, path: Path) -> None:
        """Write the filled rows as CSV (names in the header, 17 significant digits)."""
        np.savetxt(Path(path), self.data, delimiter=",", fmt="%.17g",
                   header=",".join(self.names), comments="")

    def write_units(self, path: Path) -> None:
        """Write the side file of units: a JSON object name -> SI unit."""
        Path(path).write_text(json.dumps({s.name: s.unit for s in self.signals}, indent=1) + "\n")
