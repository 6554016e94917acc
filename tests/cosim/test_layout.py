"""The rooms of cosim/ and the direction of imports (DESIGN.md): no import cycle among the
project's modules, and each room imports only rooms below it. Every import counts, those
inside functions too."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("cosim", "fmus", "plants", "controllers")
# a room imports rooms of its own level or below, never above (DESIGN.md)
LEVEL = {"cosim.engine": 0, "cosim.analysis": 1, "cosim.interop": 2, "cosim.experiment": 3, "cosim.describe": 3,
         "cosim.reference": 3,
         "cosim.sweeps": 4, "cosim.papers": 5, "cosim.api": 6, "cosim.cli": 7}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            parts = p.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = p
    return out


def imports(path: Path, known: set[str]) -> set[str]:
    """The project modules ``path`` imports (``from a import b`` counts a.b when a.b is a
    module, else a)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] in PACKAGES}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] in PACKAGES:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in known else node.module)
    return {m for m in found if m in known}


@pytest.fixture(scope="module")
def graph():
    mods = modules()
    return {m: imports(p, set(mods)) for m, p in mods.items()}


def room(module: str) -> str | None:
    return next((r for r in sorted(LEVEL, key=len, reverse=True)
                 if module == r or module.startswith(r + ".")), None)


def test_no_import_cycle(graph):
    # Tarjan's strongly connected components: any with more than one module is a cycle
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert cycles == []


def test_rooms_import_downwards_only(graph):
    wrong = []
    for m, deps in graph.items():
        r = room(m)
        if r is None:
            continue
        for d in deps:
            rd = room(d)
            if rd is not None and LEVEL[rd] > LEVEL[r]:
                wrong.append(f"{m} -> {d}")
    assert wrong == []


def test_engine_knows_no_power_electronics(graph):
    """The engine imports nothing of fmus, plants or controllers (built-in names are handed
    in) and nothing of analysis, interop, papers, sweep or cli."""
    wrong = [f"{m} -> {d}" for m, deps in graph.items() if room(m) == "cosim.engine"
             for d in deps if room(d) != "cosim.engine"]
    assert wrong == []


def test_every_module_has_a_room(graph):
    assert [m for m in graph if m.startswith("cosim.") and room(m) is None] == []


def test_scenario_names_are_unique():
    from cosim import experiment

    tomls = sorted(experiment.PAPERS_DIR.glob("p*/*.toml"))
    assert len({p.stem for p in tomls}) == len(tomls) == len(experiment.list_scenarios()) > 0


def test_every_package_and_its_scenarios_are_installed():
    """pyproject.toml lists every package (a wheel carries only those) and the TOML files of
    every package that has some."""
    import tomllib

    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(ROOT).parts) for pkg in PACKAGES for p in (ROOT / pkg).rglob("__init__.py")}
    assert set(tool["packages"]) == found
    with_toml = {".".join(p.parent.relative_to(ROOT).parts) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.toml")}
    assert {k for k, v in tool.get("package-data", {}).items() if "*.toml" in v} == with_toml
