"""The co-simulation master: instantiate, step, propagate, record, free.

Works with any FMI 2.0 co-simulation FMU by variable names alone (it knows nothing of our
models). Time is an integer tick count; ``t = k * tick`` is computed, never accumulated.

Semantics at each master time ``t`` (a multiple of some FMU's step, of the record step, or
an event time), in this order:

1. events due at ``t`` are applied (``fmi2Set*`` on an input or tunable parameter);
2. every FMU whose step ends at ``t`` has its outputs read (one ``fmi2Get*`` per type);
   outputs are read when a step *ends*, never earlier, so a value computed over
   ``[t, t+h)`` reaches other FMUs at ``t+h`` (Jacobi coupling). The read is skipped when
   nothing uses the values before they change again, and only the connected outputs are
   read when no result row needs the others;
3. FMUs with ``delay = 0`` due at ``t`` (controllers whose computation is taken as
   instantaneous, as in paper 002's simulation) get their inputs, step and have their
   outputs read at once, in dependency order, so the FMUs stepped after them see the new
   outputs from ``t`` on;
4. the other FMUs due at ``t`` get their inputs (through a connection's linear
   transformation and type conversion, :mod:`cosim.engine.convert`; one ``fmi2Set*`` per type,
   only if a value changed), in an order where an FMU whose outputs depend on its inputs (FMI
   ``ModelStructure`` dependencies) comes before the FMUs it feeds and has those outputs
   read again at once;
5. a result row is recorded if ``t`` is on the record grid: the values in effect at ``t``;
6. those FMUs step. If an FMU is an event source (a Real output ``nextEventTime``, or the
   one its ``event_output`` names: :mod:`cosim.engine.roles`), the FMUs at the
   finest (non-controller) step form an event-aligned group: their step is cut at every
   reported edge (sub-steps at times that need not be whole ticks; after each, the group
   exchanges values as in 2 and 4), then the grid resumes.

A controller with ``delay = 1`` is stepped in 6: it samples its inputs at ``t_k`` and its
outputs act from ``t_k + Ts`` on (the computation delay of a digital controller). Between
two grid times at which anything else happens, a lone FMU whose outputs nobody reads in
between (a plant between two controller samples) is stepped in a tight loop.

An FMU returning fmi2Error/fmi2Fatal (or fmi2Discard from fmi2DoStep, which a co-simulation
without rollback cannot recover from) stops the run with an :class:`FmuError` naming the
instance, the FMI function, the time and the FMU's last log lines; the recorder has flushed
what was computed so far. fmi2Warning is logged and the run goes on.
"""
from __future__ import annotations

import collections
import ctypes
import math
import platform
import shutil
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

from cosim.engine import convert
from cosim.engine.archive import extract, running_member
from cosim.engine.config import Config
from cosim.engine.errors import CosimError, FmuError, NonFinite, Terminated
from cosim.engine.fmi import (CALL_INDEX, CTYPE, FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED, TYPES,
                              Logbook, bare, free_instance, raw, variable_map)
from cosim.engine.roles import Role, resolve, variable_step


_GET, _SET, _DOSTEP = CALL_INDEX["fmi2Get*"], CALL_INDEX["fmi2Set*"], CALL_INDEX["fmi2DoStep"]


@dataclass
class _Inst:
    name: str
    spec: object
    md: object
    role: Role = None
    fmu: FMU2Slave = None
    comp: object = None
    step: int = 0
    h: float = 0.0
    delay0: bool = False
    next: int = 0
    end: int | None = 0
    outs: dict = field(default_factory=dict)    # type -> (vr array, value array, n, names)
    ins: dict = field(default_factory=dict)
    links: list = field(default_factory=list)   # (src value array, i, dst value array, j)
    xlinks: list = field(default_factory=list)  # the same + a conversion (cosim.engine.convert)
    gets: list = field(default_factory=list)
    gets_linked: list = field(default_factory=list)  # the connected outputs only
    sets: list = field(default_factory=list)
    last_set: list = field(default_factory=list)  # per entry of sets: values last set
    do_step: object = None
    failed: int = 0                             # worst status returned (0 = none)
    feedthrough: bool = False                   # some output depends on inputs (re-read after set)
    grouped: bool = False                       # in the event-aligned group
    targets: list = field(default_factory=list) # FMUs this one's outputs feed
    always_read: bool = False                   # read at every step end (events, feedthrough)
    dirty: bool = True                          # a source was read since the inputs were set
    index: int = 0                              # 1-based, config order (the call note's)


@dataclass(slots=True)
class _Clock:
    """The state of the master's loop (:meth:`Master.run`)."""
    insts: list
    order0: list                 # delay-0 FMUs, dependency order
    rest: list                   # the others, feedthrough order
    group: list                  # the event-aligned group (may be empty)
    events: list
    rec_step: int
    stop: int
    tick: float
    record: object               # record(time_s): write one result row
    edge_rows: object            # record, if rows at event-aligned edges are wanted, else None
    last_report: float
    wall0: float
    lone: list
    t: int = 0
    ev: int = 0                  # index of the next event
    next_event: int = -1         # its time, ticks (-1: none left)
    rec_next: int = 0            # the next time on the record grid, ticks
    n_steps: int = 0
    n_sub: int = 0
    n_fast: int = 0


class Master:
    """Run one validated :class:`Config` whose FMU paths are resolved (see cosim.experiment)."""

    def __init__(self, cfg: Config, mds: dict, recorder, progress=None, note=None, tmp=None):
        """``note``: an array of 3 int64 (shared memory, when a supervisor watches this
        process) that always holds (instance index + 1, :data:`CALLS` index, master time in
        ticks) of the FMI call in progress; ``tmp``: the folder FMUs are extracted to (its
        owner removes it; default a temporary folder of this master's)."""
        self.cfg, self.mds, self.recorder, self.progress = cfg, mds, recorder, progress
        self.log = Logbook()
        self.roles = resolve(cfg, mds)   # controllers, event sources, delays
        self.insts: dict[str, _Inst] = {}
        self.note = note if note is not None else (ctypes.c_int64 * 3)()
        self._own_tmp = tmp is None
        self._tmp = None if tmp is None else str(tmp)  # made when the FMUs are extracted
        self.terminated = None     # the Terminated request that ended the run, if one did
        self.t_ticks = 0
        self.t_sub = None          # time of an event-aligned sub-step, s (None on the grid)
        self.parameters: dict = {}
        self.notices: list[str] = []   # how the run deviates from the config's intent, and why

    # -- FMI plumbing --------------------------------------------------------------------
    def _check(self, status, inst: _Inst, function: str):
        now = self.t_sub if self.t_sub is not None else self.cfg.t(self.t_ticks)
        if inst.md.fmiVersion.startswith("3"):  # the call the FMU saw (cosim.engine.fmi3)
            function = function.replace("fmi2", "fmi3").replace("Real", "Float64").replace("Integer", "Int32")
        if status == 1:  # fmi2Warning: noted (the first few of each call), the run goes on
            key = (inst.name, function)
            n = self.log.status_warnings[key] = self.log.status_warnings.get(key, 0) + 1
            if n <= 10:
                self.log.warnings.append(f"{inst.name}: {function} returned {function[:4]}Warning at t = {now:.9g} s"
                                         + (" (later ones are counted, not listed)" if n == 10 else ""))
            return
        if status == 2 and function.endswith("DoStep"):
            reached = self._terminate_requested(inst)
            if reached is not None:  # the FMU asks to end the simulation: not an error
                raise Terminated(inst.name, now, reached)
        if status > 1:
            inst.failed = max(inst.failed, status)
            raise FmuError(inst.name, function, now, status,
                           list(self.log.lines.get(inst.name, [])))

    def _terminate_requested(self, inst) -> float | None:
        """After fmi2Discard from fmi2DoStep: if the FMU says it terminated (fmi2Terminated;
        FMI 3's terminateSimulation, :mod:`cosim.engine.fmi3`), the time it reached
        (fmi2LastSuccessfulTime if it gives one, else nan); None if it did not."""
        flag, last = ctypes.c_int(), ctypes.c_double(math.nan)
        try:
            if raw(inst.fmu, "fmi2GetBooleanStatus")(inst.comp, FMI2_TERMINATED, ctypes.byref(flag)) > 1 \
                    or not flag.value:
                return None
            if raw(inst.fmu, "fmi2GetRealStatus")(inst.comp, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(last)) > 1:
                last.value = math.nan
        except (KeyError, AttributeError, OSError):  # an FMU without the status functions
            return None
        return last.value

    def _call(self, inst, function, *args):
        note = self.note
        note[0], note[1] = inst.index, CALL_INDEX.get(function, 0)
        self._check(raw(inst.fmu, function)(inst.comp, *args), inst, function)

    def _instantiate(self):
        if self._tmp is None:
            self._tmp = tempfile.mkdtemp(prefix="cosim_")
        extracted = {}
        for spec in self.cfg.fmus:
            md = self.mds[spec.name]
            key = str(spec.path)
            if key not in extracted:
                extracted[key] = str(extract(spec.path, Path(self._tmp) / f"{len(extracted)}_{spec.name}",
                                             keep=running_member))
            role = self.roles[spec.name]
            inst = _Inst(name=spec.name, spec=spec, md=md, role=role, step=spec.step,
                         h=self.cfg.t(spec.step), delay0=role.delay == 0, index=len(self.insts) + 1)
            from cosim.engine.fmi3 import FMU3Adapter  # FMI 3.0 behind the fmi2 calls used here

            cls = FMU3Adapter if md.fmiVersion.startswith("3") else FMU2Slave
            try:
                inst.fmu = cls(guid=md.guid, unzipDirectory=extracted[key],
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.name)
            except Exception as e:  # fmpy's bare Exception: no binary for this platform, ...
                raise CosimError(f"instance {spec.name!r}: the FMU {spec.path} cannot be loaded on "
                                 f"this platform ({platform.system()} {platform.machine()}): {e}") from None
            self.insts[spec.name] = inst
            self.t_ticks = 0
            self.note[0], self.note[1] = inst.index, CALL_INDEX["fmi2Instantiate"]
            try:
                inst.fmu.instantiate(callbacks=self.log.callbacks_for(md), loggingOn=True)
            except Exception:  # fmpy raises a bare Exception when fmi2Instantiate gives NULL
                raise FmuError(spec.name, "fmi2Instantiate", 0.0, 4,
                               list(self.log.lines.get(spec.name, []))) from None
            # a ctypes object: the bare calls (cosim.engine.fmi.bare) take it as it is
            inst.comp = ctypes.c_void_p(inst.fmu.component)
            inst.do_step = raw(inst.fmu, "fmi2DoStep")
            # FMI 2.0: an output without a dependencies list depends on every input.
            # Controllers are excluded: their delay model decides when outputs act.
            inst.feedthrough = not role.controller and any(
                u.dependencies is None or len(u.dependencies) > 0 for u in md.outputs)

    def _arrays(self):
        cfg = self.cfg
        driven = collections.defaultdict(list)
        for c in cfg.connections:
            driven[c.dst[0]].append(c)
        for inst in self.insts.values():
            vmap = variable_map(inst.md)
            outs = [v for v in inst.md.modelVariables if v.causality == "output" and v.type in TYPES]
            linked = {c.src[1] for c in cfg.connections if c.src[0] == inst.name} | {inst.role.event_output}
            for typ, batch in _batches(outs):
                inst.outs[typ] = batch
                get = bare(inst.fmu, f"fmi2Get{typ}")
                count = ctypes.c_size_t if get else int   # a bare call takes C types only
                get = get or raw(inst.fmu, f"fmi2Get{typ}")
                inst.gets.append((get, batch[0], count(batch[2]), batch[1], f"fmi2Get{typ}"))
                # the connected outputs alone, for reads no result row needs: values land in
                # a small array and are scattered into the full one
                idx = [k for k, n in enumerate(batch[3]) if n in linked]
                if idx:
                    vr = (ctypes.c_uint * len(idx))(*[batch[0][k] for k in idx])
                    inst.gets_linked.append((get, vr, count(len(idx)), (CTYPE[typ] * len(idx))(), batch[1],
                                             tuple(enumerate(idx)), f"fmi2Get{typ}"))
            for typ, batch in _batches([vmap[c.dst[1]] for c in driven[inst.name]]):
                inst.ins[typ] = batch
                set_ = bare(inst.fmu, f"fmi2Set{typ}")
                n = ctypes.c_size_t(batch[2]) if set_ else batch[2]
                inst.sets.append((set_ or raw(inst.fmu, f"fmi2Set{typ}"), batch[0], n, batch[1], f"fmi2Set{typ}"))
                inst.last_set.append(None)
        for c in cfg.connections:
            src, dst = self.insts[c.src[0]], self.insts[c.dst[0]]
            styp = variable_map(src.md)[c.src[1]].type
            dtyp = variable_map(dst.md)[c.dst[1]].type
            _, sval, _, snames = src.outs[styp]
            _, dval, _, dnames = dst.ins[dtyp]
            link = (sval, snames.index(c.src[1]), dval, dnames.index(c.dst[1]))
            fn = convert.converter(styp, dtyp, c.factor, c.offset, c.threshold,
                                   f"{'.'.join(c.src)} -> {'.'.join(c.dst)}")
            if fn is None:
                dst.links.append(link)
            else:
                dst.xlinks.append(link + (fn,))

    def _set_value(self, inst: _Inst, name: str, value):
        v = variable_map(inst.md)[name]
        vr = (ctypes.c_uint * 1)(v.valueReference)
        if v.type == "String":
            arr = (ctypes.c_char_p * 1)(str(value).encode())
        else:
            arr = (CTYPE[v.type] * 1)(value)
        self._call(inst, f"fmi2Set{v.type}", vr, 1, arr)

    def _initialize(self):
        stop = self.cfg.t(self.cfg.stop)
        for inst in self.insts.values():
            self._call(inst, "fmi2SetupExperiment", 0, 0.0, 0.0, 1, stop)
            for name, value in inst.spec.start.items():
                self._set_value(inst, name, value)
            self._call(inst, "fmi2EnterInitializationMode")
            self._call(inst, "fmi2ExitInitializationMode")
        for inst in self.insts.values():
            self._read(inst)
            self.parameters[inst.name] = self._parameters(inst)

    def _parameters(self, inst) -> dict:
        out = {}
        for v in inst.md.modelVariables:
            if v.causality == "parameter" and v.type in TYPES:
                val = (CTYPE[v.type] * 1)()
                raw(inst.fmu, f"fmi2Get{v.type}")(inst.comp, (ctypes.c_uint * 1)(v.valueReference), 1, val)
                out[v.name] = bool(val[0]) if v.type == "Boolean" else val[0]
        return out

    def _read(self, inst, full=True):
        """Read ``inst``'s outputs: all of them, or (``full=False``) the connected ones."""
        note = self.note
        note[0], note[1] = inst.index, _GET
        comp = inst.comp
        if full:
            for f, vr, n, val, fname in inst.gets:
                s = f(comp, vr, n, val)
                if s:
                    self._check(s, inst, fname)
        else:
            for f, vr, n, val, full_val, scatter, fname in inst.gets_linked:
                s = f(comp, vr, n, val)
                if s:
                    self._check(s, inst, fname)
                for j, k in scatter:
                    full_val[k] = val[j]
        for tg in inst.targets:  # new values: the FMUs fed by this one must look again
            tg.dirty = True

    # -- the run -------------------------------------------------------------------------
    def _record_refs(self):
        if self.cfg.record is not None:
            return list(self.cfg.record)
        refs = []
        for spec in self.cfg.fmus:
            for v in self.mds[spec.name].modelVariables:
                if v.causality == "output" and v.type in TYPES:
                    refs.append((spec.name, v.name))
        return refs

    def record_plan(self):
        """Recorded columns, grouped by instance (config order) and type.

        Returns ``(columns, types, plan)``; ``plan`` is a list of (ctypes value array, index
        list) whose concatenated values are one row (without time).
        """
        wanted = collections.defaultdict(set)
        for iname, var in self._record_refs():
            wanted[iname].add(var)
        columns, types, plan = [], [], []
        for spec in self.cfg.fmus:
            md_outs = [v for v in self.mds[spec.name].modelVariables
                       if v.causality == "output" and v.type in TYPES]
            for typ in TYPES:
                names = [v.name for v in md_outs if v.type == typ]
                idx = [k for k, n in enumerate(names) if n in wanted[spec.name]]
                if idx:
                    columns += [f"{spec.name}.{names[k]}" for k in idx]
                    types += [typ] * len(idx)
                    plan.append((typ, spec.name, idx))
        return columns, types, plan

    def _bind_plan(self, plan):
        bound = []
        for typ, iname, idx in plan:
            arr = self.insts[iname].outs[typ][1]
            bound.append((arr, None if idx == list(range(len(arr))) else idx))
        return bound

    def _plan_groups(self):
        """Order the FMUs and find the event-aligned group (see the module docstring)."""
        cfg = self.cfg
        order0 = _delay0_order([i for i in self.insts.values() if i.delay0], cfg)
        rest = _feedthrough_order([i for i in self.insts.values() if not i.delay0], cfg)
        sources = [i for i in rest if i.role.event_output in i.outs.get("Real", (0, 0, 0, []))[3]]
        group = []
        if sources and cfg.align_events:
            finest = min(i.step for i in rest if not i.role.controller)
            group = [i for i in rest if i.step == finest and not i.role.controller]
            fixed = [i.name for i in group if not variable_step(i.md)]
            if fixed:  # an FMU that cannot take a shorter step: the group keeps its grid
                self.notices.append(
                    f"{', '.join(fixed)} cannot handle a variable communication step size "
                    f"(canHandleVariableCommunicationStepSize = false): the edges of "
                    f"{', '.join(i.name + '.' + i.role.event_output for i in sources)} are not landed on; "
                    f"{', '.join(i.name for i in group)} step at the fixed {cfg.t(finest):g} s "
                    "and the edges are rounded to that grid")
                group = []
            for i in group:
                i.grouped = True
        self._sources = [(i.outs["Real"][1], i.outs["Real"][3].index(i.role.event_output)) for i in sources]
        # between grid points only the event sources and the members feeding other members
        # need their outputs read (the rest is read at the grid point that ends the step)
        names = {i.name for i in group}
        feeders = {c.src[0] for c in cfg.connections if c.dst[0] in names}
        self._sub_readers = [i for i in group if i in sources or i.name in feeders]
        # whom each FMU feeds: its outputs are read at the end of a step only when one of
        # them steps (or a row is recorded) before the FMU's outputs change again
        for i in self.insts.values():
            i.targets = [self.insts[n] for n in sorted({c.dst[0] for c in cfg.connections if c.src[0] == i.name})]
            i.always_read = i in sources or i.feedthrough
        return order0, rest, group

    def _nonfinite(self, row, columns, allowed, time_s):
        """The first value of ``row`` that is not finite (and not allowed to be) stops the
        run (NonFinite), naming instance, variable and time."""
        for k, v in enumerate(row[1:], 1):
            if not math.isfinite(v) and k not in allowed:
                inst, var = columns[k - 1].split(".", 1)
                raise NonFinite(inst, var, time_s, v, "output")

    def _set_inputs(self, inst):
        """Copy connected values into ``inst``'s inputs and set those that changed.

        Only called when a source of ``inst`` was read since (``inst.dirty``).
        """
        inst.dirty = False
        note = self.note
        note[0], note[1] = inst.index, _SET
        comp = inst.comp
        for sval, i, dval, j in inst.links:
            dval[j] = sval[i]
        for sval, i, dval, j, fn in inst.xlinks:
            try:
                dval[j] = fn(sval[i])
            except (ValueError, OverflowError):  # a NaN or inf into an Integer input
                self._nonfinite_conversion(inst, dval, j, sval[i])
        # an FMU keeps its inputs until set again: set only what changed
        # (gates change once per sample at most, the plant steps several times per sample)
        changed = False
        for k, (f, vr, n, val, fname) in enumerate(inst.sets):
            cur = val[:]
            if fname == "fmi2SetReal":
                s = sum(cur)
                if s - s != 0.0:  # a NaN or inf from a connection (a factor that overflows)
                    self._nonfinite_input(inst, cur)
            if cur != inst.last_set[k]:
                s = f(comp, vr, n, val)
                if s:
                    self._check(s, inst, fname)
                inst.last_set[k] = cur
                changed = True
        if changed and inst.feedthrough:
            self._read(inst)

    def _bad_input(self, inst, name, value, typ="") -> NonFinite:
        """The NonFinite of input ``name`` of ``inst``: the time now, the connection's source."""
        now = self.t_sub if self.t_sub is not None else self.cfg.t(self.t_ticks)
        src = next((".".join(c.src) for c in self.cfg.connections if c.dst == (inst.name, name)), "?")
        return NonFinite(inst.name, name, now, value, f"{typ + ' ' if typ else ''}input (from {src})")

    def _nonfinite_input(self, inst, values):
        for name, v in zip(inst.ins["Real"][3], values):
            if not math.isfinite(v) and (inst.name, name) not in self.cfg.allow_nonfinite:
                raise self._bad_input(inst, name, v)

    def _nonfinite_conversion(self, inst, dval, j, value):
        typ, batch = next((typ, b) for typ, b in inst.ins.items() if b[1] is dval)
        raise self._bad_input(inst, batch[3][j], value, typ)

    def _step_group(self, group, t0: float, t1: float, row_at) -> int:
        """Step the event-aligned group from t0 to t1 (s), landing on every reported edge.

        Returns the number of sub-steps. ``row_at(t)`` records a row at an edge (or None).
        """
        tol = self.cfg.tick * 1e-3
        sources = self._sources
        single = len(sources) == 1
        src_val, src_i = sources[0]
        tn, n = t0, 0
        while True:
            te = src_val[src_i] if single else min(val[i] for val, i in sources)
            ts = te if tn + tol < te < t1 - tol else t1
            h = ts - tn
            note = self.note
            for inst in group:
                note[0], note[1] = inst.index, _DOSTEP
                s = inst.do_step(inst.comp, tn, h, 1)
                if s:
                    self._check(s, inst, "fmi2DoStep")
            n += 1
            if ts == t1:
                return n
            tn = ts
            self.t_sub = tn
            if row_at:
                for inst in group:
                    self._read(inst)
            else:
                for inst in self._sub_readers:
                    self._read(inst, full=False)
            for inst in group:
                if inst.dirty:
                    self._set_inputs(inst)
            if row_at:
                row_at(tn)

    def run(self) -> dict:
        """Run to the stop time. Returns timing facts; raises FmuError on an FMU failure.

        Each pass of the loop is one master time ``t``, its phases in the order of the
        module docstring; :meth:`_advance` then finds the next time.
        """
        wall0 = _time.perf_counter()
        try:
            self._instantiate()
            self._arrays()
            self._initialize()
            loop0 = _time.perf_counter()
            c = self._clock(wall0)
            try:
                self._loop(c)
            except Terminated as e:  # an FMU asked to end the run: keep what it reached
                self.terminated = e
                self._final_row(e, c)
        finally:
            self.recorder.flush()
            self.close()
        if self.progress:
            self.progress(1.0, _time.perf_counter() - wall0)
        end = _time.perf_counter()
        return {"wall_s": end - wall0, "init_wall_s": loop0 - wall0, "loop_wall_s": end - loop0,
                "master_steps": c.n_steps, "group_steps": c.n_sub, "fast_steps": c.n_fast,
                "event_aligned": [i.name for i in c.group],
                "record_step_s": c.rec_step * c.tick}

    def _loop(self, c: "_Clock") -> None:
        """The master times from 0 to the stop time, each its phases in order."""
        note = self.note
        while True:
            self.t_ticks = note[2] = c.t
            if c.next_event == c.t:
                self._apply_events(c)
            self._read_ended_steps(c)
            running = c.t < c.stop
            if running:
                self._step_delay0(c)
                self._set_due_inputs(c)
            self._record_due(c)
            if not running:
                break
            self._step_due(c)
            self._advance(c)
            if self.progress and not c.n_steps & 1023:
                self._report(c)

    def _final_row(self, e: "Terminated", c: "_Clock") -> None:
        """After a terminate request: every FMU's outputs, one row at the time the FMU
        reached (if it said, and it is past the last row), so the record ends where the run
        did."""
        if not (e.reached == e.reached) or e.reached <= e.time:  # nan, or nothing gained
            return
        for inst in self.insts.values():
            try:
                self._read(inst)
            except (FmuError, Terminated):
                return
        c.record(e.reached)

    # -- the phases of one master time -------------------------------------------------
    def _clock(self, wall0: float) -> "_Clock":
        """The loop's state at t = 0: the FMUs in their orders, the event list, the record
        grid and plan."""
        cfg = self.cfg
        order0, rest, group = self._plan_groups()
        insts = list(self.insts.values())
        columns, _, raw_plan = self.record_plan()
        plan = self._bind_plan(raw_plan)
        write = self.recorder.write
        allowed = {i + 1 for i, c in enumerate(columns) if tuple(c.split(".", 1)) in cfg.allow_nonfinite}

        def record(time_s):
            row = [time_s]
            for arr, idx in plan:
                if idx is None:
                    row += arr[:]
                else:
                    row += [arr[k] for k in idx]
            s = sum(row)
            if s - s != 0.0:  # a NaN or an inf in the row (or a sum that overflowed)
                self._nonfinite(row, columns, allowed, time_s)
            write(row)

        events = list(cfg.events)
        return _Clock(
            insts=insts, order0=order0, rest=rest, group=group, events=events,
            next_event=events[0].at if events else -1,
            rec_step=cfg.record_every, stop=cfg.stop, tick=cfg.tick,
            record=record, edge_rows=record if cfg.record_edges else None, last_report=wall0,
            wall0=wall0,
            # FMUs that may step alone between grid times (see _fast_forward)
            # (not one that feeds itself: its inputs change with its own steps)
            lone=sorted((i for i in rest if not i.grouped and not i.always_read and i not in i.targets),
                        key=lambda i: i.step))

    def _apply_events(self, c: "_Clock") -> None:
        """1. Events due at t: an input or tunable parameter set."""
        events = c.events
        while c.ev < len(events) and events[c.ev].at == c.t:
            e = events[c.ev]
            self._set_value(self.insts[e.target[0]], e.target[1], e.value)
            c.ev += 1
        c.next_event = events[c.ev].at if c.ev < len(events) else -1

    def _read_ended_steps(self, c: "_Clock") -> None:
        """2. Outputs of the FMUs whose step ends at t, read lazily: all of them if a result
        row will hold them, the connected ones if an FMU they feed steps (or an event
        source or feedthrough FMU needs them) before they change again, else none."""
        t, rec_next = c.t, c.rec_next
        if t == c.stop:  # the last row holds every output
            rec_next = t
        for inst in c.insts:
            if inst.end == t:
                inst.end = None
                horizon = t + inst.step
                if rec_next < horizon:  # a result row holds these values
                    self._read(inst)
                    continue
                if not inst.always_read:
                    for tg in inst.targets:
                        if tg.next < horizon:
                            break
                    else:
                        continue
                self._read(inst, full=False)

    def _step_delay0(self, c: "_Clock") -> None:
        """3. Controllers with delay = 0 due at t: inputs, step and outputs at once, in
        dependency order, so that the FMUs stepped after them see the new outputs."""
        t, note = c.t, self.note
        for inst in c.order0:
            if inst.next == t:
                if inst.dirty:
                    self._set_inputs(inst)
                note[0], note[1] = inst.index, _DOSTEP
                h = inst.h if t + inst.step <= c.stop else (c.stop - t) * c.tick  # the last, partial
                s = inst.do_step(inst.comp, t * c.tick, h, 1)
                if s:
                    self._check(s, inst, "fmi2DoStep")
                inst.next = t + inst.step
                self._read(inst, full=c.rec_next < inst.next)

    def _set_due_inputs(self, c: "_Clock") -> None:
        """4. The inputs of the other FMUs due at t (feedthrough order)."""
        t = c.t
        for inst in c.rest:
            if inst.next == t and inst.dirty:
                self._set_inputs(inst)

    def _record_due(self, c: "_Clock") -> None:
        """5. A result row if t is on the record grid: the values in effect at t; and one at
        the stop time if it is off the grid (the run's last state)."""
        if c.t == c.rec_next:
            c.record(c.t * c.tick)
            c.rec_next += c.rec_step
        elif c.t == c.stop:
            c.record(c.t * c.tick)

    def _step_due(self, c: "_Clock") -> None:
        """6. The other FMUs due at t step; the event-aligned group lands on every edge its
        event sources report before the group's step ends."""
        t, tick, stop, note = c.t, c.tick, c.stop, self.note
        stepped_group = False
        for inst in c.rest:
            if inst.next == t:
                end = t + inst.step
                if end > stop:  # the last step ends at the stop time (a partial sample)
                    end = stop
                if inst.grouped:
                    stepped_group = True
                else:
                    note[0], note[1] = inst.index, _DOSTEP
                    h = inst.h if end == t + inst.step else (end - t) * tick
                    s = inst.do_step(inst.comp, t * tick, h, 1)
                    if s:
                        self._check(s, inst, "fmi2DoStep")
                inst.end = inst.next = end
        if stepped_group:
            c.n_sub += self._step_group(c.group, t * tick, c.group[0].end * tick, c.edge_rows)
            self.t_sub = None

    def _advance(self, c: "_Clock") -> None:
        """The next master time: the first of the next row, FMU step, event and the stop
        time; a lone FMU may first run ahead on its own (:meth:`_fast_forward`)."""
        stop, events = c.stop, c.events
        t = c.rec_next if c.rec_next < stop else stop
        for inst in c.insts:
            if inst.next < t:
                t = inst.next
        if c.ev < len(events) and events[c.ev].at < t:
            t = events[c.ev].at
        c.t = t
        for x in c.lone:
            if x.end == t and x.next == t and not x.dirty:
                self._fast_forward(c, x)
                break
        c.n_steps += 1

    def _fast_forward(self, c: "_Clock", x: _Inst) -> None:
        """A lone FMU stepping on its own (a plant between two samples of its controller)
        whose outputs no other FMU reads before its next steps, with no event or other FMU
        due: stepped in a tight loop without the general bookkeeping. Result rows on the way
        are recorded in the loop (its outputs read, the others' unchanged since their
        steps), with the reads and the order of the general loop."""
        t, stop, rec_next, events = c.t, c.stop, c.rec_next, c.events
        lim = stop
        if c.ev < len(events) and events[c.ev].at < lim:
            lim = events[c.ev].at
        for i in c.insts:   # x's targets among them: nobody reads x before lim
            if i is not x and i.next < lim:
                lim = i.next
        xs, tick, note = x.step, c.tick, self.note
        comp, do_step, h = x.comp, x.do_step, x.h
        rec_step, record, read = c.rec_step, c.record, self._read
        report = self._report if self.progress else None
        read_at = -1
        while t < lim:
            if t == rec_next:   # a row: the values in effect at t
                self.t_ticks = note[2] = t
                read(x)
                read_at = t
                record(t * tick)
                rec_next += rec_step
            if t + xs > lim:
                break
            note[0], note[1], note[2] = x.index, _DOSTEP, t
            s = do_step(comp, t * tick, h, 1)
            if s:
                self.t_ticks = t
                self._check(s, x, "fmi2DoStep")
            t += xs
            c.n_fast += 1
            if report is not None and not c.n_fast & 1023:   # a long run of it: progress too
                c.t = t
                report(c)
        x.next = t
        x.end = None if read_at == t else t   # its outputs at t are read already
        c.t, c.rec_next = t, rec_next

    def _report(self, c: "_Clock") -> None:
        """Progress (called every 1024 master times), at most twice a second."""
        now = _time.perf_counter()
        if now - c.last_report > 0.5:
            self.progress(c.t / c.stop, now - c.wall0)
            c.last_report = now

    def close(self):
        # FMI 2.0, 2.1.3: after fmi2Error only fmi2FreeInstance (or reset) may be called;
        # after fmi2Fatal nothing at all. pythonfmu 0.7.0 releases its Python objects when
        # it reports fatal and again in fmi2FreeInstance, a double free that corrupts the
        # interpreter: a fatal instance is left alone (a small leak per failed run).
        note = self.note
        for inst in self.insts.values():
            if inst.comp is None:
                continue
            note[0] = inst.index
            if inst.failed < 3:
                note[1] = CALL_INDEX["fmi2Terminate"]
                raw(inst.fmu, "fmi2Terminate")(inst.comp)
            if inst.failed < 4:
                note[1] = CALL_INDEX["fmi2FreeInstance"]
                free_instance(inst.fmu)
            inst.comp = None
        note[0] = note[1] = 0
        if self._own_tmp and self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)


def _batches(variables):
    """Per FMI type: (value-reference array, value array, count, names), for batched calls."""
    for typ in TYPES:
        vs = [v for v in variables if v.type == typ]
        if vs:
            vr = (ctypes.c_uint * len(vs))(*[v.valueReference for v in vs])
            yield typ, (vr, (CTYPE[typ] * len(vs))(), len(vs), [v.name for v in vs])


def _feedthrough_order(insts: list[_Inst], cfg: Config) -> list[_Inst]:
    """FMUs in an order where a feedthrough FMU's inputs are set (and its outputs re-read)
    before the FMUs it feeds get theirs; config order otherwise, and to break loops."""
    names = [i.name for i in insts]
    feed = {i.name for i in insts if i.feedthrough}
    deps = {n: {c.src[0] for c in cfg.connections
                if c.dst[0] == n and c.src[0] in feed and c.src[0] in names and c.src[0] != n}
            for n in names}
    return _kahn(insts, deps)


def _kahn(insts, deps):
    names = [i.name for i in insts]
    out, done = [], set()
    while len(out) < len(names):
        ready = [n for n in names if n not in done and deps[n] <= done]
        n = ready[0] if ready else next(n for n in names if n not in done)
        out.append(n)
        done.add(n)
    by = {i.name: i for i in insts}
    return [by[n] for n in out]


def _delay0_order(insts: list[_Inst], cfg: Config) -> list[_Inst]:
    """Delay-0 FMUs in dependency order among themselves (config order breaks ties/loops)."""
    names = [i.name for i in insts]
    deps = {n: {c.src[0] for c in cfg.connections if c.dst[0] == n and c.src[0] in names and c.src[0] != n}
            for n in names}
    return _kahn(insts, deps)
