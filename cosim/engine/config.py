"""Experiment configs: TOML in, a validated :class:`Config` out, before any FMU is loaded.

A config (one file per experiment; the built-in scenarios are examples)::

    description = "..."
    stop_time = 0.1              # s
    tick = 1e-9                  # s, the master's time quantum (default 1 ns)
    align_events = true          # land fine-rate steps on nextEventTime edges (default)
    timeout = 600                # wall seconds a run may take (default: no limit)
    allow_nonfinite = []         # "instance.variable" that may be NaN or inf (default: none:
                                 # the first non-finite value read or connected stops the run)

    [variables]                  # scenario variables, overridable with --set NAME=VALUE
    Ts = 100e-6                  # the comment is what `cosim show` prints beside it

    [units]                      # a variable's unit: shown, and --set Ts=100us is 100e-6
    Ts = "s"                     # (cosim.engine.units: s, Hz, A, V, Ohm, H, rad/s, ...)

    [[fmus]]
    name = "plant"               # instance name (no dots)
    fmu = "vsi_rl"               # a built-in FMU name or a path (relative to this file)
    step = "$Ts / 5"             # s; "$name" expressions use [variables]
    delay = 0                    # samples of computation delay: 0 (stepped before the
                                 # FMUs it feeds, output acting at once) or 1 (the default
                                 # for a controller)
    # role = "controller"        # or "component"; default: a controller if it declares a
                                 # parameter Ts and is not an event source (cosim.engine.roles)
    # event_output = "nextEventTime"  # the Real output reporting its next switching
                                 # instant ("" for none); default: nextEventTime if it has one
    # compensation = "two_step"  # a controller's Boolean delay-compensation parameter,
                                 # reported in run.json; default: two_step
    [fmus.start]                 # start values of parameters and inputs
    R = 10.0

    [[connections]]
    from = "ctrl.Sa"             # split on the first dot: instance, variable
    to = "plant.Sa"              # (so "plant.inverter.S[1]" is variable "inverter.S[1]")
    factor = 1.0                 # optional, SSP's linear transformation:
    offset = 0.0                 #   to = factor * from + offset (Real/Integer only)
    threshold = 0.5              # optional: to a Boolean input, true when the (transformed)
                                 # value > threshold (default 0.5); see cosim.engine.convert

    [[events]]
    at = 0.05                    # s, a whole number of ticks
    set = "ctrl.I_ref"           # an input (not driven by a connection) or tunable parameter
    value = 5.0

    [record]
    step = 20e-6                 # s (default: the finest FMU step)
    variables = ["plant.ia"]     # default: every output of every FMU
    edges = false                # also a row at every event-aligned edge (time not uniform)

    [metrics]                    # see cosim.analysis.figures
    f1 = 50.0
    ...

Values may be strings with ``$name`` references and + - * / ( ): ``"$Ts / 5"``. Every error
is a :class:`ConfigError` naming the file and the key.
"""
from __future__ import annotations

import ast
import copy
import math
import operator
import re
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from cosim.engine.errors import ConfigError
from cosim.engine.roles import ROLES
from cosim.engine.units import UNITS, convert, split

DEFAULT_TICK = 1e-9
_KNOWN_TOP = {"description", "stop_time", "tick", "align_events", "timeout", "allow_nonfinite",
              "variables", "units", "fmus", "connections", "events", "record", "metrics", "plots"}
_KNOWN_FMU = {"name", "fmu", "step", "delay", "start", "role", "event_output", "compensation"}
_KNOWN_CONNECTION = {"from", "to", "factor", "offset", "threshold"}


@dataclass
class FmuSpec:
    name: str
    fmu: str                     # as written
    step: int                    # ticks
    start: dict = field(default_factory=dict)
    delay: int | None = None     # None: decided once the model description is known
    path: Path | None = None     # resolved FMU file
    builtin: str | None = None
    # the conventions the master relies on, if the config states them (None: inferred from
    # the model description, cosim.engine.roles)
    role: str | None = None      # "controller" or "component"
    event_output: str | None = None  # the Real output reporting the next edge ("": none)
    compensation: str | None = None  # a controller's Boolean delay-compensation parameter


@dataclass
class Connection:
    src: tuple[str, str]
    dst: tuple[str, str]
    key: str
    factor: float = 1.0
    offset: float = 0.0
    threshold: float | None = None   # None: the default of cosim.engine.convert for Boolean inputs

    @property
    def transformed(self) -> bool:
        return self.factor != 1.0 or self.offset != 0.0


@dataclass
class Event:
    at: int                      # ticks
    target: tuple[str, str]
    value: object
    key: str


@dataclass
class Config:
    file: str
    raw: dict
    variables: dict
    stop: int                    # ticks
    tick: float
    fmus: list[FmuSpec]
    connections: list[Connection]
    events: list[Event]
    record_step: int | None
    record: list[tuple[str, str]] | None
    metrics: dict
    record_edges: bool = False
    align_events: bool = True
    scenario: str | None = None
    timeout: float | None = None   # wall seconds a run may take (None: no limit)
    allow_nonfinite: frozenset = frozenset()   # (instance, variable) that may be NaN/inf
    origins: dict = field(default_factory=dict)  # config key -> the --set its value came from
    limits: bool = True          # refuse runs beyond cosim.engine.check's LIMITS (--no-limits)
    units: dict = field(default_factory=dict)    # scenario variable -> its unit ([units])
    files: list = field(default_factory=list)    # the config files read, extended ones first
    echo: list = field(default_factory=list)     # "--set Ts=300us: Ts = 0.0003 s", once each

    def fmu(self, name: str) -> FmuSpec:
        return next(f for f in self.fmus if f.name == name)

    @property
    def record_every(self) -> int:
        """The record grid's step, ticks: ``[record] step``, else the finest FMU step."""
        return self.record_step or min(f.step for f in self.fmus)

    def t(self, ticks: int) -> float:
        return ticks * self.tick


# -- values ------------------------------------------------------------------------------
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.USub: operator.neg, ast.UAdd: operator.pos}
MAX_EXPRESSION = 500        # characters of one "$..." expression
MAX_DEPTH = 40              # nesting of operators and parentheses in it
MAX_INT = 2**63             # an integer result beyond +-2^63 is an error (no FMI integer holds it)
MAX_TICKS = 10**30          # a time beyond this many ticks is refused (ticks * tick stays a float)
MAX_NAME = 100              # characters of an instance name (it names folders and files)
_REF = re.compile(r"\$\{?([A-Za-z_]\w*)\}?")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _evaluate(text: str, variables: dict, where: str, file: str):
    """A ``"$..."`` value: ``"$name"`` alone is the variable as it is (a string, a bool);
    anything else is arithmetic on numbers (+ - * / and parentheses), of bounded length and
    depth, whose every step must stay finite (and integers within +-2^63)."""
    whole = re.fullmatch(r"\$\{?([A-Za-z_]\w*)\}?", text.strip())
    if whole and whole.group(1) in variables and not _is_number(variables[whole.group(1)]):
        value = variables[whole.group(1)]
        if isinstance(value, str) and "$" in value:
            raise ConfigError(f"cannot evaluate {text!r}: ${whole.group(1)} is not known yet: a variable may "
                              "use only the variables above it (and never itself)", file, where)
        return value  # "$name" alone: the variable as it is (a string, a bool)
    if len(text) > MAX_EXPRESSION:
        raise ConfigError(f"expression of {len(text)} characters; at most {MAX_EXPRESSION}", file, where)
    expr = _REF.sub(r"\1", text)

    shown = repr(text if len(text) <= 80 else text[:60] + "...")

    def fail(why):
        raise ConfigError(f"cannot evaluate {shown}: {why}", file, where)

    def checked(value):
        if isinstance(value, float) and not math.isfinite(value):
            fail(f"the result is {value} (it overflows)" if not math.isnan(value) else "the result is nan")
        if isinstance(value, int) and abs(value) > MAX_INT:
            fail("an integer beyond +-2^63")
        return value

    def ev(node, depth=0):
        if depth > MAX_DEPTH:
            fail(f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, ast.Expression):
            return ev(node.body, depth + 1)
        if isinstance(node, ast.Constant) and _is_number(node.value):
            return checked(node.value)
        if isinstance(node, ast.Name):
            if node.id not in variables:
                raise ConfigError(f"unknown variable ${node.id} in {shown}; [variables] has "
                                  f"{', '.join(variables) or 'none'}", file, where)
            value = variables[node.id]
            if isinstance(value, str) and "$" in value:
                fail(f"${node.id} is not known yet: a variable may use only the variables above it "
                     "(and never itself)")
            if not _is_number(value):
                fail(f"${node.id} is {value!r}, not a number (arithmetic takes numbers only)")
            return checked(value)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            a, b = ev(node.left, depth + 1), ev(node.right, depth + 1)
            if isinstance(node.op, ast.Div) and b == 0:
                fail("division by zero")
            try:
                return checked(_OPS[type(node.op)](a, b))
            except OverflowError:
                fail("the result overflows")
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return checked(_OPS[type(node.op)](ev(node.operand, depth + 1)))
        fail("only numbers, $variables and + - * / ( )")

    try:
        tree = ast.parse(expr, mode="eval")
    except (SyntaxError, RecursionError, MemoryError, ValueError):
        fail("not an arithmetic expression")
    return ev(tree)


def _substitute(value, variables: dict, where: str, file: str, uses: dict | None = None):
    """``value`` with every ``"$..."`` string evaluated; ``uses`` (key -> variable names)
    collects which variables each key's expression read."""
    if isinstance(value, str) and "$" in value:
        if uses is not None:
            uses[where] = set(_REF.findall(value))
        return _evaluate(value, variables, where, file)
    if isinstance(value, dict):
        return {k: _substitute(v, variables, f"{where}.{k}" if where else k, file, uses)
                for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, variables, f"{where}[{i}]", file, uses) for i, v in enumerate(value)]
    return value


def parse_value(text: str):
    """A ``--set`` value: a TOML value (number, true/false, "string") or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError):   # ValueError: an integer of > 4300 digits
        return text


def to_ticks(seconds, tick: float, file: str, key: str, positive: bool = True) -> int:
    """Seconds -> whole ticks, or a ConfigError saying it is not a whole number of ticks."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds):
        raise ConfigError(f"expected a time in seconds, got {seconds!r:.60}", file, key)
    if positive and seconds <= 0:
        raise ConfigError(f"expected a time > 0 s, got {seconds!r}", file, key)
    if seconds < 0:
        raise ConfigError(f"expected a time >= 0 s, got {seconds!r}", file, key)
    # exact decimal arithmetic: 100e-6 / 1e-9 is 1e5 ticks even where the floats disagree
    try:
        n = Fraction(repr(float(seconds))) / Fraction(repr(float(tick)))
    except OverflowError:   # an integer too large for a float
        raise ConfigError(f"expected a time in seconds, got a number of {len(str(seconds))} digits", file, key) from None
    if n > MAX_TICKS:
        raise ConfigError(f"{seconds!r} s is more than the master counts ({float(MAX_TICKS) * tick:g} s at "
                          f"a tick of {tick:g} s)", file, key)
    k = round(n)
    if abs(n - k) > Fraction(1, 10**6):
        raise ConfigError(f"{seconds!r} s is not a whole number of ticks ({tick:g} s)", file, key)
    if k == 0 and seconds != 0:
        raise ConfigError(f"{seconds!r} s is shorter than one tick ({tick:g} s)", file, key)
    return int(k)


def transformation(table: dict, file: str, key: str) -> dict:
    """The ``factor``, ``offset`` and ``threshold`` a table gives (a connection, a map
    entry), as floats; a ConfigError for anything but a finite number."""
    nums = {}
    for k in ("factor", "offset", "threshold"):
        if k in table:
            v = table[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"expected a finite number, got {v!r}", file, f"{key}.{k}")
            nums[k] = float(v)
    return nums


def _split(ref, file: str, key: str) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref or ref.startswith(".") or ref.endswith("."):
        raise ConfigError(f"expected 'instance.variable', got {ref!r}", file, key)
    inst, var = ref.split(".", 1)
    return inst, var


# -- loading -----------------------------------------------------------------------------
def _read_toml(path: Path) -> dict:
    file = str(path)
    if Path(path).is_dir():
        raise ConfigError("a folder, not a config file", file)
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"TOML syntax error: {e}", file) from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"not a TOML file (TOML is UTF-8 text; byte {e.start} is {e.object[e.start:e.start + 1]!r})",
                          file) from None
    except ValueError as e:   # an integer of more than 4300 digits
        raise ConfigError(f"cannot read: {e}", file) from None
    except OSError as e:
        raise ConfigError(f"cannot read: {e.strerror or e}", file) from None


def _deep(base: dict, child: dict) -> dict:
    out = dict(base)
    for k, v in child.items():
        out[k] = _deep(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def merge(base: dict, child: dict, file: str) -> dict:
    """``child`` over the config it extends: tables (variables, units, record, metrics,
    plots, an instance's start values) merged key by key, ``[[fmus]]`` merged by ``name``
    (a new name is a new instance), ``[[connections]]`` added to the base's, ``[[events]]``
    and ``allow_nonfinite`` replaced, any other key replaced."""
    out = copy.deepcopy(base)
    for k, v in child.items():
        if k == "extends":
            continue
        if k == "fmus" and isinstance(v, list) and isinstance(out.get("fmus"), list):
            names = [f.get("name") if isinstance(f, dict) else None for f in out["fmus"]]
            for i, f in enumerate(v):
                if not isinstance(f, dict) or not isinstance(f.get("name"), str):
                    raise ConfigError("expected a table with a name (an instance of the extended config, or a "
                                      "new one)", file, f"fmus[{i}]")
                if f["name"] in names:
                    j = names.index(f["name"])
                    out["fmus"][j] = _deep(out["fmus"][j], f)
                else:
                    out["fmus"].append(copy.deepcopy(f))
                    names.append(f["name"])
        elif k == "connections" and isinstance(v, list) and isinstance(out.get(k), list):
            out[k] = out[k] + copy.deepcopy(v)
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


MAX_EXTENDS = 10   # configs in one chain


def read_chain(path: Path, resolve=None) -> tuple[dict, list[Path]]:
    """The table of config ``path`` with every ``extends = "NAME"`` resolved (``resolve(name,
    file)`` -> the extended file: a scenario name or a path relative to ``file``), and the
    files read, extended ones first."""
    chain = [Path(path)]
    raw = _read_toml(path)
    tables = [raw]
    while "extends" in tables[-1]:
        file = str(chain[-1])
        name = tables[-1]["extends"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"expected a scenario name or a config path, got {name!r:.60}", file, "extends")
        if resolve is None:
            raise ConfigError("extends is not available here", file, "extends")
        base = Path(resolve(name, file))
        if any(base.resolve() == c.resolve() for c in chain):
            cycle = " -> ".join(str(c) for c in [*chain, base])
            raise ConfigError(f"a cycle: {cycle}", file, "extends")
        if len(chain) >= MAX_EXTENDS:
            raise ConfigError(f"more than {MAX_EXTENDS} configs extend one another", file, "extends")
        chain.append(base)
        table = _read_toml(base)
        for f in table.get("fmus", []) if isinstance(table.get("fmus"), list) else []:
            fmu = f.get("fmu") if isinstance(f, dict) else None   # a path: relative to the file naming it
            if isinstance(fmu, str) and (fmu.endswith(".fmu") or "/" in fmu) and not Path(fmu).is_absolute():
                f["fmu"] = str(base.resolve().parent / fmu)
        tables.append(table)
    merged = {k: v for k, v in tables[-1].items() if k != "extends"}
    for table, file in zip(reversed(tables[:-1]), reversed(chain[:-1])):
        merged = merge(merged, table, str(file))
    return merged, list(reversed(chain))


def load_toml(path: Path, sets: list[str] | None = None, builtin=(), resolve=None) -> Config:
    """Read and validate a TOML config file (and the configs it ``extends``, through
    ``resolve``: :func:`read_chain`); apply ``--set`` overrides. An ``fmu`` named in
    ``builtin`` is a built-in FMU (``FmuSpec.builtin``, its path found later by whoever
    builds it); any other is a path relative to the file that names it."""
    raw, files = read_chain(path, resolve)
    cfg = from_dict(raw, str(path), sets or [], base=Path(path).parent, builtin=builtin)
    cfg.files = files
    return cfg


_TOP_TYPES = {"description": (str, "a string"), "variables": (dict, "a table of name = value"),
              "fmus": (list, "a list of [[fmus]] tables"), "connections": (list, "a list of [[connections]] tables"),
              "events": (list, "a list of [[events]] tables"), "record": (dict, "a [record] table"),
              "metrics": (dict, "a [metrics] table"), "plots": (dict, "a [plots] table"),
              "units": (dict, "a table of variable = unit"),
              "allow_nonfinite": (list, "a list of 'instance.variable'")}
MIN_TICK, MAX_TICK = 1e-15, 1.0   # s: the master's time quantum (ticks are exact integers)


def from_dict(raw: dict, file: str, sets: list[str], base: Path, builtin=()) -> Config:
    """A validated :class:`Config` from a config's table ``raw`` (as TOML gives it): ``--set``
    overrides applied, ``$variables`` substituted, times in ticks, references checked
    against the instances (not yet against the FMUs: :mod:`cosim.engine.check`). An error
    in a value that came from a ``--set`` names that ``--set`` (``Config.origins``)."""
    origins: dict[str, str] = {}
    try:
        cfg = _from_dict(raw, file, sets, base, builtin, origins)
    except ConfigError as e:
        raise explain(e, origins) from None
    cfg.origins = origins
    return cfg


def explain(e: ConfigError, origins: dict) -> ConfigError:
    """``e`` naming the ``--set`` its key's value came from, if it came from one."""
    best = key_prefix(e.key, origins)
    if best is None:
        return e
    return ConfigError(f"{e.message} (in {e.key})", e.file, origins[best])


def key_prefix(key: str | None, keys) -> str | None:
    """The longest of ``keys`` that is ``key`` or a table or list above it (``fmus[0]`` for
    ``fmus[0].start.R``), or None."""
    if key is None:
        return None
    return max((k for k in keys if key == k or key.startswith((k + ".", k + "["))), key=len, default=None)


def _from_dict(raw: dict, file: str, sets: list[str], base: Path, builtin, origins: dict) -> Config:
    raw = copy.deepcopy(raw)
    known_keys(raw, _KNOWN_TOP, file)
    for k, (typ, what) in _TOP_TYPES.items():
        if k in raw and not isinstance(raw[k], typ):
            raise ConfigError(f"expected {what}, got {raw[k]!r:.60}", file, k)
    for k in ("fmus", "connections", "events"):
        for i, x in enumerate(raw.get(k, [])):
            if not isinstance(x, dict):
                raise ConfigError(f"expected a table, got {x!r:.60}", file, f"{k}[{i}]")
    variables = dict(raw.get("variables", {}))
    units = raw.pop("units", {})
    for k, u in units.items():
        if k not in variables:
            raise ConfigError(f"not a variable of [variables] ({', '.join(variables) or 'none'})", file, f"units.{k}")
        if u not in UNITS:
            raise ConfigError(f"unknown unit {u!r}; expected one of {', '.join(UNITS)}", file, f"units.{k}")
    fmus_raw = raw.get("fmus")
    if not isinstance(fmus_raw, list) or not fmus_raw:
        raise ConfigError("expected at least one [[fmus]] table", file, "fmus")
    echo: list[str] = []
    _apply_sets(sets, variables, fmus_raw, file, origins, units, echo)
    set_vars = {name[len("variables."):]: o for name, o in origins.items() if name.startswith("variables.")}
    for k, v in variables.items():
        if isinstance(v, str) and "$" in v:
            used = set(_REF.findall(v))
            try:
                variables[k] = _evaluate(v, variables, f"variables.{k}", file)
            except ConfigError as e:  # an error in a variable computed from a --set one
                hit = sorted(used & set(set_vars))
                raise (explain(e, {f"variables.{k}": set_vars[hit[0]]}) if hit else e) from None
            for name in sorted(used & set(set_vars)):
                set_vars.setdefault(k, set_vars[name])
    uses: dict[str, set] = {}
    body = {k: v for k, v in raw.items() if k != "variables"}
    try:
        body = _substitute(body, variables, "", file, uses)
    except ConfigError as e:
        _name_set_origins(uses, set_vars, origins)
        raise explain(e, origins) from None
    _name_set_origins(uses, set_vars, origins)
    resolved = dict(body, variables=variables)

    tick = body.get("tick", DEFAULT_TICK)
    if not _is_number(tick) or not math.isfinite(tick) or not MIN_TICK <= tick <= MAX_TICK:
        raise ConfigError(f"expected a tick from {MIN_TICK:g} s to {MAX_TICK:g} s, got {tick!r}", file, "tick")
    if "stop_time" not in body:
        raise ConfigError("missing (expected the stop time in seconds, > 0)", file, "stop_time")
    stop = to_ticks(body["stop_time"], tick, file, "stop_time")
    fmus = _fmu_specs(body["fmus"], tick, file)
    _resolve_paths(fmus, file, base, builtin)
    ref = _referrer({f.name for f in fmus}, file)
    connections = _connections(body.get("connections", []), ref, file)
    events = _events(body.get("events", []), ref, tick, stop, file)
    rec = body.get("record", {})
    record_step = to_ticks(rec["step"], tick, file, "record.step") if "step" in rec else None
    record = None
    if "variables" in rec:
        if not isinstance(rec["variables"], list):
            raise ConfigError(f"expected a list of 'instance.variable', got {rec['variables']!r:.60}", file,
                              "record.variables")
        record = [ref(v, f"record.variables[{i}]") for i, v in enumerate(rec["variables"])]
    align = body.get("align_events", True)
    if not isinstance(align, bool):
        raise ConfigError(f"expected true or false, got {align!r}", file, "align_events")
    edges = rec.get("edges", False)
    if not isinstance(edges, bool):
        raise ConfigError(f"expected true or false, got {edges!r}", file, "record.edges")
    known_keys(rec, ("step", "variables", "edges"), file, "record")
    timeout = body.get("timeout")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        raise ConfigError(f"expected wall seconds > 0, got {timeout!r}", file, "timeout")
    nonfinite = body.get("allow_nonfinite", [])
    if not isinstance(nonfinite, list):
        raise ConfigError("expected a list of 'instance.variable'", file, "allow_nonfinite")
    nonfinite = frozenset(ref(v, f"allow_nonfinite[{i}]") for i, v in enumerate(nonfinite))
    return Config(file=file, raw=resolved, variables=variables, stop=stop, tick=tick, fmus=fmus,
                  connections=connections, events=events, record_step=record_step,
                  record=record, metrics=body.get("metrics", {}), record_edges=edges,
                  align_events=align, timeout=None if timeout is None else float(timeout),
                  allow_nonfinite=nonfinite, units=dict(units), echo=echo)


def _name_set_origins(uses: dict, set_vars: dict, origins: dict) -> None:
    """Every key whose expression read a variable given (or computed from one given) by
    ``--set`` comes from that ``--set``."""
    for key, names in uses.items():
        hit = sorted(n for n in names if n in set_vars)
        if hit:
            origins.setdefault(key, set_vars[hit[0]])


def near_names(name: str, names) -> list[str]:
    """Up to five of ``names`` that look like ``name``: the same but for case and ``_``,
    one holding the other, or close in spelling (difflib)."""
    import difflib

    def fold(s):
        return s.lower().replace("_", "")

    names = list(names)
    key = fold(name)
    same = [n for n in names if fold(n) == key]
    holds = [n for n in names if len(key) > 1 and len(fold(n)) > 1 and (key in fold(n) or fold(n) in key)]
    folded = {fold(n): n for n in names}
    close = [folded[m] for m in difflib.get_close_matches(key, list(folded), n=5, cutoff=0.7)]
    return list(dict.fromkeys(same + close + holds))[:5]


def _short(text: str) -> str:
    return text if len(text) <= 40 else text[:30] + f"... ({len(text)} characters)"


def _apply_sets(sets: list[str], variables: dict, fmus_raw: list, file: str, origins: dict,
                units: dict | None = None, echo: list | None = None) -> None:
    """``--set``: a scenario variable first, then ``instance.variable`` (a start value).
    ``origins`` gets, per variable name or start-value key, the ``--set`` that gave it. A
    value with a unit suffix (``100us``) is converted to the variable's declared unit
    (:mod:`cosim.engine.units`) and the conversion appended to ``echo``."""
    units = units or {}
    names = [f.get("name") for f in fmus_raw if isinstance(f, dict)]
    for s in sets:
        if "=" not in s:
            raise ConfigError(f"--set expects NAME=VALUE, got {s!r}", file, "--set")
        k, v = (x.strip() for x in s.split("=", 1))
        value = parse_value(v)
        quantity = split(v) if isinstance(value, str) else None
        if k in variables and quantity:
            if k not in units:
                if _is_number(variables[k]):
                    raise ConfigError(f"{k} has no unit declared ([units] of {Path(file).name}): give a plain "
                                      "number (SI)", file, f"--set {s}")
            else:
                try:
                    value = convert(*quantity, units[k])
                except ValueError as e:
                    raise ConfigError(f"{k} is in {units[k]}: {e}", file, f"--set {s}") from None
                if echo is not None:
                    echo.append(f"--set {k}={v}: {k} = {value!r} {units[k]}")
        elif quantity and "." in k:
            raise ConfigError("a unit suffix is for the scenario variables that declare a unit; give a start "
                              "value in the FMU variable's own unit (cosim inspect shows it) as a plain number",
                              file, f"--set {s}")
        if k in variables:
            variables[k] = value
            origins[f"variables.{k}"] = f"--set {k}={_short(v)}"
        elif "." in k and k.split(".", 1)[0] in names:
            inst, var = k.split(".", 1)
            f = fmus_raw[names.index(inst)]
            if not isinstance(f.get("start", {}), dict):
                raise ConfigError("expected a table of variable = value", file, f"fmus[{names.index(inst)}].start")
            f.setdefault("start", {})[var] = value
            origins[f"fmus[{names.index(inst)}].start.{var}"] = f"--set {k}={_short(v)}"
        else:
            near = near_names(k, variables)
            hint = f"; did you mean {' or '.join(near)}?" if near else ""
            raise ConfigError(f"not a scenario variable ({', '.join(variables) or 'none'}) nor "
                              f"instance.variable of an instance ({', '.join(map(str, names))}){hint}",
                              file, f"--set {s}")


def known_keys(table: dict, known, file: str, prefix: str = "") -> None:
    """A ConfigError naming the first key of ``table`` not in ``known`` (as
    ``prefix.key``), with the keys that are."""
    bad = sorted(set(table) - set(known))
    if bad:
        raise ConfigError(f"unknown key; expected {', '.join(sorted(known))}", file,
                          f"{prefix}.{bad[0]}" if prefix else bad[0])


def _fmu_specs(fmus_raw: list, tick: float, file: str) -> list[FmuSpec]:
    fmus: list[FmuSpec] = []
    for i, f in enumerate(fmus_raw):
        key = f"fmus[{i}]"
        if not isinstance(f, dict):
            raise ConfigError("expected a table", file, key)
        known_keys(f, _KNOWN_FMU, file, key)
        name = f.get("name")
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or len(name) > MAX_NAME:
            raise ConfigError(f"expected an instance name of ASCII letters, digits and _ (not first; "
                              f"no dots; at most {MAX_NAME}), got {name!r:.60}",
                              file, f"{key}.name")
        if name in [x.name for x in fmus]:
            raise ConfigError(f"duplicate instance name {name!r}", file, f"{key}.name")
        if not isinstance(f.get("fmu"), str):
            raise ConfigError("expected a built-in FMU name or a path to a .fmu", file, f"{key}.fmu")
        if "step" not in f:
            raise ConfigError("missing (expected the communication step in seconds)", file, f"{key}.step")
        step = to_ticks(f["step"], tick, file, f"{key}.step")
        delay = f.get("delay")
        if delay is not None and (isinstance(delay, bool) or delay not in (0, 1)):
            raise ConfigError(f"expected 0 or 1 (samples of computation delay), got {delay!r}",
                              file, f"{key}.delay")
        start = f.get("start", {})
        if not isinstance(start, dict):
            raise ConfigError("expected a table of variable = value", file, f"{key}.start")
        role = f.get("role")
        if role is not None and role not in ROLES:
            raise ConfigError(f"expected one of {', '.join(ROLES)}, got {role!r}", file, f"{key}.role")
        for k in ("event_output", "compensation"):
            if k in f and not isinstance(f[k], str):
                raise ConfigError(f"expected a variable name (\"\" for none), got {f[k]!r}", file, f"{key}.{k}")
        fmus.append(FmuSpec(name=name, fmu=f["fmu"], step=step, start=start, delay=delay, role=role,
                            event_output=f.get("event_output"), compensation=f.get("compensation")))
    return fmus


def _referrer(instances: set, file: str):
    """``ref(value, key)``: ``"instance.variable"`` -> (instance, variable) of a known instance."""
    def ref(value, key):
        inst, var = _split(value, file, key)
        if inst not in instances:
            raise ConfigError(f"unknown instance {inst!r} in {value!r}; instances: "
                              f"{', '.join(sorted(instances))}", file, key)
        return inst, var
    return ref


def _connections(table: list, ref, file: str) -> list[Connection]:
    connections = []
    for i, c in enumerate(table):
        key = f"connections[{i}]"
        if not isinstance(c, dict) or "from" not in c or "to" not in c:
            raise ConfigError("expected a table with 'from' and 'to'", file, key)
        known_keys(c, _KNOWN_CONNECTION, file, key)
        nums = transformation(c, file, key)
        connections.append(Connection(ref(c["from"], f"{key}.from"), ref(c["to"], f"{key}.to"), key,
                                      **nums))
    seen = {}
    for c in connections:
        if c.dst in seen:
            raise ConfigError(f"input {'.'.join(c.dst)} is already driven by {seen[c.dst]}", file, c.key)
        seen[c.dst] = c.key
    return connections


def _events(table: list, ref, tick: float, stop: int, file: str) -> list[Event]:
    events = []
    for i, e in enumerate(table):
        key = f"events[{i}]"
        if not isinstance(e, dict) or not {"at", "set", "value"} <= set(e):
            raise ConfigError("expected a table with 'at', 'set' and 'value'", file, key)
        known_keys(e, ("at", "set", "value"), file, key)
        if isinstance(e["value"], float) and not math.isfinite(e["value"]):
            raise ConfigError(f"expected a finite value, got {e['value']!r}", file, f"{key}.value")
        at = to_ticks(e["at"], tick, file, f"{key}.at", positive=False)
        if at > stop:
            raise ConfigError(f"event at {e['at']!r} s is after the stop time", file, f"{key}.at")
        events.append(Event(at, ref(e["set"], f"{key}.set"), e["value"], key))
    events.sort(key=lambda e: e.at)
    return events


def _resolve_paths(fmus: list[FmuSpec], file: str, base: Path, builtin) -> None:
    for i, f in enumerate(fmus):
        if f.fmu in builtin:
            f.builtin = f.fmu
            continue
        p = Path(f.fmu)
        if not p.is_absolute():
            p = base / p
        if not p.is_file():
            raise ConfigError(f"FMU not found: {f.fmu} (looked at {p}); built-in FMUs: "
                              f"{', '.join(builtin) or 'none'}", file, f"fmus[{i}].fmu")
        f.path = p
