"""Running the master where an FMU that crashes or hangs cannot take the record with it.

:func:`run_master` runs :class:`~cosim.engine.master.Master` in a child process and
watches it:

- the child passes its result rows in pickled blocks through a pipe, at least once a
  second (:class:`~cosim.engine.recorder.RowPipe`); this process formats them and writes
  ``results.csv``, on the other core (formatting a row costs more than reading it from the
  FMUs). So what a dead child leaves is a readable prefix of the record, and a disk that
  fills is this process's to report;
- the master keeps a note of the FMI call in progress (instance, function, master time) in
  a small shared file, which the parent reads when the child dies; ``faulthandler`` in the
  child writes the Python stack of a fatal signal to ``crash_log``;
- the parent ends a run that takes longer than ``timeout`` wall seconds, and a run it is
  interrupted in (Ctrl-C reaches only the parent: the child ignores SIGINT);
- the job folder (the FMUs extracted, the note, the outcome) belongs to the parent, which
  removes it whatever the ending.

The child is a fork of this process where that is safe (one thread, not itself a
multiprocessing daemon: the ``cosim`` command, a test session), else a new interpreter
(``python -m cosim.engine.supervise JOB``: a Dask worker), which costs its start-up (about
0.3 s here) per run. The ending comes back as an :class:`Outcome` (``ok``, ``terminated``,
``failed``, ``crashed``, ``timeout``, ``interrupted``); with ``isolate=False`` the master
runs in this process (an FMU that crashes then takes the process with it).
"""
from __future__ import annotations

import ctypes
import faulthandler
import fcntl
import mmap
import multiprocessing as mp
import os
import pickle
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from types import ModuleType

from cosim.engine.config import Config
from cosim.engine.errors import CosimError, FmuError, NonFinite
from cosim.engine.fmi import CALLS, read_fmu
from cosim.engine.master import Master
from cosim.engine.recorder import FLUSH_S, CsvRecorder, RowPipe, read_blocks

_POLL_S = 0.05      # how often the parent looks at the child
_PIPE_BYTES = 1 << 20   # the rows pipe's size asked for (Linux's default limit for a user)
_KILL_WAIT_S = 2.0  # after SIGTERM, how long before SIGKILL
_NOTE = "call.note"          # in the job folder: 3 int64 (instance + 1, call, ticks)
_OUTCOME = "outcome.pickle"  # in the job folder, written by the child at its end
_JOB = "job.pickle"          # for a child in a new interpreter: what to run


@dataclass
class Outcome:
    """How a run of the master ended, and what it left."""
    status: str                           # ok, terminated, failed, crashed, timeout, interrupted
    timing: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    notices: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    error: dict | None = None             # what happened, for run.json
    exception: BaseException | None = None  # failed: the FmuError (or other error), made here


def run_master(cfg: Config, mds: dict, csv: Path, crash_log: Path, progress=None,
               timeout: float | None = None, isolate: bool = True) -> Outcome:
    """Run ``cfg`` (prepared: ``mds`` its model descriptions) to its end; rows to ``csv``."""
    job = Path(tempfile.mkdtemp(prefix="cosim_"))
    try:
        if not isolate:
            return _with_exception(_run(cfg, mds, csv, job, progress))
        return _supervised(cfg, mds, Path(csv), Path(crash_log), job, progress, timeout)
    finally:
        shutil.rmtree(job, ignore_errors=True)


def _csv(cfg, mds, csv, threaded=True) -> CsvRecorder | Outcome:
    """The run's results.csv, its header written; or the failed Outcome saying why not."""
    columns, types, _ = Master(cfg, mds, None).record_plan()
    try:
        return CsvRecorder(csv, columns, types, threaded)
    except OSError as e:   # results.csv cannot be made (a full disk, a read-only folder)
        return Outcome("failed", {"wall_s": 0.0}, {}, [], [],
                       {"message": f"cannot write {csv}: {e.strerror or e} (an environment fault, not the config)"})


def _run(cfg, mds, csv, job, progress, note=None, rows_fd=None) -> Outcome:
    """The master in this process: every ending but a crash comes back as an Outcome. Rows
    go to ``csv``, or (``rows_fd``, a supervised child) through that pipe."""
    if rows_fd is not None:
        recorder = RowPipe(rows_fd)
    else:
        recorder = _csv(cfg, mds, csv)
        if isinstance(recorder, Outcome):
            return recorder
    master = Master(cfg, mds, recorder, progress, note=note, tmp=job / "fmus")
    t0 = time.perf_counter()
    status, error, timing = "ok", None, None
    try:
        timing = master.run()
    except FmuError as e:
        timing, status = {"wall_s": time.perf_counter() - t0}, "failed"
        error = {"instance": e.instance, "function": e.function, "time_s": e.time,
                 "status": e.status, "log": e.log, "message": str(e)}
    except NonFinite as e:
        timing, status = {"wall_s": time.perf_counter() - t0}, "failed"
        error = {"instance": e.instance, "variable": e.variable, "time_s": e.time,
                 "value": repr(e.value), "what": e.what, "message": str(e)}
    except Exception as e:  # anything else once the FMUs load (an FMU with no binary here...)
        timing, status = {"wall_s": time.perf_counter() - t0}, "failed"
        error = {"message": str(e) if isinstance(e, CosimError) else f"{type(e).__name__}: {e}"}
        if not isinstance(e, CosimError):
            error["traceback"] = traceback.format_exc()
    finally:
        try:
            recorder.close()
        except OSError as e:   # results.csv could not be written (a full disk): that is the ending
            timing = timing or {"wall_s": time.perf_counter() - t0}
            status, error = "failed", _write_error(e)
    if master.terminated is not None and status != "failed":   # a disk that filled stays the ending
        e = master.terminated
        status, error = "terminated", {"instance": e.instance, "time_s": e.time,
                                       "reached_s": e.reached, "message": str(e)}
    return Outcome(status, timing, master.parameters, list(master.notices), list(master.log.warnings),
                   error)


def _write_error(e: OSError) -> dict:
    return {"message": f"{e.strerror} (an environment fault, not the config)"}


def _with_exception(outcome: Outcome) -> Outcome:
    """A failed run's exception, made from what run.json says of it."""
    e = outcome.error or {}
    if outcome.status == "failed":
        if "function" in e and "status" in e:
            outcome.exception = FmuError(e["instance"], e["function"], e["time_s"], e["status"], e["log"])
        elif "variable" in e:
            outcome.exception = NonFinite(e["instance"], e["variable"], e["time_s"], float(e["value"]), e["what"])
        else:
            outcome.exception = CosimError(e.get("message", ""))
    return outcome


# -- the child --------------------------------------------------------------------------
def _child_main(job: Path, cfg, mds, csv, crash_log, progress_fd: int, rows_fd: int) -> None:
    """Runs in the child: the master; its outcome pickled into the job folder; progress
    as lines on ``progress_fd``, result rows on ``rows_fd``. Leaves without finalising the
    interpreter (pythonfmu's exit-time clean-up, see cosim.cli.entry)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle
    status = 0
    try:
        with open(crash_log, "w") as log, open(job / _NOTE, "r+b") as nf:
            faulthandler.enable(log, all_threads=False)
            mem = mmap.mmap(nf.fileno(), 24)
            note = (ctypes.c_int64 * 3).from_buffer(mem)
            try:
                if mds is None:
                    mds = {s.name: read_fmu(s.path) for s in cfg.fmus}

                def progress(fraction, wall):
                    os.write(progress_fd, f"{fraction!r} {wall!r}\n".encode())

                outcome = _run(cfg, mds, csv, job, progress, note, rows_fd)
            except BaseException as e:  # anything else: a failed run, with its traceback
                outcome = Outcome("failed", error={"message": f"{type(e).__name__}: {e}",
                                                   "traceback": traceback.format_exc()})
            part = job / (_OUTCOME + ".part")
            part.write_bytes(pickle.dumps(outcome))
            part.replace(job / _OUTCOME)
            faulthandler.disable()
            del note
    except BaseException:
        status = 3
    finally:
        os._exit(status)


def main(argv=None) -> None:
    """``python -m cosim.engine.supervise JOB FD ROWS_FD``: the child in a new interpreter,
    its progress lines and rows on the inherited file descriptors FD and ROWS_FD."""
    job, fd, rows_fd = (argv or sys.argv[1:])[:3]
    cfg, csv, crash_log = pickle.loads((Path(job) / _JOB).read_bytes())
    _child_main(Path(job), cfg, None, csv, crash_log, int(fd), int(rows_fd))


def _can_fork() -> bool:
    return (hasattr(os, "fork") and threading.active_count() == 1
            and not mp.current_process().daemon)


def _can_forkserver() -> bool:
    """A threaded process that may have children (a Dask worker of ours: not a daemon)."""
    return "forkserver" in mp.get_all_start_methods() and not mp.current_process().daemon


_FORKSERVER = None
_MAIN_LOCK = threading.Lock()


def _forkserver():
    """multiprocessing's fork server, started once per process with this module imported:
    each child is then a fork of a process with one thread and the master's imports done
    (about 0.3 s less per run than a new interpreter)."""
    global _FORKSERVER
    if _FORKSERVER is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["cosim.engine.supervise"])
        _FORKSERVER = ctx
    return _FORKSERVER


def _forkserver_child(job, cfg, csv, crash_log, progress, rows) -> None:
    """The child's start in a fork of the fork server: ``progress`` and ``rows`` are the
    write ends of the two pipes (multiprocessing connections, passed as descriptors)."""
    _child_main(Path(job), cfg, None, csv, crash_log, progress.fileno(), rows.fileno())


def _start_without_main(process) -> None:
    """``process.start()``, its child not importing this process's main module.

    multiprocessing's children (spawn and fork server alike) import the parent's
    ``__main__`` script again as ``__mp_main__`` before the target runs: in a Dask worker
    that is the script that started the cluster, with all it imports (0.15-0.3 s per run
    here). The child needs nothing of it, so the main module is hidden while the start
    gathers what the child prepares."""
    with _MAIN_LOCK:   # two threads starting at once must not keep the stand-in for good
        main = sys.modules["__main__"]
        sys.modules["__main__"] = ModuleType("__main__")   # no __file__, no __spec__
        try:
            process.start()
        finally:
            sys.modules["__main__"] = main


def _portable(cfg: Config) -> Config:
    """``cfg`` for a child in another interpreter: the SSP archive's folder stays here."""
    c = dict(vars(cfg))
    c.pop("ssp_dir", None)
    return Config(**c)


class _Child:
    """The process running the master: a fork of this one, a fork of the fork server (a
    threaded process), or a new interpreter (a daemon process: the fork server is a child)."""

    def __init__(self, cfg, mds, csv, crash_log, job):
        r, w = os.pipe()
        rr, rw = os.pipe()
        try:   # room for a block of rows, so the child seldom waits for this process to read
            fcntl.fcntl(rw, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
        except (OSError, AttributeError):   # a lower limit here, or not Linux: it waits more
            pass
        try:
            self._start(cfg, mds, csv, crash_log, job, r, w, rr, rw)
        except BaseException:   # no child: nothing is left open
            for fd in (r, rr) if getattr(self, "_ends_closed", False) else (r, w, rr, rw):
                try:
                    os.close(fd)
                except OSError:
                    pass
            raise
        self.fd, self.rows_fd = r, rr
        os.set_blocking(rr, False)
        self.exitcode = None
        self._buf = b""
        self._rows = bytearray()

    def _start(self, cfg, mds, csv, crash_log, job, r, w, rr, rw) -> None:
        self.proc = self.process = None
        if _can_fork():
            pid = os.fork()
            if pid == 0:  # the child
                os.close(r)
                os.close(rr)
                _child_main(job, cfg, mds, csv, crash_log, w, rw)
            self.pid = pid
        elif _can_forkserver():
            ends = [Connection(fd, readable=False) for fd in (w, rw)]   # passed as descriptors
            self.process = _forkserver().Process(target=_forkserver_child, name="cosim-master",
                                                 args=(str(job), _portable(cfg), csv, crash_log, *ends))
            try:
                _start_without_main(self.process)
            finally:
                for end in ends:   # closes w and rw here, whether the start worked or not
                    end.close()
                self._ends_closed = True
            self.pid = self.process.pid
        else:
            (job / _JOB).write_bytes(pickle.dumps((_portable(cfg), csv, crash_log)))
            self.proc = subprocess.Popen([sys.executable, "-m", "cosim.engine.supervise", str(job), str(w), str(rw)],
                                         pass_fds=(w, rw), stdin=subprocess.DEVNULL)
            self.pid = self.proc.pid
        if self.process is None:
            os.close(w)
            os.close(rw)

    def alive(self) -> bool:
        if self.exitcode is not None:
            return False
        if self.proc is not None:
            code = self.proc.poll()
        elif self.process is not None:
            code = None if self.process.is_alive() else self.process.exitcode
        else:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            code = None if pid == 0 else os.waitstatus_to_exitcode(status)
        self.exitcode = code
        return code is None

    def lines(self, wait: float, rows) -> list[str]:
        """The progress lines that came within ``wait`` seconds; the rows of the whole
        blocks that came, to ``rows(list of rows)``."""
        fds = [self.fd] + ([self.rows_fd] if self.rows_fd is not None else [])
        ready, _, _ = select.select(fds, [], [], wait)
        if self.rows_fd in ready:
            self.drain(rows)
        if self.fd not in ready:
            return []
        try:
            data = os.read(self.fd, 65536)
        except OSError:
            return []
        self._buf += data
        *whole, self._buf = self._buf.split(b"\n")
        return [x.decode() for x in whole]

    def drain(self, rows) -> None:
        """Read what the rows pipe holds now (to its end, once the child is gone) and pass
        the rows of its whole blocks on (:func:`cosim.engine.recorder.read_blocks`); a part
        block waits for the rest (or, at the end, is dropped)."""
        while self.rows_fd is not None:
            try:
                data = os.read(self.rows_fd, _PIPE_BYTES)
            except BlockingIOError:
                break
            except OSError:
                data = b""
            if not data:   # every writer gone: the child ended
                os.close(self.rows_fd)
                self.rows_fd = None
                break
            self._rows += data
        got = read_blocks(self._rows)
        if got:
            rows(got)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL if it does not go."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not self.alive():
                return
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass
            end = time.monotonic() + _KILL_WAIT_S
            while time.monotonic() < end and self.alive():
                time.sleep(0.01)

    def close(self) -> None:
        self.stop()
        for fd in (self.fd, self.rows_fd):
            try:
                if fd is not None:
                    os.close(fd)
            except OSError:
                pass
        self.rows_fd = None


def _held(fn):
    """``fn`` with SIGINT held back while it runs (delivered when it returns), so a Ctrl-C
    never lands between the lines taken from the recorder's queue and their write: the file
    stays a prefix of the run. (In a process with other threads the signal may reach one
    of them instead: then it is not held.)"""
    def call(*args):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return fn(*args)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    return call


def _supervised(cfg, mds, csv, crash_log, job, progress, timeout) -> Outcome:
    (job / _NOTE).write_bytes(bytes(24))
    if mds is None:
        mds = {s.name: read_fmu(s.path) for s in cfg.fmus}
    recorder = _csv(cfg, mds, csv, threaded=False)   # no thread before the fork
    if isinstance(recorder, Outcome):
        return recorder
    try:
        child = _Child(cfg, mds, csv, crash_log, job)
    except BaseException:   # no child started (no memory for a fork, say): close results.csv
        try:
            recorder.close()
        except OSError:
            pass
        raise
    t0 = time.perf_counter()
    flushed = t0
    write, flush = _held(recorder.write_rows), _held(recorder.flush)
    ended, why = None, None   # how the run ended, if not by the child's own outcome
    try:
        try:
            while child.alive():
                for line in child.lines(_POLL_S, write):
                    if progress:
                        try:
                            fraction, wall = (float(x) for x in line.split())
                        except ValueError:
                            continue
                        progress(fraction, wall)
                now = time.perf_counter()
                if now - flushed > FLUSH_S:
                    flush()
                    flushed = now
                if timeout is not None and now - t0 > timeout:
                    child.stop()
                    ended, why = "timeout", f"the run took longer than its timeout of {timeout:g} s wall time"
                    break
            end = time.perf_counter()
            child.drain(write)   # the rows the child sent before it ended
        except KeyboardInterrupt:
            child.stop()
            ended, why, end = "interrupted", "interrupted (Ctrl-C)", time.perf_counter()
        except OSError as e:   # results.csv cannot be written (a full disk): the run ends here
            child.stop()
            ended, why, end = "failed", e, time.perf_counter()
        finally:
            child.close()
    finally:
        try:
            recorder.close()
            write_error = None
        except OSError as e:
            write_error = e
    tail = time.perf_counter() - end   # formatting and writing the rows the child sent last
    if ended == "failed" or (write_error is not None and ended is None):
        return Outcome("failed", {"wall_s": end - t0 + tail}, error=_write_error(write_error or why))
    if ended is not None:
        return _stopped(cfg, job, ended, time.perf_counter() - t0, why)
    if (job / _OUTCOME).is_file():
        outcome = _with_exception(pickle.loads((job / _OUTCOME).read_bytes()))
        if "wall_s" in outcome.timing:   # until the record is on disk
            outcome.timing["wall_s"] += tail
            outcome.timing["record_tail_s"] = tail
        return outcome
    return _crashed(cfg, job, child.exitcode, crash_log, time.perf_counter() - t0)


def _in_progress(cfg: Config, job: Path) -> dict:
    """The FMI call the note says was in progress: instance, function, master time."""
    k, call, ticks = (ctypes.c_int64 * 3).from_buffer_copy((job / _NOTE).read_bytes()[:24])
    fn = CALLS[call] if 0 < call < len(CALLS) else None
    return {"instance": cfg.fmus[k - 1].name if 0 < k <= len(cfg.fmus) else None,
            "function": fn.replace("*", "Real/Integer/Boolean") if fn else None,
            "time_s": ticks * cfg.tick}


def _where_text(where: dict) -> str:
    if not where["instance"]:
        return f" (at t = {where['time_s']:.9g} s)"
    return (f", in {where['function'] or 'a call'} of instance {where['instance']!r} at "
            f"t = {where['time_s']:.9g} s")


def _stopped(cfg, job, status, wall, why) -> Outcome:
    where = _in_progress(cfg, job)
    return Outcome(status, {"wall_s": wall}, error={**where, "message": why + _where_text(where)})


def _crashed(cfg, job, exitcode, crash_log: Path, wall) -> Outcome:
    where = _in_progress(cfg, job)
    sig = None
    if exitcode is not None and exitcode < 0:
        try:
            sig = signal.Signals(-exitcode).name
        except ValueError:
            sig = f"signal {-exitcode}"
        what = f"the process running the FMUs died of {sig}"
    else:
        what = f"the process running the FMUs ended (exit status {exitcode}) without a result"
    text = crash_log.read_text(errors="replace") if crash_log.is_file() else ""
    frames = [x.strip() for x in text.splitlines() if x.startswith("  File ")]
    return Outcome("crashed", {"wall_s": wall}, error={
        **where, "signal": sig, "exit_status": exitcode, "message": what + _where_text(where),
        "python_stack": frames[:8]})  # faulthandler's, most recent call first


if __name__ == "__main__":  # run the module under its own name, so its Outcome pickles as one
    from cosim.engine import supervise

    supervise.main()
