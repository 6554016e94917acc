"""Results streamed to CSV: a header of ``instance.variable`` names, time first.

Rows are formatted as they come and written in blocks, so memory stays bounded whatever
the run length; the header is on disk at once, and the rows at least every
:data:`FLUSH_S` seconds of wall time (a thread of the recorder's flushes them, whether rows
come or not), so a process that dies or hangs loses at most that much of its record. :meth:`CsvRecorder.flush` (called by the master also when a run fails) puts every
row computed so far on disk. Real columns get 12 significant digits (far below
any physical resolution), Integer and Boolean columns are written as integers.
"""
from __future__ import annotations

import collections
import threading
from pathlib import Path

import numpy as np

_BLOCK_ROWS = 4096
#: Rows reach the disk at least this often (wall seconds).
FLUSH_S = 1.0


class CsvRecorder:
    def __init__(self, path: Path, columns: list[str], types: list[str] | None = None):
        self.path = Path(path)
        self.columns = ["time"] + list(columns)
        types = types or ["Real"] * len(columns)
        self._fmt = ",".join(["%.12g"] + ["%.12g" if t == "Real" else "%d" for t in types]) + "\n"
        self._file = open(self.path, "w", newline="")
        self._file.write(",".join(self.columns) + "\n")
        self._file.flush()
        # a deque: appended by the run, emptied by either flusher, without a lock per row
        # (append and popleft are atomic); the lock keeps the two flushers' writes apart
        self._lines: collections.deque[str] = collections.deque()
        self.rows = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        # rows reach the disk once a second even when none come (an FMU that hangs)
        self._flusher = threading.Thread(target=self._flush_every, name="csv-flush", daemon=True)
        self._flusher.start()

    def write(self, row) -> None:
        lines = self._lines
        lines.append(self._fmt % tuple(row))
        if len(lines) >= _BLOCK_ROWS:
            self.flush()

    def _flush_every(self) -> None:
        while not self._stop.wait(FLUSH_S):
            self.flush()

    def flush(self) -> None:
        with self._lock:
            if self._file.closed:
                return
            lines, pop = self._lines, self._lines.popleft
            n = len(lines)
            if n:
                self._file.write("".join([pop() for _ in range(n)]))
                self.rows += n
            self._file.flush()

    def close(self) -> None:
        self._stop.set()
        self._flusher.join(2 * FLUSH_S)
        self.flush()
        with self._lock:
            self._file.close()


def read_csv(path: Path, columns=None, first: int = 0) -> tuple[list[str], np.ndarray]:
    """Read a results CSV back: (column names, 2-D array with one row per record). With
    ``columns`` (names), only those that exist, ``time`` first, and with ``first`` only the
    rows from that one on: memory then grows with what is asked for, not with the record."""
    path = Path(path)
    with open(path) as f:
        header = f.readline().strip().split(",")
        empty = not f.readline()
    if empty:  # a run that stopped before its first row: no data, and no numpy warning
        names = header if columns is None else \
            ["time"] + [c for c in dict.fromkeys(columns) if c in header and c != "time"]
        return names, np.empty((0, len(names)))
    if columns is None and not first:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return header, data
    wanted = header if columns is None else \
        ["time"] + [c for c in dict.fromkeys(columns) if c in header and c != "time"]
    data = np.loadtxt(path, delimiter=",", skiprows=1 + first, ndmin=2,
                      usecols=[header.index(c) for c in wanted])
    return wanted, data.reshape(-1, len(wanted))


def grid_rows(data: np.ndarray, step: float) -> np.ndarray:
    """The rows on the uniform record grid (multiples of ``step``), without edge rows."""
    if not data.shape[0]:
        return data
    k = data[:, 0] / step
    return data[np.abs(k - np.round(k)) < 1e-6]
