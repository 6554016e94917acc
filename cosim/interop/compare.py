"""``cosim compare``: one scenario, our plant and someone else's, the controller unchanged.

The scenario runs twice (:func:`cosim.experiment.compare`): as it is, and with one
instance (``plant`` by default) replaced by the given FMU. A map file says how the other FMU's variables correspond to ours::

    instance = "plant"                # the scenario's instance the FMU replaces
    step = 25e-6                      # optional: its communication step (default: ours)

    [variables]                       # our name = their name, or a table:
    Sa = "inverter.S[1]"              #   their = factor * ours + offset
    ia = "load.i[1]"
    Vdc = { name = "dc.V" }
    ib = { name = "load.i_mA[2]", factor = 1000.0 }   # theirs in mA
    trip = { name = "protection.on", threshold = 0.5 }  # to a Boolean input of theirs

    [start]                           # more start values for their FMU (their names)
    "label" = "bench 3"

    [criteria]                        # what must agree (cosim.interop.criteria)
    [criteria.figures]
    thd_h50_pct = { rel = 0.02 }
    [criteria.signals]
    "plant.ia" = { max = 0.2, window = [0.1, 0.2] }

Every mapped variable keeps its causality: our inputs map to their inputs, outputs to
outputs, parameters to parameters (or inputs). Connections to the instance become
connections to their variable with the transformation ``their = factor * ours + offset``
(so a connection *from* their output gets the inverse, ``ours = (their - offset) /
factor``), and type conversion where the types differ (:mod:`cosim.engine.convert`). The
scenario's start values of the instance are mapped the same way; those without a mapping
are left out and listed. Two or more of our parameters or inputs mapped onto one of
their variables (ours ``Ld`` and ``Lq`` both onto their ``Ls``) pass their value on only
when they agree (in their units, to 1e-12 relative): the scenario's start value, else the
start value in our FMU; values that differ are a config error naming both (their FMU
cannot take both, and the runs would differ from the first step). Recorded variables, plots and figures follow the mapping; a
figure that needs an unmapped variable is left out of their run and listed (figures of
their run use their raw values: a factor is not undone there).

Written to ``out``: ``ours/`` and ``theirs/`` (two ordinary run folders), ``compare.json``
(the verdict and one per criterion, figures side by side, the largest trajectory
differences, what was left out), ``compare.md`` (the verdict first), ``compare.png`` (an
overlay of the signals with criteria, the mapped outputs and what the controller sent,
each with a panel of the difference and its bound) and, when asked, a JUnit XML report.
"""
from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.engine import archive, config, convert
from cosim.engine.errors import ConfigError
from cosim.interop import criteria as crit

_KNOWN_MAP = {"instance", "step", "variables", "start", "criteria"}
_KNOWN_ENTRY = {"name", "factor", "offset", "threshold"}
_WHOLE_TABLES = {"step", "mode", "response"}   # metric tables that stand or fall together


@dataclass
class Entry:
    ours: str
    theirs: str
    factor: float = 1.0
    offset: float = 0.0
    threshold: float | None = None

    def to_theirs(self, value):
        return self.factor * value + self.offset

    def to_ours(self, value):
        return (value - self.offset) / self.factor


@dataclass
class PlantMap:
    file: str
    instance: str = "plant"
    step: float | None = None
    entries: dict = field(default_factory=dict)     # our name -> Entry
    start: dict = field(default_factory=dict)       # their name -> value
    criteria: crit.Criteria = field(default_factory=lambda: crit.parse(None, ""))
    criteria_note: str | None = None                 # where the criteria came from, if not the map


def _read_toml(path, what: str, option: str) -> dict:
    file = str(path)
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{what} not found", file) from None
    except IsADirectoryError:
        raise ConfigError(f"is a folder; expected a {what} (TOML)", file, option) from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start}); "
                          f"expected a {what} (TOML)", file, option) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"TOML syntax error: {e}", file) from None


def load_criteria(path) -> crit.Criteria:
    """The ``[criteria]`` table of a file of its own (``--criteria``: the acceptance criteria
    kept beside a map someone else wrote), in place of the map's."""
    raw = _read_toml(path, "criteria file", "--criteria")
    config.known_keys(raw, _KNOWN_MAP, str(path))   # another map's criteria serve too
    if "criteria" not in raw:
        raise ConfigError("expected a [criteria] table, as in a map file", str(path), "criteria")
    return crit.parse(raw["criteria"], str(path))


def load_map(path, criteria=None) -> PlantMap:
    """Read and check the map file's form (names are checked against the FMU later); with
    ``criteria`` (a file), its ``[criteria]`` replace the map's."""
    file = str(path)
    raw = _read_toml(path, "map file", "--map")
    config.known_keys(raw, _KNOWN_MAP, file)
    m = PlantMap(file=file, instance=raw.get("instance", "plant"))
    if not isinstance(m.instance, str):
        raise ConfigError(f"expected an instance name, got {m.instance!r}", file, "instance")
    if "step" in raw:
        if isinstance(raw["step"], bool) or not isinstance(raw["step"], (int, float)) or raw["step"] <= 0:
            raise ConfigError(f"expected a step in seconds > 0, got {raw['step']!r}", file, "step")
        m.step = float(raw["step"])
    variables = raw.get("variables", {})
    if not isinstance(variables, dict) or not variables:
        raise ConfigError("expected a table of our_name = \"their name\" (at least one)", file, "variables")
    for ours, v in variables.items():
        key = f"variables.{ours}"
        if isinstance(v, str):
            v = {"name": v}
        if not isinstance(v, dict) or not isinstance(v.get("name"), str):
            raise ConfigError("expected \"their name\" or a table with name (factor, offset, threshold)",
                              file, key)
        config.known_keys(v, _KNOWN_ENTRY, file, key)
        nums = config.transformation(v, file, key)
        if nums.get("factor", 1.0) == 0.0:
            raise ConfigError("factor 0 maps every value to the offset; expected a non-zero factor",
                              file, f"{key}.factor")
        m.entries[ours] = Entry(ours, v["name"], **nums)
    start = raw.get("start", {})
    if not isinstance(start, dict):
        raise ConfigError("expected a table of \"their name\" = value", file, "start")
    m.start = dict(start)
    if criteria is None:
        m.criteria = crit.parse(raw.get("criteria"), file)
    else:
        m.criteria = load_criteria(criteria)
        m.criteria_note = (f"criteria from {criteria}; the map's own [criteria] not used"
                           if "criteria" in raw else f"criteria from {criteria}")
    return m


def check_entries(pm: PlantMap, ours_md, theirs_md, plant_path: str) -> None:
    """Names, causalities and type conversions of every entry, against both FMUs."""
    from cosim.engine.config import near_names
    from cosim.engine.fmi import variable_map

    ov, tv = variable_map(ours_md), variable_map(theirs_md)
    for name, e in pm.entries.items():
        key = f"variables.{name}"
        if name not in ov:
            raise ConfigError(f"our {pm.instance!r} has no variable {name!r}", pm.file, key)
        if e.theirs not in tv:
            near = near_names(e.theirs, tv)
            raise ConfigError(f"{plant_path} has no variable {e.theirs!r}"
                              + (f" (similar: {', '.join(near)})" if near else "")
                              + f"; its variables: {', '.join(list(tv)[:12])}"
                              + ("..." if len(tv) > 12 else ""), pm.file, key)
        o, t = ov[name], tv[e.theirs]
        ok = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "input")}
        if t.causality not in ok.get(o.causality, (o.causality,)):
            raise ConfigError(f"our {name} is {_a(o.causality)}, their {e.theirs} is {_a(t.causality)}: "
                              "inputs map to inputs, outputs to outputs, parameters to parameters",
                              pm.file, key)
        transformed = e.factor != 1.0 or e.offset != 0.0
        if o.causality == "output":
            why = convert.problem(t.type, o.type, transformed, None)
        else:
            why = convert.problem(o.type, t.type, transformed, e.threshold)
        if why:
            raise ConfigError(f"{name} ({o.type}) <-> {e.theirs} ({t.type}): {why}", pm.file, key)


def _a(word: str) -> str:
    """``word`` with its indefinite article: 'an input', 'a parameter'."""
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


def _refs(x) -> list[str]:
    if isinstance(x, str):
        return [x]
    if isinstance(x, list):
        return [r for v in x for r in _refs(v)]
    if isinstance(x, dict):
        return [r for v in x.values() for r in _refs(v)]
    return []


def _our_start(v):
    """The start value of our model variable ``v`` as a config value (None if it has none)."""
    if v is None or v.start is None:
        return None
    text = str(v.start).strip()
    try:
        if v.type in ("Real", "Float64", "Float32"):
            return float(text)
        if v.type == "Boolean":
            return text.lower() in ("true", "1")
        if v.type == "String":
            return v.start
        return int(text)
    except ValueError:
        return None


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or not all(isinstance(x, (int, float)) for x in (a, b)):
        return a == b and type(a) is type(b)
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def _shared_targets(pm: PlantMap, start: dict, ours_md=None) -> None:
    """Refuse two of our parameters or inputs mapped onto one of theirs with values that
    differ: ``start`` the scenario's start values of the instance (our names), else our
    FMU's start values (``ours_md``, when given). Values are compared in their units."""
    from cosim.engine.fmi import variable_map

    ov = variable_map(ours_md) if ours_md is not None else {}
    onto: dict[str, list[str]] = {}
    for name, e in pm.entries.items():
        if name in start or (name in ov and ov[name].causality in ("parameter", "input")):
            onto.setdefault(e.theirs, []).append(name)
    for theirs, ours in onto.items():
        if len(ours) < 2 or not any(n in start for n in ours):
            continue   # none given: their FMU keeps its own start value, as for one mapping
        known = []
        for n in ours:
            value, where = (start[n], "") if n in start else (_our_start(ov.get(n)), " (our FMU's start value)")
            if value is None:
                continue
            e = pm.entries[n]
            num = isinstance(value, (int, float)) and not isinstance(value, bool)
            known.append((n, value, e.to_theirs(value) if num else value, where))
        for n, value, t, where in known[1:]:
            n0, v0, t0, w0 = known[0]
            if not _same(t, t0):
                units = "" if (t, t0) == (value, v0) else f" ({t0!r} and {t!r} in their units)"
                raise ConfigError(f"our {pm.instance}.{n0} = {v0!r}{w0} and {pm.instance}.{n} = "
                                  f"{value!r}{where} both map onto their {theirs!r} with different "
                                  f"values{units}: their FMU cannot take both; map one of them, or "
                                  "give them the same value", pm.file, f"variables.{n}")


def their_config(raw: dict, pm: PlantMap, plant_path: Path, base: Path,
                 ours_md=None) -> tuple[dict, list[str]]:
    """The scenario's (resolved) config dict with ``pm.instance`` replaced; notes of what
    was left out. ``base``: the scenario's folder (its relative FMU paths); ``ours_md``: our
    instance's model description (its start values, for variables mapped onto one of theirs
    that the scenario leaves at their default)."""
    from fmus.builder import BUILTIN

    inst, emap = pm.instance, pm.entries
    cfg = copy.deepcopy(raw)
    cfg.pop("variables", None)
    notes = []
    for f in cfg["fmus"]:
        if f["fmu"] not in BUILTIN and not Path(f["fmu"]).is_absolute():
            f["fmu"] = str((base / f["fmu"]).resolve())

    def mapped(ref: str) -> str | None:
        """'inst.var' -> 'inst.their' (None if unmapped); other instances unchanged."""
        if not isinstance(ref, str) or not ref.startswith(inst + "."):
            return ref
        e = emap.get(ref.split(".", 1)[1])
        return f"{inst}.{e.theirs}" if e else None

    fmus = cfg["fmus"]
    spec = next(f for f in fmus if f["name"] == inst)
    spec["fmu"] = str(Path(plant_path).resolve())
    if pm.step is not None:
        spec["step"] = pm.step
    _shared_targets(pm, spec.get("start", {}), ours_md)
    start = {}
    for k, v in spec.get("start", {}).items():
        e = emap.get(k)
        if e is None:
            notes.append(f"start value {inst}.{k} = {v!r} not passed on (no mapping)")
        else:
            start[e.theirs] = e.to_theirs(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
    start.update(pm.start)
    if pm.criteria_note:
        notes.append(pm.criteria_note)
    if pm.start:
        notes.append("their start values from the map's [start]: "
                     + ", ".join(f"{k} = {v!r}" for k, v in pm.start.items()))
    spec["start"] = start
    conns = []
    for c in cfg.get("connections", []):
        c = dict(c)
        for end in ("from", "to"):
            if c[end].startswith(inst + "."):
                var = c[end].split(".", 1)[1]
                e = emap.get(var)
                if e is None:
                    raise ConfigError(f"connection {c['from']} -> {c['to']}: {inst}.{var} has no "
                                      "mapping (every connected variable needs one)", pm.file, "variables")
                c[end] = f"{inst}.{e.theirs}"
                f0, o0 = c.get("factor", 1.0), c.get("offset", 0.0)
                if end == "to":   # ours -> theirs: their = factor * (f0 x + o0) + offset
                    c["factor"], c["offset"] = e.factor * f0, e.factor * o0 + e.offset
                    if e.threshold is not None:
                        c["threshold"] = e.threshold
                else:             # theirs -> ours: ours = f0 (their - offset) / factor + o0
                    c["factor"], c["offset"] = f0 / e.factor, o0 - f0 * e.offset / e.factor
                if c["factor"] == 1.0 and c["offset"] == 0.0:
                    del c["factor"], c["offset"]
        conns.append(c)
    cfg["connections"] = conns
    for e in cfg.get("events", []):
        if isinstance(e.get("set"), str) and mapped(e["set"]) is None:
            raise ConfigError(f"event at {e.get('at')} s sets {e['set']}, which has no mapping",
                              pm.file, "variables")
        e["set"] = mapped(e["set"])
    rec = cfg.get("record", {})
    if "variables" in rec:
        keep = [mapped(r) for r in rec["variables"]]
        left = [r for r, k in zip(rec["variables"], keep) if k is None]
        if left:
            notes.append(f"not recorded in their run (no mapping): {', '.join(left)}")
        rec["variables"] = [k for k in keep if k is not None]
    metrics = cfg.get("metrics", {})
    for key in list(metrics):
        v = metrics[key]
        if isinstance(v, dict) and key not in _WHOLE_TABLES:
            for sub in list(v):
                refs = [r for r in _refs(v[sub]) if "." in r]
                if any(mapped(r) is None for r in refs):
                    notes.append(_left_out(f"{key}.{sub}", refs, mapped))
                    del v[sub]
                else:
                    v[sub] = _rename(v[sub], mapped)
        else:
            refs = [r for r in _refs(v) if "." in r]
            if any(mapped(r) is None for r in refs):
                notes.append(_left_out(key, refs, mapped))
                del metrics[key]
            else:
                metrics[key] = _rename(v, mapped)
    plots = cfg.get("plots", {})
    def kept(refs):
        return [m for m in map(mapped, refs) if m is not None]

    for key in ("gates", "spectra"):
        if key in plots:
            plots[key] = kept(plots[key])
    if "panels" in plots:
        plots["panels"] = [p for p in map(kept, plots["panels"]) if p]
    return cfg, notes


_LEFT_OUT = re.compile(r"^figure (\S+) left out of their run \(needs (.*): no mapping\)$")


def _left_out(key: str, refs: list[str], mapped) -> str:
    """The note of a figure table left out of their run (read back by :func:`_missing`)."""
    return (f"figure {key} left out of their run (needs "
            f"{', '.join(r for r in refs if mapped(r) is None)}: no mapping)")


def _missing(notes: list[str], spec: dict, columns: list[str], data) -> dict:
    """Figure name -> the unmapped variables it needs, for the figure tables left out of
    their run (``notes`` of :func:`their_config`): a sub-table's figure is its key; what a
    top-level table gives is what our figures lose without it (computed on our record)."""
    from cosim.analysis import figures

    out = {}
    full = None
    for n in notes:
        m = _LEFT_OUT.match(n)
        if not m:
            continue
        key, needs = m.group(1), m.group(2)
        if "." in key:
            out[key.split(".", 1)[1]] = needs
            continue
        if full is None:
            full = set(figures.compute(spec, columns, data))
        lost = full - set(figures.compute({k: v for k, v in spec.items() if k != key}, columns, data))
        for name in lost:
            out.setdefault(name, needs)
    return out


def _rename(x, mapped):
    if isinstance(x, str) and "." in x:
        return mapped(x)
    if isinstance(x, list):
        return [_rename(v, mapped) for v in x]
    if isinstance(x, dict):
        return {k: _rename(v, mapped) for k, v in x.items()}
    return x


def _toml_key(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def map_error(e: ConfigError, pm: PlantMap, raw: dict, ours_raw: dict) -> ConfigError:
    """A ConfigError about their config (``raw``, made by :func:`their_config`), its key
    named as the map file has it: ``fmus[i].start.NAME`` of their instance is the map's
    ``start.NAME`` (a ``[start]`` entry), else the ``variables.OURS`` entry that carried
    our start value OURS onto their NAME. Any other error is returned as it is."""
    names = [f.get("name") for f in raw.get("fmus", [])]
    prefix = f"fmus[{names.index(pm.instance)}].start." if pm.instance in names else None
    if e.file != pm.file or not e.key or not prefix or not e.key.startswith(prefix):
        return e
    theirs = e.key[len(prefix):]
    if theirs in pm.start:
        key = f"start.{_toml_key(theirs)}"
    else:
        ours_start = next((f.get("start", {}) for f in ours_raw.get("fmus", []) if f.get("name") == pm.instance), {})
        ours = next((n for n, en in pm.entries.items() if en.theirs == theirs and n in ours_start), None)
        if ours is None:
            return e
        key = f"variables.{_toml_key(ours)}"
    return ConfigError(e.message, pm.file, key)


#: What :func:`report` writes into the comparison's folder.
REPORT_FILES = ("compare.json", "compare.md", "compare.png")


def check_signals(pm: PlantMap, ours_cfg, mds: dict) -> None:
    """A ConfigError, before anything runs, for a signal criterion naming a variable our
    scenario has not or does not record (the figures' names are known after our run)."""
    from cosim.engine.fmi import variable_map

    recorded = None if ours_cfg.record is None else {".".join(r) for r in ours_cfg.record}
    file = pm.criteria.file or pm.file
    for c in pm.criteria.signals:
        inst, _, var = c.signal.partition(".")
        key = f'criteria.signals."{c.signal}"'
        if inst not in mds:
            raise ConfigError(f"the scenario has no instance {inst!r}; instances: {', '.join(mds)}",
                              file, key)
        names = variable_map(mds[inst])
        if var not in names:
            near = config.near_names(var, names)
            raise ConfigError(f"our {inst!r} has no variable {var!r}"
                              + (f" (similar: {', '.join(near)})" if near else
                                 f"; its variables: {', '.join(list(names)[:12])}"
                                 + ("..." if len(names) > 12 else "")), file, key)
        if recorded is not None and c.signal not in recorded:
            raise ConfigError(f"{c.signal} is not recorded by the scenario ([record] variables)", file, key)


def their_plant(pm: PlantMap, ours_cfg, plant: str):
    """(path, model description) of the FMU that replaces ``pm.instance`` in ``ours_cfg``, checked against the map; a ConfigError naming the map or ``--plant`` if not."""
    if pm.instance not in [f.name for f in ours_cfg.fmus]:
        raise ConfigError(f"the scenario has no instance {pm.instance!r}; instances: "
                          f"{', '.join(f.name for f in ours_cfg.fmus)}", pm.file, "instance")
    plant_path = Path(plant)
    if not plant_path.is_file():
        raise ConfigError(f"FMU not found: {plant}", key="--plant")
    try:  # the archive first (caps, member paths), as for every FMU a run loads
        theirs_md = archive.read_checked(plant_path)
    except ValueError as e:
        raise ConfigError(str(e), key="--plant") from None
    return plant_path, theirs_md


def report(out: Path, ours_cfg, a: dict, b: dict, pm: PlantMap, plant_path: Path, notes: list[str],
           plots: bool = True, junit=None) -> dict:
    """The comparison of two finished runs in ``out/ours`` and ``out/theirs`` (``a``, ``b``:
    their run.json; theirs may have failed): the verdicts of the map's criteria
    (:mod:`cosim.interop.criteria`), written to compare.json, compare.md, compare.png and
    the JUnit XML file ``junit`` (if given), and returned."""
    from cosim.engine.recorder import read_csv

    if b["status"] == "terminated":
        notes.append(f"their run ended early: {(b.get('terminated') or {}).get('message', '?').splitlines()[0]}")
    elif b["status"] != "ok":
        notes.append(f"their run {b['status']}: {(b.get('error') or {}).get('message', '?').splitlines()[0]}")
    ca, da = read_csv(out / "ours" / "results.csv")
    try:
        cb, db = read_csv(out / "theirs" / "results.csv")
    except (OSError, ValueError):   # their run ended before writing its header
        cb, db = ["time"], np.zeros((0, 1))
    pairs = _column_pairs(ca, cb, pm)
    diffs = _differences(ca, da, cb, db, pairs)
    fig_a, fig_b = a.get("metrics", {}), b.get("metrics", {})
    criteria = pm.criteria
    crit.check_names(criteria, criteria.file or pm.file, fig_a, fig_a.get("metric_errors") or {}, ca)

    needs = None

    def why_missing(name):
        nonlocal needs
        errs = fig_b.get("metric_errors") or {}
        if name in errs or "all" in errs:
            return f"their run could not compute it: {errs.get(name, errs.get('all'))}"
        if b["status"] not in ("ok", "terminated"):
            return f"their run ended {b['status']!r}"
        if needs is None:
            needs = _missing(notes, ours_cfg.metrics or {}, ca, da)
        if name in needs:
            return f"it needs {needs[name]}, which the map leaves out (their FMU may lack it)"
        return "their run has no such figure"

    verdicts = crit.judge_figures(criteria, fig_a, fig_b, why_missing)
    by_ours = {p[0]: p for p in pairs}
    signal_diffs = {}
    for c in criteria.signals:
        p = by_ours.get(c.signal)
        if p is None:
            e = pm.entries.get(c.signal.split(".", 1)[1]) if c.signal.startswith(pm.instance + ".") else None
            diff = (f"their run records no {pm.instance}.{e.theirs}" if e is not None
                    else f"the map gives {c.signal} no counterpart in their FMU"
                    if c.signal.startswith(pm.instance + ".") else f"their run records no {c.signal}")
        else:
            yb = db[:, cb.index(p[1])]
            diff = crit.signal_difference(c, da[:, 0], da[:, ca.index(p[0])], db[:, 0],
                                          p[2].to_ours(yb) if p[2] else yb)
        signal_diffs[c] = diff
        verdicts.append(crit.judge_signal(c, diff))
    verdict, why = crit.overall(verdicts, b["status"], a["status"])
    figures = []
    for k in fig_a:
        if k in ("wall_s", "metric_errors") or not isinstance(fig_a[k], (int, float)):
            continue
        vb = fig_b.get(k)
        figures.append({"figure": k, "ours": fig_a[k], "theirs": vb if isinstance(vb, (int, float)) else None})
    result = {"verdict": verdict, "why": why,
              "scenario": ours_cfg.scenario or ours_cfg.file, "plant": str(plant_path),
              "map": pm.file, "instance": pm.instance,
              "criteria_given": criteria.given, "criteria_file": criteria.file if criteria.given else None,
              "criteria": verdicts,
              "status": [a["status"], b["status"]],
              "wall_s": [a.get("wall_s"), b.get("wall_s")], "figures": figures,
              "differences": diffs, "notes": notes + [f"note (their run): {n}" for n in b.get("notices", [])]}
    if plots and len(db) and (diffs or criteria.signals):
        try:   # a plot must never lose the verdict
            result["plot"] = str(_overlay(out / "compare.png", ca, da, cb, db, pairs, diffs, pm,
                                          plant_path.name, a.get("units") or {}, signal_diffs))
        except Exception as e:  # noqa: BLE001 - whatever matplotlib raises, the report stands
            result["notes"].append(f"compare.png not drawn: {type(e).__name__}: {e}")
    (out / "compare.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    _write_md(out / "compare.md", result)
    if junit is not None:
        crit.write_junit(junit, result)
    return result


def _column_pairs(ca, cb, pm: PlantMap) -> list[tuple[str, str, Entry | None]]:
    """(our column, their column, entry) of every recorded signal present in both runs."""
    inst = pm.instance
    pairs = []
    for c in ca[1:]:
        if c.startswith(inst + "."):
            e = pm.entries.get(c.split(".", 1)[1])
            if e and f"{inst}.{e.theirs}" in cb:
                pairs.append((c, f"{inst}.{e.theirs}", e))
        elif c in cb:
            pairs.append((c, c, None))
    return pairs


def _differences(ca, da, cb, db, pairs) -> list[dict]:
    """Per pair: largest |ours - theirs| (theirs in our units), when, and the RMS; the
    largest first."""
    ta, tb = da[:, 0], db[:, 0]
    if len(ta) == 0 or len(tb) == 0:   # a run that ended before its first row
        return []
    same_grid = len(ta) == len(tb) and np.array_equal(ta, tb)
    rows = []
    for a, b, e in pairs:
        ya = da[:, ca.index(a)]
        yb = db[:, cb.index(b)]
        if e is not None:
            yb = e.to_ours(yb)
        if not same_grid:
            yb = np.interp(ta, tb, yb)
        d = np.abs(ya - yb)
        k = int(np.argmax(d)) if d.size else 0
        scale = float(np.max(np.abs(ya))) if ya.size else 0.0
        rows.append({"ours": a, "theirs": b, "max_abs": float(d[k]) if d.size else 0.0,
                     "at_s": float(ta[k]) if d.size else 0.0, "rms": float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0,
                     "max_rel_to_peak": float(d[k] / scale) if scale else None,
                     "rows_differing": int(np.count_nonzero(d))})
    rows.sort(key=lambda r: -(r["max_rel_to_peak"] if r["max_rel_to_peak"] is not None else r["max_abs"]))
    return rows


def _write_md(path: Path, r: dict) -> None:
    n = {k: sum(1 for v in r["criteria"] if v["verdict"] == k) for k in (crit.PASS, crit.FAIL, crit.NOT_COMPARED)}
    lines = [f"# {r['scenario']}: our {r['instance']} vs {r['plant']}", "",
             f"**Verdict: {r['verdict'].upper()}** ({n[crit.PASS]} passed, {n[crit.FAIL]} failed, "
             f"{n[crit.NOT_COMPARED]} not compared; "
             + (f"criteria from {r['criteria_file']}" if r["criteria_given"] else
                f"no [criteria] given: every figure within {crit.DEFAULT_REL:.0%} of ours")
             + ")", ""]
    lines += [f"- {w}" for w in r["why"]] + ([""] if r["why"] else [])
    lines += ["| criterion | verdict | detail |", "|---|---|---|"]
    for v in r["criteria"]:
        lines.append(f"| {v['criterion']} | {v['verdict']} | {crit.describe(v).split(': ', 1)[1]} |")
    lines += ["", "## Figures", "",
              "| figure | ours | theirs | theirs - ours |", "|---|---|---|---|"]
    for f in r["figures"]:
        d = f["theirs"] - f["ours"] if f["theirs"] is not None else None
        lines.append(f"| {f['figure']} | {f['ours']:.6g} | "
                     f"{'' if f['theirs'] is None else format(f['theirs'], '.6g')} | "
                     f"{'' if d is None else format(d, '.3g')} |")
    lines += ["", "## Largest trajectory differences (theirs in our units, over the whole run, the largest "
              "relative to our peak first)", "",
              "| ours | theirs | max abs | at (s) | RMS | max / our peak | rows differing |",
              "|---|---|---|---|---|---|---|"]
    for d in r["differences"][:15]:
        rel = "" if d["max_rel_to_peak"] is None else f"{d['max_rel_to_peak']:.3g}"
        lines.append(f"| {d['ours']} | {d['theirs']} | {d['max_abs']:.3g} | {d['at_s']:.6g} | "
                     f"{d['rms']:.3g} | {rel} | {d['rows_differing']} |")
    if r["notes"]:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in r["notes"]]
    path.write_text("\n".join(lines) + "\n")


def _overlay(path: Path, ca, da, cb, db, pairs, diffs, pm: PlantMap, plant_name: str,
             units: dict | None = None, signal_diffs: dict | None = None) -> Path:
    """Per signal, ours (solid) and theirs (dashed, in our units: ``units`` from our
    run.json), and below it ``theirs - ours`` with the criterion's bound drawn (``±max``;
    the RMS bound in the legend) and the largest difference marked. The signals with
    criteria come first (over their window), then the mapped outputs of the instance and
    the controller signals that differ most (over the last 20 % of the run); six at most."""
    from cosim.analysis.plots import _discrete, _integer_axis, _outside_legend, plt, save

    units = units or {}
    signal_diffs = signal_diffs or {}
    inst = pm.instance
    by_ours = {p[0]: p for p in pairs}
    rules: dict[str, list] = {}
    for c in signal_diffs:
        rules.setdefault(c.signal, []).append(c)
    chosen = [s for s in rules]
    plant_pairs = [p[0] for p in pairs if p[0].startswith(inst + ".") and p[0] not in rules]
    order = {d["ours"]: i for i, d in enumerate(diffs)}
    others = sorted((p[0] for p in pairs if not p[0].startswith(inst + ".") and p[0] not in rules),
                    key=lambda n: order.get(n, 0))
    chosen += plant_pairs[:max(0, 4 - len(chosen))]
    chosen += others[:max(0, 6 - len(chosen))]
    chosen = chosen[:max(6, len(rules))]
    t = da[:, 0]
    lo = t[-1] - 0.2 * (t[-1] - t[0])
    fig, axes = plt.subplots(2 * len(chosen), 1, figsize=(10, 2.6 * len(chosen) + 0.6), squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1] * len(chosen)})
    for j, name in enumerate(chosen):
        ax, axd = axes[2 * j, 0], axes[2 * j + 1, 0]
        cs = rules.get(name, [])
        window = next((c.window for c in cs if c.window), None) or ((t[0], t[-1]) if cs else (lo, t[-1]))
        window = (max(window[0], t[0]), min(window[1], t[-1]))   # drawn where our run is
        if not window[0] < window[1]:
            window = (t[0], t[-1])
        shift = cs[0].shift if cs else 0.0
        wa = (t >= window[0]) & (t <= window[1])
        unit = units.get(name, "")
        label = f"{name}\n[{unit}]" if unit else name
        if name in by_ours:
            a, b, e = by_ours[name]
            ya = da[:, ca.index(a)]
            yb = db[:, cb.index(b)]
            yb = e.to_ours(yb) if e else yb
            tb = db[:, 0]
            wb = (tb >= window[0] + shift) & (tb <= window[1] + shift)
            ax.plot(t[wa] * 1e3, ya[wa], lw=1.0, label=f"ours: {a}")
            ax.plot((tb[wb] - shift) * 1e3, yb[wb], "--", lw=1.0,
                    label=f"theirs: {b}" + (f" (drawn {abs(shift) * 1e6:g} us "
                                            f"{'earlier' if shift > 0 else 'later'})" if shift else ""))
            if _discrete(ya[wa]):
                _integer_axis(ax)
            d = signal_diffs.get(cs[0]) if cs else None
            if d is None and len(tb):
                sel = wa & (t + shift >= tb[0]) & (t + shift <= tb[-1])
                d = (t[sel], np.interp(t[sel] + shift, tb, yb) - ya[sel])
            if isinstance(d, tuple) and len(d[0]):
                axd.plot(d[0] * 1e3, d[1], lw=0.8, color="0.3", label="theirs - ours")
                k = int(np.argmax(np.abs(d[1])))
                axd.plot(d[0][k] * 1e3, d[1][k], "x", color="C3", ms=7,
                         label=f"largest |difference| {abs(d[1][k]):.3g}")
        else:
            ax.text(0.5, 0.5, f"not compared: {signal_diffs.get(cs[0]) if cs else '?'}", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8)
        for c in cs:
            d = signal_diffs.get(c)
            if not isinstance(d, tuple):
                state, value = "not compared", None
            else:
                value = float(np.max(np.abs(d[1])) if c.measure == "max" else np.sqrt(np.mean(d[1] ** 2)))
                state = "pass" if value <= c.bound else "FAIL"
            if c.measure == "max":
                for sign in (1, -1):
                    axd.axhline(sign * c.bound, color={"pass": "C2", "FAIL": "C3"}.get(state, "0.5"), ls="--",
                                lw=1.0, label=f"bound \u00b1{c.bound:g} ({state})" if sign > 0 else None)
            else:
                axd.plot([], [], " ", label=(f"RMS {value:.3g}, " if value is not None else "")
                         + f"bound {c.bound:g} ({state})")
        ax.set_ylabel(label, fontsize=8)
        axd.set_ylabel("difference", fontsize=8)
        for x in (ax, axd):
            x.set_xlim(window[0] * 1e3, window[1] * 1e3)
            x.grid(alpha=0.3)
            if x.get_legend_handles_labels()[0]:
                _outside_legend(x)
    axes[-1, 0].set_xlabel("time (ms)")
    axes[0, 0].set_title(f"our {inst} (solid) vs {plant_name} (dashed), and their difference with its bound",
                         fontsize=9)
    return save(fig, path, dpi=100)
