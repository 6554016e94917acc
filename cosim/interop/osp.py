"""Export a validated config as an OSP system structure (``OspSystemStructure.xml``).

The file follows OSP-IS 0.1 (namespace ``http://opensimulationplatform.com/MSMI/
OSPSystemStructure``, the schema libcosim validates against) and is what libcosim's
``cosim_osp_config_execution_create`` (libcosimpy: ``CosimExecution.from_osp_config_file``)
loads: ``<StartTime>``, ``<BaseStepSize>`` (the finest FMU step), ``<Algorithm>fixedStep``,
one ``<Simulator>`` per instance with its ``stepSize`` and typed ``<InitialValues>`` (the
config's start values), and one ``<VariableConnection>`` (output first, then input) per
connection. The FMUs are copied next to the file, which names them by a relative
``source``.

What an OSP file cannot say is refused with a :class:`ConfigError` naming the key:

- a linear transformation (``factor``, ``offset``) on a connection that is not Real to
  Real (a Real one becomes a ``<LinearTransformation>`` function between two
  ``<SignalConnection>``s, applied at the transfer, no extra delay), or a connection
  between variables of different types (libcosim links equal types only;
  :mod:`cosim.engine.convert`'s rules have no OSP counterpart);
- a step that is not a whole number of nanoseconds (libcosim's time quantum), or not a
  whole multiple of the base step (libcosim rounds it down to one, with a log warning
  only);
- two connected FMUs whose steps do not nest (neither a multiple of the other): libcosim
  exchanges their values only every lcm of the two steps, so samples are lost silently
  (see :mod:`cosim.interop.libcosim`);
- a start value of a type the schema has no element for (Enumeration).

What an OSP file expresses differently comes back as notes (:func:`check_osp`): an FMU
with ``delay = 0`` runs as ``delay = 1`` in libcosim's fixedStep (outputs pass on after
the step that computed them); events, the record grid, metrics and plots are not part of
an OSP file; libcosim steps on its fixed grid only, so ``nextEventTime`` edges are not
landed on; outputs that depend on inputs at the same instant reach their targets one
step later.

This module knows nothing of libcosim's API: it writes a file.
"""
from __future__ import annotations

import math
import shutil
from fractions import Fraction
from pathlib import Path
from xml.sax.saxutils import quoteattr

from cosim.engine.config import Config
from cosim.engine.errors import ConfigError
from cosim.engine.fmi import variable_map
from cosim.engine.roles import resolve

NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
FILE_NAME = "OspSystemStructure.xml"
NS_PER_S = 1_000_000_000


def step_ns(cfg: Config, ticks: int, key: str) -> int:
    """A duration of ``ticks`` in whole nanoseconds, or a ConfigError (libcosim counts ns)."""
    ns = Fraction(repr(float(cfg.tick))) * ticks * NS_PER_S
    if ns.denominator != 1:
        raise ConfigError(f"{cfg.t(ticks)!r} s is not a whole number of nanoseconds, "
                          "libcosim's time quantum", cfg.file, key)
    return int(ns)


def seconds_text(ns: int) -> str:
    """The shortest decimal text of ``ns`` nanoseconds that libcosim reads back as ``ns``.

    libcosim converts seconds with ``duration_cast<nanoseconds>``, which truncates
    ``s * 1e9``: 15 ns written as ``1.5e-08`` would become 14 ns. The double is nudged up
    until the truncation gives ``ns``.
    """
    x = ns / NS_PER_S
    while int(x * NS_PER_S) < ns:
        x = math.nextafter(x, math.inf)
    return repr(x)


def _value_element(var, value, cfg: Config, key: str) -> str:
    if var.type == "Real":
        return f"<Real value={quoteattr(repr(float(value)))}/>"
    if var.type == "Integer":
        return f"<Integer value=\"{int(value)}\"/>"
    if var.type == "Boolean":
        return f"<Boolean value=\"{'true' if value else 'false'}\"/>"
    if var.type == "String":
        return f"<String value={quoteattr(str(value))}/>"
    raise ConfigError(f"an OSP InitialValue holds Real, Integer, Boolean or String; "
                      f"this variable is {var.type}", cfg.file, key)


def check_osp(cfg: Config, mds: dict) -> list[str]:
    """Refuse (ConfigError) what an OSP file cannot express; return notes on what it
    expresses differently. ``cfg`` must have passed :func:`cosim.experiment.prepare`."""
    f = cfg.file
    vmaps = {n: variable_map(md) for n, md in mds.items()}
    index = {s.name: i for i, s in enumerate(cfg.fmus)}
    steps = {s.name: step_ns(cfg, s.step, f"fmus[{index[s.name]}].step") for s in cfg.fmus}
    base = min(steps.values())
    for s in cfg.fmus:
        if steps[s.name] % base:
            raise ConfigError(f"{s.name}'s step {seconds_text(steps[s.name])} s is not a whole "
                              f"multiple of the base step {seconds_text(base)} s (the finest "
                              "step): libcosim would round it down to one", f,
                              f"fmus[{index[s.name]}].step")
    for c in cfg.connections:
        src, dst = vmaps[c.src[0]][c.src[1]], vmaps[c.dst[0]][c.dst[1]]
        if c.transformed and not (src.type == dst.type == "Real"):
            key = f"{c.key}.factor" if c.factor != 1.0 else f"{c.key}.offset"
            raise ConfigError(f"factor = {c.factor!r}, offset = {c.offset!r} on a {src.type} -> "
                              f"{dst.type} connection: an OSP LinearTransformation function takes "
                              "Real signals only (libcosim refuses other types)", f, key)
        if src.type != dst.type:
            raise ConfigError(f"{'.'.join(c.src)} ({src.type}) -> {'.'.join(c.dst)} ({dst.type}): "
                              "an OSP VariableConnection joins variables of one type (no type "
                              "conversion)", f, c.key)
        a, b = steps[c.src[0]], steps[c.dst[0]]
        if a % b and b % a:
            lcm = a * b // math.gcd(a, b)
            raise ConfigError(f"{c.src[0]} ({seconds_text(a)} s) and {c.dst[0]} ({seconds_text(b)} s) "
                              f"have steps that do not nest: libcosim would exchange their values "
                              f"only every {seconds_text(lcm)} s and drop the samples between", f, c.key)
    for s in cfg.fmus:
        for name, value in s.start.items():
            _value_element(vmaps[s.name][name], value, cfg, f"fmus[{index[s.name]}].start.{name}")

    notes = []
    roles = resolve(cfg, mds)
    for s in cfg.fmus:
        if roles[s.name].delay == 0:
            notes.append(f"{s.name} has delay = 0 (its outputs act at once); libcosim's fixedStep "
                         "passes outputs on after the step that computed them, so in libcosim it "
                         f"behaves as delay = 1 (outputs from t_k + {seconds_text(steps[s.name])} s)")
    for s in cfg.fmus:
        md = mds[s.name]
        ev = roles[s.name].event_output
        v = vmaps[s.name].get(ev) if ev else None
        if cfg.align_events and v is not None and v.causality == "output":
            notes.append(f"{s.name} exposes {ev}; libcosim steps on its fixed grid only, "
                         "so the edges inside a step are not landed on (as align_events = false)")
        if not roles[s.name].controller and any(u.dependencies is None or u.dependencies
                                          for u in md.outputs):
            notes.append(f"{s.name} has outputs that depend on its inputs; our master passes them "
                         "on at the same instant, libcosim one step later")
    if cfg.events:
        notes.append(f"{len(cfg.events)} event(s) ({', '.join(e.key for e in cfg.events)}) are not "
                     "part of an OSP file: libcosim runs without them")
    dropped = [k for k in ("record", "metrics", "plots") if cfg.raw.get(k)]
    if dropped:
        notes.append(f"[{'], ['.join(dropped)}] are not part of an OSP file (libcosim records "
                     "what its observers ask for)")
    return notes


def export_osp(cfg: Config, mds: dict, out_dir) -> Path:
    """Write ``out_dir/OspSystemStructure.xml`` and copy the FMUs next to it; return the path.

    ``cfg`` must have passed :func:`cosim.experiment.prepare` (FMU paths resolved, ``mds`` its
    model descriptions). Raises :class:`ConfigError` for what OSP cannot express; call
    :func:`check_osp` for the notes.
    """
    check_osp(cfg, mds)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vmaps = {n: variable_map(md) for n, md in mds.items()}
    steps = {s.name: step_ns(cfg, s.step, s.name) for s in cfg.fmus}
    sources: dict[Path, str] = {}
    for s in cfg.fmus:  # one copy per FMU file; names made unique when two files share one
        p = Path(s.path).resolve()
        if p not in sources:
            name, n = p.name, 1
            while name in sources.values():
                n += 1
                name = f"{p.stem}_{n}{p.suffix}"
            sources[p] = name
    written: list[Path] = []
    try:
        for p, name in sources.items():
            written.append(out / name)
            shutil.copyfile(p, out / name)
    except OSError as e:   # a full disk: name what could not be written, leave no half export
        _remove(written)
        raise OSError(e.errno, e.strerror, str(written[-1])) from None

    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             f'<!-- exported by fcsmpc-cosim from {Path(cfg.file).name}'
             + (f" (scenario {cfg.scenario})" if cfg.scenario else "") + " -->",
             f'<OspSystemStructure xmlns="{NAMESPACE}" version="0.1">',
             "    <StartTime>0.0</StartTime>",
             f"    <BaseStepSize>{seconds_text(min(steps.values()))}</BaseStepSize>",
             "    <Algorithm>fixedStep</Algorithm>",
             "    <Simulators>"]
    for s in cfg.fmus:
        src = sources[Path(s.path).resolve()]
        lines.append(f"        <Simulator name={quoteattr(s.name)} source={quoteattr(src)} "
                     f"stepSize=\"{seconds_text(steps[s.name])}\">")
        if s.start:
            lines.append("            <InitialValues>")
            for name, value in s.start.items():
                el = _value_element(vmaps[s.name][name], value, cfg, name)
                lines.append(f"                <InitialValue variable={quoteattr(name)}>{el}</InitialValue>")
            lines.append("            </InitialValues>")
        lines.append("        </Simulator>")
    lines.append("    </Simulators>")
    # a transformed (Real) connection: a LinearTransformation function between two signal
    # connections, as libcosim does for SSP's ssc:LinearTransformation (no extra delay)
    functions = {c.key: f"lt_{c.src[0]}_{c.src[1]}_to_{c.dst[0]}_{c.dst[1]}"
                 for c in cfg.connections if c.transformed}
    if functions:
        lines.append("    <Functions>")
        for c in cfg.connections:
            if c.key in functions:
                lines.append(f"        <LinearTransformation name={quoteattr(functions[c.key])} "
                             f"factor=\"{c.factor!r}\" offset=\"{c.offset!r}\"/>")
        lines.append("    </Functions>")
    if cfg.connections:
        lines.append("    <Connections>")
        for c in cfg.connections:
            if c.key in functions:
                fn = quoteattr(functions[c.key])
                lines += ["        <SignalConnection>",
                          f"            <Variable simulator={quoteattr(c.src[0])} name={quoteattr(c.src[1])}/>",
                          f"            <Signal function={fn} name=\"in\"/>",
                          "        </SignalConnection>",
                          "        <SignalConnection>",
                          f"            <Variable simulator={quoteattr(c.dst[0])} name={quoteattr(c.dst[1])}/>",
                          f"            <Signal function={fn} name=\"out\"/>",
                          "        </SignalConnection>"]
                continue
            lines += ["        <VariableConnection>",
                      f"            <Variable simulator={quoteattr(c.src[0])} name={quoteattr(c.src[1])}/>",
                      f"            <Variable simulator={quoteattr(c.dst[0])} name={quoteattr(c.dst[1])}/>",
                      "        </VariableConnection>"]
        lines.append("    </Connections>")
    lines.append("</OspSystemStructure>")
    path = out / FILE_NAME
    try:
        path.write_text("\n".join(lines) + "\n")
    except OSError as e:
        _remove(written + [path])
        raise OSError(e.errno, e.strerror, str(path)) from None
    return path


def _remove(paths) -> None:
    for p in paths:
        try:
            p.unlink(missing_ok=True)
        except OSError:
            pass
