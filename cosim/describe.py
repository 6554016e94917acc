"""``cosim show SCENARIO|CONFIG``: what a config sets up, as text, before anything runs.

Every scenario variable with its value (after ``--set``), its unit (``[units]``) and the
comment beside it in the file (read with tomlkit, which keeps comments; for a config that
extends another, the comment of the file that sets the variable); the instances with their
FMUs, steps, delays and start values; the connections, events, what is recorded, the
figures and the plots. Nothing is built or loaded.
"""
from __future__ import annotations

from pathlib import Path

from cosim.engine.config import Config


def _seconds(t: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9)):
        if abs(t) >= scale or unit == "ns":
            return f"{t / scale:.6g} {unit}"
    return f"{t:g} s"   # pragma: no cover


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def _table(rows: list[tuple], head: tuple) -> list[str]:
    rows = [tuple(str(c) for c in r) for r in rows]
    widths = [max(len(r[j]) for r in [head, *rows]) for j in range(len(head))]
    fmt = "  " + "  ".join(f"{{:{w}s}}" for w in widths[:-1]) + "  {}"
    return [fmt.format(*head).rstrip(), fmt.format(*("-" * w for w in widths)).rstrip(),
            *(fmt.format(*r).rstrip() for r in rows)]


def comments(files: list[Path]) -> tuple[dict, dict]:
    """Per variable of ``[variables]``: the comment beside it (with the comment lines right
    under it), and the expression it was written as (``"$plant_step"``), from the last of
    ``files`` (a config after the configs it extends) that sets it."""
    import tomlkit

    said: dict[str, str] = {}
    written: dict[str, str] = {}
    for path in files:
        try:
            table = tomlkit.parse(Path(path).read_text(encoding="utf-8")).get("variables")
        except Exception:   # the loader has read it already: a file tomlkit refuses keeps no comments
            continue
        body = getattr(getattr(table, "value", None), "body", None)
        if body is None:   # dotted keys or a table split in parts: the values, without comments
            continue
        last = None
        for key, item in body:
            if key is not None:
                last = key.key
                said[last] = item.trivia.comment.lstrip("#").strip()
                if isinstance(item, str) and "$" in str(item):
                    written[last] = str(item)
                else:
                    written.pop(last, None)
            elif type(item).__name__ == "Comment" and last is not None:
                said[last] = f"{said[last]} {str(item).strip().lstrip('#').strip()}".strip()
            else:
                last = None
    return said, written


def render(cfg: Config, files: list[Path] | None = None) -> str:
    """The text of ``cosim show`` for a loaded config; ``files`` the config files it was
    read from, extended ones first (default: ``cfg.file``)."""
    files = files or [Path(cfg.file)]
    said, written = comments(files)
    name = cfg.scenario or Path(cfg.file).stem
    out = [f"{name}  ({cfg.file})"]
    if len(files) > 1:
        out.append("extends: " + " <- ".join(str(f) for f in files[:-1]))
    if cfg.raw.get("description"):
        out.append(cfg.raw["description"])
    out.append(f"stop time {_seconds(cfg.t(cfg.stop))}, tick {_seconds(cfg.tick)}")
    out += ["", "variables (--set NAME=VALUE; where a unit is given, a suffix: --set Ts=300us)"]
    if cfg.variables:
        rows = []
        for k, v in cfg.variables.items():
            note = said.get(k, "")
            if k in written:
                note = f"= {written[k]}" + (f"; {note}" if note else "")
            origin = cfg.origins.get(f"variables.{k}")
            if origin:
                note = f"[{origin}] {note}".strip()
            rows.append((k, _value(v), cfg.units.get(k, ""), note))
        out += _table(rows, ("name", "value", "unit", "comment"))
    else:
        out.append("  (none)")
    out += ["", "instances"]
    rows = []
    for f in cfg.fmus:
        fmu = f"{f.builtin} (built-in)" if f.builtin else str(f.path)
        delay = "" if f.delay is None else str(f.delay)
        start = " ".join(f"{k}={_value(v)}" for k, v in f.start.items())
        rows.append((f.name, fmu, _seconds(cfg.t(f.step)), delay, start))
    out += _table(rows, ("name", "fmu", "step", "delay", "start values"))
    out += ["", "connections"]
    for c in cfg.connections:
        extra = []
        if c.transformed:
            extra.append(f"x {c.factor:g} + {c.offset:g}")
        if c.threshold is not None:
            extra.append(f"true when > {c.threshold:g}")
        out.append(f"  {'.'.join(c.src)} -> {'.'.join(c.dst)}" + (f"  ({', '.join(extra)})" if extra else ""))
    if not cfg.connections:
        out.append("  (none)")
    out += ["", "events"]
    for e in cfg.events:
        out.append(f"  at {_seconds(cfg.t(e.at))}: {'.'.join(e.target)} = {_value(e.value)}")
    if not cfg.events:
        out.append("  (none)")
    out += ["", "record"]
    what = ", ".join(".".join(r) for r in cfg.record) if cfg.record is not None else "every output of every FMU"
    out.append(f"  every {_seconds(cfg.t(cfg.record_every))}{', and at every event-aligned edge' if cfg.record_edges else ''}: {what}")
    out += ["", "figures ([metrics])"]
    out += [f"  {k} = {_value(v) if not isinstance(v, (list, dict)) else v}" for k, v in cfg.metrics.items()] or ["  (none)"]
    out += ["", "plots ([plots])"]
    plots = cfg.raw.get("plots") or {}
    out += [f"  {k} = {v}" for k, v in plots.items()] or ["  (default)"]
    return "\n".join(out) + "\n"
