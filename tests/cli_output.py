"""What the tests of bad input read from a command's stderr."""
from __future__ import annotations


def one_line(err: str) -> str:
    """The one non-empty line of ``err`` (a bad input is one line, never a traceback)."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]
