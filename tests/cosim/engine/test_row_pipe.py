"""A supervised run's rows travel from the child to this process in pickled blocks
(:class:`cosim.engine.recorder.RowPipe`), which this process formats: the results.csv is
the one the master writes in-process, byte for byte, forked or in a new interpreter."""
from __future__ import annotations

import os
import random
import time

import pytest

from cosim import experiment
from cosim.engine import supervise
from cosim.engine.recorder import RowPipe, read_blocks


def test_blocks_cut_anywhere_give_every_row_once():
    r, w = os.pipe()
    pipe = RowPipe(w)
    rng = random.Random(3)
    sent = []
    for k in range(3):
        rows = [[rng.random(), float(rng.randint(0, 9)), rng.randint(0, 5)] for _ in range(50 + k)]
        for row in rows:
            pipe.write(row)
        pipe.flush()
        sent += rows
    pipe.close()
    data = b""
    while chunk := os.read(r, 65536):
        data += chunk
    os.close(r)
    buf, got = bytearray(), []
    at = 0
    while at < len(data):   # the bytes as a reader meets them: in pieces of any size
        n = rng.randint(1, 300)
        buf += data[at:at + n]
        at += n
        got += read_blocks(buf)
    assert got == sent and not buf
    part = bytearray(data[:-1])   # a block without its last byte stays, its rows not given
    assert read_blocks(part) == sent[:-52] and len(part) > 0


def test_a_closed_reader_fails_the_next_flush_naming_the_supervisor():
    r, w = os.pipe()
    os.close(r)
    pipe = RowPipe(w)
    pipe.write([0.0, 1.0])
    with pytest.raises(OSError, match="supervising process"):
        pipe.flush()
    with pytest.raises(OSError, match="supervising process"):
        pipe.write([0.0, 1.0])


@pytest.mark.parametrize("fork", [True, False])
def test_supervised_results_equal_the_in_process_ones(tmp_path, built, monkeypatch, fork):
    if not fork:   # the child in a new interpreter, as under a Dask worker
        monkeypatch.setattr(supervise, "_can_fork", lambda: False)
    files = {}
    for isolate in (True, False):
        cfg = experiment.load("vsi-rl-fcs", ["stop_time=0.03"])
        info = experiment.run(cfg, tmp_path / f"i{isolate}", plots=False, isolate=isolate)
        assert info["status"] == "ok"
        files[isolate] = (tmp_path / f"i{isolate}" / "results.csv").read_bytes()
    assert files[True] == files[False] and files[True].count(b"\n") == 1202


def test_rows_sent_just_before_the_child_ends_are_written(tmp_path, built, monkeypatch):
    """The child's last block can come after this process last looked: it is read after the
    child has gone (here it never looks while the child runs)."""
    def lines(self, wait, rows):   # nothing read while the child runs
        time.sleep(min(wait, 0.01))
        return []

    monkeypatch.setattr(supervise._Child, "lines", lines)
    cfg = experiment.load("vsi-rl-fcs", ["stop_time=0.005"])   # its rows fit in a pipe's 64 kB
    info = experiment.run(cfg, tmp_path / "r", plots=False)
    assert info["status"] == "ok"
    assert (tmp_path / "r" / "results.csv").read_bytes().count(b"\n") == 202


def test_a_child_that_cannot_start_leaves_no_descriptor_open(tmp_path, monkeypatch):
    def no_fork():
        raise OSError(12, "Cannot allocate memory")

    monkeypatch.setattr(supervise, "_can_fork", lambda: True)
    monkeypatch.setattr(os, "fork", no_fork)
    before = len(os.listdir("/proc/self/fd"))
    for _ in range(3):
        with pytest.raises(OSError, match="allocate"):
            supervise._Child(None, None, tmp_path / "r.csv", tmp_path / "crash.log", tmp_path)
    assert len(os.listdir("/proc/self/fd")) == before
