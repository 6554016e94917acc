"""A config checked against its FMUs' model descriptions, before any FMU is loaded: names,
causalities, types, steps, connections, events and recorded variables. Every problem is a
:class:`ConfigError` naming the file and the key. Checks of the figures and plots a config
asks for belong to the layer that computes them, which passes its references to
:meth:`Names.lookup`.
"""
from __future__ import annotations

import math

from cosim.engine import convert
from cosim.engine.config import Config, explain, near_names
from cosim.engine.errors import ConfigError
from cosim.engine.fmi import TYPES, variable_map
from cosim.engine.roles import resolve, variable_step

_SETTABLE_TYPES = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


def type_ok(var, value) -> bool:
    """``value`` (from TOML) may be set on ``var`` (bools are not numbers here)."""
    if var.type == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if var.type == "Integer":   # FMI 2 Integer, FMI 3 Int32: 32 bits (ctypes would wrap the rest)
        return isinstance(value, int) and not isinstance(value, bool) and -2**31 <= value < 2**31
    return isinstance(value, _SETTABLE_TYPES.get(var.type, ()))


_EXPECTED = {"Real": "a number", "Integer": "an integer", "Boolean": "true or false", "String": "a string"}


def _a(word: str) -> str:
    return ("an " if word[:1].lower() in "aeiou" else "a ") + word


def value_problem(name: str, var, value) -> str:
    """Why ``value`` cannot be set on ``var`` (named ``name``), for a ConfigError."""
    from cosim.engine.fmi3 import fmi3_type

    typ = fmi3_type(var)
    if var.type not in _SETTABLE_TYPES or getattr(var, "dimensions", None):
        return (f"{name} is {'an array of ' if getattr(var, 'dimensions', None) else 'a '}{typ}, which "
                "the master cannot set (it sets Real/Float64, Integer/Int32, Boolean and String scalars)")
    if isinstance(value, float) and not math.isfinite(value):
        return f"{name} is {_a(typ)}: expected a finite number, got {value!r}"
    if var.type == "Integer" and isinstance(value, int) and not isinstance(value, bool):
        return f"{name} is {_a(typ)}: expected an integer from -2^31 to 2^31 - 1, got {value!r:.60}"
    return f"{name} is {_a(typ)}: expected {_EXPECTED[var.type]}, got {value!r:.60}"


class Names:
    """The variables of every instance, looked up with a hint when a name is not there."""

    def __init__(self, cfg: Config, mds: dict):
        self.file = cfg.file
        self.vmaps = {n: variable_map(md) for n, md in mds.items()}

    def lookup(self, inst: str, var: str, key: str):
        vm = self.vmaps[inst]
        if var not in vm:
            near = near_names(var, vm)
            hint = f" (similar: {', '.join(near)})" if near else ""
            raise ConfigError(f"instance {inst!r} has no variable {var!r}{hint}", self.file, key)
        return vm[var]


def check(cfg: Config, mds: dict) -> Names:
    """Validate ``cfg`` against the model descriptions ``mds`` (instance -> md); return the
    name table, for the checks of the layers above. An error in a value a ``--set`` gave
    names that ``--set``."""
    names = Names(cfg, mds)
    try:
        roles = resolve(cfg, mds)
        _check_fmus(cfg, mds, names, roles)
        _check_event_sources(cfg, names, roles)
        _check_connections(cfg, names)
        _check_loops(cfg, mds, roles)
        _check_events(cfg, names)
        _check_record(cfg, names)
    except ConfigError as e:
        raise explain(e, cfg.origins) from None
    return names


# A run beyond these is refused unless --no-limits is given (Config.limits = False): a
# stop_time typed in the wrong unit would otherwise run for days and fill the disk.
MAX_STEPS = 10**9            # FMU steps, summed over the instances
MAX_RESULT_BYTES = 10 * 10**9   # results.csv, at BYTES_PER_VALUE
BYTES_PER_VALUE = 20         # the longest a value prints (12 digits, sign, exponent, comma)


def estimate(cfg: Config, mds: dict) -> tuple[int, int]:
    """(FMU steps, an upper bound of the bytes of results.csv) of the run ``cfg`` asks for
    (event-aligned extra steps and edge rows not counted)."""
    steps = sum(-(-cfg.stop // spec.step) for spec in cfg.fmus)
    rows = cfg.stop // cfg.record_every + 1
    if cfg.record is not None:
        columns = 1 + len(cfg.record)
    else:
        columns = 1 + sum(1 for md in mds.values() for v in md.modelVariables
                          if v.causality == "output" and recordable(v))
    return steps, rows * columns * BYTES_PER_VALUE


def check_limits(cfg: Config, mds: dict) -> None:
    steps, size = estimate(cfg, mds)
    if steps > MAX_STEPS or size > MAX_RESULT_BYTES:
        raise ConfigError(f"{cfg.t(cfg.stop):g} s would take {steps:.3g} FMU steps and write up to "
                          f"{size / 1e9:.3g} GB of results; the limits are {MAX_STEPS:.0e} steps and "
                          f"{MAX_RESULT_BYTES / 1e9:g} GB (cosim run --no-limits runs it anyway)",
                          cfg.file, "stop_time")


def _check_fmus(cfg: Config, mds: dict, names: Names, roles: dict) -> None:
    f = cfg.file
    for i, spec in enumerate(cfg.fmus):
        for name, value in spec.start.items():
            key = f"fmus[{i}].start.{name}"
            v = names.lookup(spec.name, name, key)
            if v.causality not in ("parameter", "input"):
                raise ConfigError(f"{spec.name}.{name} is an {v.causality}: only parameters and "
                                  "inputs take start values", f, key)
            if not type_ok(v, value) or (isinstance(value, float) and not math.isfinite(value)):
                raise ConfigError(value_problem(f"{spec.name}.{name}", v, value), f, key)
        role = roles[spec.name]
        if cfg.stop % spec.step and not variable_step(mds[spec.name]):
            raise ConfigError(f"stop_time {cfg.t(cfg.stop):g} s is not a whole number of "
                              f"{spec.name!r}'s steps ({cfg.t(spec.step):g} s), and it cannot take a "
                              "shorter last step (canHandleVariableCommunicationStepSize = false)",
                              f, f"fmus[{i}].step")
        if spec.event_output:
            v = names.lookup(spec.name, spec.event_output, f"fmus[{i}].event_output")
            if v.causality != "output" or v.type != "Real":
                raise ConfigError(f"{spec.name}.{spec.event_output} is a {v.type} {v.causality}; "
                                  "an event output must be a Real output", f, f"fmus[{i}].event_output")
        if spec.compensation:
            v = names.lookup(spec.name, spec.compensation, f"fmus[{i}].compensation")
            if v.causality != "parameter" or v.type != "Boolean":
                raise ConfigError(f"{spec.name}.{spec.compensation} is a {v.type} {v.causality}; "
                                  "a compensation flag must be a Boolean parameter", f,
                                  f"fmus[{i}].compensation")
        if role.controller and "Ts" in names.vmaps[spec.name]:
            ts = spec.start.get("Ts", names.vmaps[spec.name]["Ts"].start)
            try:
                ts_ticks = round(float(ts) / cfg.tick)
            except (TypeError, ValueError):
                ts_ticks = None
            if ts_ticks != spec.step:
                raise ConfigError(f"controller {spec.name!r} has Ts = {ts} s but its step is "
                                  f"{cfg.t(spec.step):g} s; they must agree", f, f"fmus[{i}].step")


def _check_event_sources(cfg: Config, names: Names, roles: dict) -> None:
    """Event sources must run at the finest (non-controller) step, and every FMU of that
    event-aligned group must accept a variable communication step."""
    plain = [(i, s) for i, s in enumerate(cfg.fmus) if not roles[s.name].controller and s.delay != 0]
    sources = [(i, s) for i, s in plain if roles[s.name].event_output in names.vmaps[s.name]]
    if not sources or not cfg.align_events:
        return
    finest = min(s.step for _, s in plain)
    for i, s in sources:
        ev = roles[s.name].event_output
        v = names.vmaps[s.name][ev]
        if v.causality != "output" or v.type != "Real":
            raise ConfigError(f"{s.name}.{ev} must be a Real output to align steps on it",
                              cfg.file, f"fmus[{i}].fmu")
        if s.step != finest:
            raise ConfigError(f"{s.name} exposes {ev}, so it must run at the finest step "
                              f"({cfg.t(finest):g} s), not {cfg.t(s.step):g} s", cfg.file, f"fmus[{i}].step")
    # an FMU of the group that cannot take a variable step is not an error: the master
    # keeps the group on its grid and says so (Master.notices)


def _check_connections(cfg: Config, names: Names) -> None:
    f = cfg.file
    for c in cfg.connections:
        src = names.lookup(*c.src, f"{c.key}.from")
        dst = names.lookup(*c.dst, f"{c.key}.to")
        if src.causality != "output":
            raise ConfigError(f"'from' must be an output; {'.'.join(c.src)} is an {src.causality}"
                              + (" (input-to-input connection)" if src.causality == "input" else ""),
                              f, f"{c.key}.from")
        if dst.causality != "input":
            raise ConfigError(f"'to' must be an input; {'.'.join(c.dst)} is an {dst.causality}"
                              + (" (output-to-output connection)" if dst.causality == "output" else ""),
                              f, f"{c.key}.to")
        why = convert.problem(src.type, dst.type, c.transformed, c.threshold)
        if why:
            raise ConfigError(f"{'.'.join(c.src)} ({src.type}) -> {'.'.join(c.dst)} ({dst.type}): "
                              f"{why}", f, c.key)


def _instant_paths(cfg: Config, mds: dict, roles: dict) -> dict:
    """(instance, variable) -> the variables its value reaches at the same instant: a
    connection, and inside an FMU an input to the outputs that depend on it at once (all of a
    delay-0 controller's; a component's as its ModelStructure says; none of a controller
    with a computation delay)."""
    edges: dict = {}
    for c in cfg.connections:
        edges.setdefault(c.src, []).append(c.dst)
    for spec in cfg.fmus:
        md, role = mds[spec.name], roles[spec.name]
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        for u in md.outputs:
            if role.delay == 0:
                deps = inputs
            elif role.controller:
                deps = []
            else:
                deps = inputs if u.dependencies is None else [d.name for d in u.dependencies
                                                              if d.causality == "input"]
            for i in deps:
                edges.setdefault((spec.name, i), []).append((spec.name, u.variable.name))
    return edges


def _check_loops(cfg: Config, mds: dict, roles: dict) -> None:
    """An algebraic loop (values that feed themselves back at the same instant, through
    delay-0 controllers and outputs that depend on inputs at once) is a config error: the
    master would have to break it in config order, silently."""
    edges = _instant_paths(cfg, mds, roles)
    state: dict = {}   # 1: on the current path, 2: done
    path: list = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                loop = path[path.index(nxt):] + [nxt]
                key = next((c.key for c in cfg.connections if c.src in loop and c.dst in loop), "connections")
                raise ConfigError("algebraic loop: " + " -> ".join(".".join(n) for n in loop)
                                  + " (each value feeds the next at the same instant; give a "
                                  "controller in it delay = 1)", cfg.file, key)
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in list(edges):
        if node not in state:
            visit(node)


def _check_events(cfg: Config, names: Names) -> None:
    f = cfg.file
    driven = {c.dst: c.key for c in cfg.connections}
    for e in cfg.events:
        v = names.lookup(*e.target, f"{e.key}.set")
        name = ".".join(e.target)
        if v.causality == "input" and e.target in driven:
            raise ConfigError(f"{name} is driven by {driven[e.target]}; an event cannot set it", f, f"{e.key}.set")
        if not (v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")):
            raise ConfigError(f"{name} is a {v.variability or ''} {v.causality}: events set inputs "
                              "and tunable parameters", f, f"{e.key}.set")
        if not type_ok(v, e.value):
            raise ConfigError(value_problem(name, v, e.value), f, f"{e.key}.value")


def recordable(v) -> bool:
    """A variable the master reads and records: a Real, Integer or Boolean scalar (FMI 3.0
    Float64, Int32 and Boolean scalars are given those names, :mod:`cosim.engine.fmi3`)."""
    return v.type in TYPES and not getattr(v, "dimensions", None)


def _type_text(v) -> str:
    from cosim.engine.fmi3 import fmi3_type

    return ("an array of " if getattr(v, "dimensions", None) else "a ") + fmi3_type(v)


def notices(cfg: Config, mds: dict) -> list[str]:
    """What the config leaves to chance, known before the run: inputs nothing drives (they
    keep their start value), steps longer than the run, outputs the master cannot record
    (left out of "every output")."""
    out = []
    driven = {c.dst for c in cfg.connections} | {e.target for e in cfg.events}
    for spec in cfg.fmus:
        md = mds[spec.name]
        for v in md.modelVariables:
            if v.causality == "input" and (spec.name, v.name) not in driven and v.name not in spec.start:
                out.append(f"{spec.name}.{v.name} is an input that no connection, start value or event "
                           f"drives: it keeps its start value {v.start} for the whole run")
        if spec.step > cfg.stop:
            out.append(f"{spec.name}'s step ({cfg.t(spec.step):g} s) is longer than the run "
                       f"({cfg.t(cfg.stop):g} s): it takes one step, cut to the stop time")
        if cfg.record is None:
            left = [f"{v.name} ({_type_text(v)})" for v in md.modelVariables
                    if v.causality == "output" and not recordable(v)]
            if left:
                out.append(f"{spec.name}: {len(left)} output(s) not recorded (the master records "
                           f"Real, Integer and Boolean scalars): {', '.join(left)}")
    return out


def _check_record(cfg: Config, names: Names) -> None:
    f = cfg.file
    for j, r in enumerate(sorted(cfg.allow_nonfinite)):
        names.lookup(*r, f"allow_nonfinite[{j}]")
    if cfg.record is not None:
        for j, r in enumerate(cfg.record):
            v = names.lookup(*r, f"record.variables[{j}]")
            if v.causality != "output":
                raise ConfigError(f"{'.'.join(r)} is an {v.causality}: only outputs are recorded",
                                  f, f"record.variables[{j}]")
            if not recordable(v):
                raise ConfigError(f"{'.'.join(r)} is {_type_text(v)}: the master records Real, "
                                  "Integer and Boolean variables (scalars)", f, f"record.variables[{j}]")
    if cfg.record_step is not None:
        finest = min(s.step for s in cfg.fmus)
        if cfg.record_step % finest:
            raise ConfigError(f"record step {cfg.t(cfg.record_step):g} s is not a multiple of the "
                              f"finest FMU step {cfg.t(finest):g} s", f, "record.step")
