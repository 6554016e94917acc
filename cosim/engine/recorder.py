"""Results streamed to CSV: a header of ``instance.variable`` names, time first.

Rows are formatted as they come and written in blocks, so memory stays bounded whatever
the run length; the header is on disk at once, and the rows at least every
:data:`FLUSH_S` seconds of wall time (a thread of the recorder's flushes them, whether rows
come or not), so a process that dies or hangs loses at most that much of its record. :meth:`CsvRecorder.flush` (called by the master also when a run fails) puts every
row computed so far on disk. Real columns get 12 significant digits (far below
any physical resolution), Integer and Boolean columns are written as integers.

The file is CSV as RFC 4180 has it: the values are numbers and need no quoting; a name in
the header that holds a comma, a double quote, a CR or an LF (FMI names may hold anything,
``der(x)``, ``'a,b'``) is put in double quotes, a double quote in it doubled, so any CSV
reader (Python's :mod:`csv`) gets as many fields in every row as in the header. Other
names are written as they are: the header of ordinary names is unchanged. Read the header
as CSV (:func:`read_csv`), never by splitting its line at commas.
"""
from __future__ import annotations

import collections
import csv
import io
import os
import pickle
import threading
from pathlib import Path

import numpy as np

_BLOCK_ROWS = 4096
#: Rows reach the disk at least this often (wall seconds).
FLUSH_S = 1.0


def _flush_every(recorder) -> None:
    """A recorder's flusher thread: ``recorder.flush()`` every :data:`FLUSH_S` until
    ``recorder._stop`` is set; a failed write is kept in ``recorder.error`` (the run's next
    write raises it)."""
    while not recorder._stop.wait(FLUSH_S):
        try:
            recorder.flush()
        except OSError:
            return


class CsvRecorder:
    """``results.csv`` of one run. ``threaded=False``: no flusher thread of its own (the
    owner calls :meth:`flush` at least every :data:`FLUSH_S`; the supervising process,
    which must start no thread before it forks)."""

    def __init__(self, path: Path, columns: list[str], types: list[str] | None = None,
                 threaded: bool = True):
        self.path = Path(path)
        self.columns = ["time"] + list(columns)
        types = types or ["Real"] * len(columns)
        self._fmt = ",".join(["%.12g"] + ["%.12g" if t == "Real" else "%d" for t in types]) + "\n"
        self._file = open(self.path, "w", newline="", encoding="utf-8")
        self._file.write(header_line(self.columns))
        self._file.flush()
        self._whole = os.fstat(self._file.fileno()).st_size   # bytes up to the last whole row
        # a deque: appended by the run, emptied by either flusher, without a lock per row
        # (append and popleft are atomic); the lock keeps the two flushers' writes apart
        self._lines: collections.deque[str] = collections.deque()
        self.rows = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        # rows reach the disk once a second even when none come (an FMU that hangs)
        self._flusher = None
        if threaded:
            self._flusher = threading.Thread(target=_flush_every, args=(self,), name="csv-flush", daemon=True)
            self._flusher.start()

    error: OSError | None = None   # a write that failed (a full disk): every later write raises it

    def write(self, row) -> None:
        if self.error is not None:
            raise self.error
        lines = self._lines
        lines.append(self._fmt % tuple(row))
        if len(lines) >= _BLOCK_ROWS:
            self.flush()

    def write_rows(self, rows) -> None:
        """Several rows at once (each a list of ``width`` numbers)."""
        if self.error is not None:
            raise self.error
        fmt, lines = self._fmt, self._lines
        for row in rows:
            lines.append(fmt % tuple(row))
        if len(lines) >= _BLOCK_ROWS:
            self.flush()

    def flush(self) -> None:
        with self._lock:
            if self._file.closed:
                return
            if self.error is not None:   # after a failed write, never again: the file may end
                raise self.error         # in a half row now, which close() cuts off
            lines, pop = self._lines, self._lines.popleft
            n = len(lines)
            try:
                if n:
                    self._file.write("".join([pop() for _ in range(n)]))
                self._file.flush()
                self.rows += n
                self._whole = os.fstat(self._file.fileno()).st_size   # ends with a whole row
            except OSError as e:   # an environment fault: name the file
                self.error = OSError(e.errno, f"cannot write {self.path}: {e.strerror}")
                raise self.error from None

    def close(self) -> None:
        self._stop.set()
        if self._flusher is not None:
            self._flusher.join(2 * FLUSH_S)
        try:
            if self.error is None:
                self.flush()
        except OSError:   # kept in self.error: the rows are cut below, then it is raised
            pass
        finally:
            with self._lock:
                try:
                    self._file.close()
                except OSError:   # its buffer could not be written either: self.error says why
                    pass
        if self.error is not None:
            try:   # keep every whole row that reached the disk, not the half row at the end
                with open(self.path, "rb") as f:
                    f.seek(self._whole)
                    tail = f.read()
                os.truncate(self.path, self._whole + tail.rfind(b"\n") + 1)
            except OSError:
                pass
            raise self.error


class RowPipe:
    """The record of a supervised run, from the child's side: blocks of rows go pickled
    through a pipe to the supervising process, which formats and writes them (a
    :class:`CsvRecorder` there, :meth:`CsvRecorder.write_rows`), on the other core: a row
    costs the child 0.5 us here instead of 4. Sent in blocks of :data:`_BLOCK_ROWS` rows and
    at least every :data:`FLUSH_S` seconds (a thread of this one's), so a child that dies or
    hangs loses at most that much. A block is an 8-byte length, then the pickle
    (:func:`read_blocks`)."""

    error: OSError | None = None

    def __init__(self, fd: int):
        self._fd = fd
        self._rows: collections.deque = collections.deque()   # appended here, emptied by flush
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=_flush_every, args=(self,), name="rows-flush", daemon=True)
        self._flusher.start()

    def write(self, row) -> None:
        if self.error is not None:
            raise self.error
        rows = self._rows
        rows.append(row)
        if len(rows) >= _BLOCK_ROWS:
            self.flush()

    def flush(self) -> None:
        with self._lock:
            if self.error is not None:
                raise self.error
            rows, pop = self._rows, self._rows.popleft
            n = len(rows)
            if not n:
                return
            body = pickle.dumps([pop() for _ in range(n)], protocol=pickle.HIGHEST_PROTOCOL)
            data = memoryview(len(body).to_bytes(8, "little") + body)
            try:
                while data:
                    data = data[os.write(self._fd, data):]
            except OSError as e:   # the supervising process is gone
                self.error = OSError(e.errno, f"cannot pass the rows to the supervising process: {e.strerror}")
                raise self.error from None

    def close(self) -> None:
        self._stop.set()
        self._flusher.join(2 * FLUSH_S)
        try:
            self.flush()
        finally:
            os.close(self._fd)


def read_blocks(buf: bytearray) -> list:
    """The rows of the whole blocks at the start of ``buf`` (:class:`RowPipe`'s), which are
    cut from it; a block not yet whole stays."""
    rows, at = [], 0
    while len(buf) - at >= 8:
        n = int.from_bytes(buf[at:at + 8], "little")
        if len(buf) - at - 8 < n:
            break
        rows += pickle.loads(buf[at + 8:at + 8 + n])
        at += 8 + n
    del buf[:at]
    return rows


_SPECIAL = (",", '"', "\r", "\n")


def header_line(names: list[str]) -> str:
    """The CSV header of ``names`` (RFC 4180): a name holding a comma, a double quote, CR or
    LF in double quotes with its double quotes doubled, other names as they are; ``\\n`` ends it."""
    return ",".join('"' + n.replace('"', '""') + '"' if any(c in n for c in _SPECIAL) else n
                    for n in names) + "\n"


def _header(f) -> list[str]:
    """The header record of an open results file (``newline=""``), read as CSV: a quoted name
    may hold line breaks, so the record ends at the first line end outside quotes. Leaves
    ``f`` at the first data row."""
    text = f.readline()
    while text.count('"') % 2:          # inside a quoted name: its line break is part of it
        more = f.readline()
        if not more:
            raise ValueError(f"{f.name}: the header ends inside a quoted name")
        text += more
    rows = list(csv.reader(io.StringIO(text, newline="")))
    return rows[0] if rows else []


def read_csv(path: Path, columns=None, first: int = 0) -> tuple[list[str], np.ndarray]:
    """Read a results CSV back: (column names, 2-D array with one row per record). With
    ``columns`` (names), only those that exist, ``time`` first, and with ``first`` only the
    rows from that one on: memory then grows with what is asked for, not with the record.
    The header is read as CSV (names with commas, quotes or line breaks come back whole)."""
    with open(Path(path), newline="", encoding="utf-8") as f:
        header = _header(f)
        wanted = header if columns is None else \
            ["time"] + [c for c in dict.fromkeys(columns) if c in header and c != "time"]
        rows_at = f.tell()
        if not f.readline():  # a run that stopped before its first row: no numpy warning
            return wanted, np.empty((0, len(wanted)))
        f.seek(rows_at)
        if columns is None and not first:
            return header, np.loadtxt(f, delimiter=",", ndmin=2)
        data = np.loadtxt(f, delimiter=",", skiprows=first, ndmin=2,
                          usecols=[header.index(c) for c in wanted])
    return wanted, data.reshape(-1, len(wanted))


def grid_rows(data: np.ndarray, step: float) -> np.ndarray:
    """The rows on the uniform record grid (multiples of ``step``), without edge rows."""
    if not data.shape[0]:
        return data
    k = data[:, 0] / step
    return data[np.abs(k - np.round(k)) < 1e-6]
