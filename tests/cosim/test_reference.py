"""docs/fmus.md is what `cosim reference` generates from the current FMUs and docstrings."""
from __future__ import annotations

from pathlib import Path

from cosim.engine import archive
from cosim.reference import render

DOC = Path(__file__).resolve().parents[2] / "docs" / "fmus.md"


def test_docs_fmus_md_is_up_to_date(built):
    text = render({name: archive.read_checked(path) for name, path in built.items()})
    assert DOC.read_text(encoding="utf-8") == text, "docs/fmus.md is stale: run `cosim reference -o docs/fmus.md`"
    for name in built:   # every FMU and its variables' units are in it
        assert f"\n## {name}\n" in text
    assert "| `ia` | output | continuous | Real | A |" in text and "amplitude-invariant" in text
