"""Base class of our FMU wrappers: binds FMI variables to a core and fixes pythonfmu's XML.

This module travels inside every FMU (vendored by :mod:`fmus.builder` under the FMU's
build-unique package), so it imports only pythonfmu (or pythonfmu3) and the standard library.

One class for FMI 2.0 and FMI 3.0: the builder writes ``FMI = "3"`` into the copy an FMI 3.0
build carries, and the slave is then a pythonfmu3 ``Fmi3Slave`` with the same variables
(``Real`` -> Float64, ``Integer`` -> Int32), an independent ``time`` variable and
FMI 3.0's model structure. Wrappers name variable kinds with this module's
:data:`Real`, :data:`Integer`, :data:`Boolean`, :data:`String`.

pythonfmu 0.7.0 writes a modelDescription that ``fmpy validate`` and other tools reject:
Integer variables without ``variability="discrete"``, outputs without ``initial`` (so an
InitialUnknowns list would be required), outputs without a ``dependencies`` list (OMSimulator
then assumes direct feedthrough everywhere and reports algebraic loops), and no units. The
one place that fixes all of it is :meth:`CoreSlave.to_xml`.
"""
from __future__ import annotations

import collections
import traceback
from functools import partial
from operator import attrgetter, itemgetter
from xml.etree.ElementTree import Element, SubElement

#: The FMI version of this copy: "2", or "3" (written by the builder for an FMI 3.0 build).
FMI = "2"

if FMI == "3":
    from pythonfmu3 import Boolean as _Boolean
    from pythonfmu3 import Float64 as _Real
    from pythonfmu3 import Fmi3Slave as _Slave
    from pythonfmu3 import Int32 as _Integer
    from pythonfmu3 import String as _String
    from pythonfmu3.enums import Fmi3Causality as Causality
    from pythonfmu3.enums import Fmi3Initial as Initial
    from pythonfmu3.enums import Fmi3Status as Status
    from pythonfmu3.enums import Fmi3Variability as Variability
else:
    from pythonfmu import Boolean as _Boolean
    from pythonfmu import Fmi2Slave as _Slave
    from pythonfmu import Integer as _Integer
    from pythonfmu import Real as _Real
    from pythonfmu import String as _String
    from pythonfmu.enums import Fmi2Causality as Causality
    from pythonfmu.enums import Fmi2Initial as Initial
    from pythonfmu.enums import Fmi2Status as Status
    from pythonfmu.enums import Fmi2Variability as Variability

#: Variable kinds, as the wrappers name them (FMI 2.0 type names).
Real, Integer, Boolean, String = "Real", "Integer", "Boolean", "String"
_KINDS = {Real: _Real, Integer: _Integer, Boolean: _Boolean, String: _String}

#: Display of the SI units we use, as FMI ``BaseUnit`` exponents.
_SI = {
    "s": {"s": 1}, "A": {"A": 1}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2}, "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "F": {"kg": -1, "m": -2, "s": 4, "A": 2}, "Hz": {"s": -1}, "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1}, "N.m": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
    "Wb": {"kg": 1, "m": 2, "s": -2, "A": -1}, "kg.m2": {"kg": 1, "m": 2}, "1": {},
    "V.s": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
}

#: Content hash of the cores this FMU carries; the builder writes it when it vendors this file.
CORE_HASH = ""
#: The package the builder vendored this FMU's cores into (written by the builder).
PACKAGE = ""
VERSION = "0.1.0"

PYTHON_NOTE = ("Built with pythonfmu (pythonfmu3 for FMI 3.0): runs CPython 3 with numpy and scipy. "
               "Built on Linux x86_64 with a C compiler, it loads the Python it was built with in any host (resources/"
               "fcsmpc_build.json; FCSMPC_LIBPYTHON, FCSMPC_PYTHONHOME, FCSMPC_PYTHONPATH point it "
               "elsewhere); otherwise a C/C++ host must preload libpython.")


class CoreSlave(_Slave):
    """An FMI 2.0 (or 3.0) co-simulation slave that only binds names to a numerical core.

    Subclasses create their core in ``__init__``, declare variables with :meth:`parameter`,
    :meth:`input`, :meth:`output`, and implement ``do_step``. Parameters are bound to core
    attributes; after any parameter change the core's ``validate()`` runs before the next
    step (and at ``exitInitializationMode``), so a non-physical value fails with an FMI
    error and a log line naming the parameter and the accepted range.
    """


    #: modelDescription ``version``: the package version and the cores' content hash
    version = f"{VERSION}+core.{CORE_HASH[:12]}" if CORE_HASH else VERSION

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.version = type(self).version   # pythonfmu3 sets an instance attribute None
        self._units: dict[str, str] = {}
        self._depends: dict[str, tuple[str, ...]] = {}
        self._getters: dict[str, dict] = {}
        self._grouped: dict[int, tuple[int, int]] = {}   # vr -> (group, index in its values)
        self._group_fns: list = []
        self._plans: dict = {}                             # (kind, vrs) -> the values function
        self._setters: dict[str, dict] = {}
        self._dirty = True
        self.core = None
        self.time = 0.0
        if FMI == "3":  # FMI 3.0 wants exactly one independent variable
            self._register(_Real("time", causality=Causality.independent, variability=Variability.continuous,
                                 description="simulation time", getter=lambda: self.time),
                           Real, "s", settable=False)

    def bind(self, core):
        """Make ``core`` this slave's core, after checking it is the vendored copy.

        pythonfmu puts every instance's resources folder first on ``sys.path`` and Python
        keeps the first ``plants`` it imported, so an FMU could silently run the installed
        package or another FMU's copy. The builder renames the vendored cores to a package
        named after this FMU build's content hash; a core from any other package is refused.
        """
        module = type(core).__module__
        if PACKAGE and not module.startswith(PACKAGE + "."):
            raise ImportError(f"{self.instance_name}: core {module} is not this FMU's vendored "
                              f"copy {PACKAGE} (import rewrite missed?)")
        self.core = core
        return core

    # -- declaration helpers -------------------------------------------------------------
    def parameter(self, name, unit, description, obj, attr=None, kind=Real, tunable=True):
        """A parameter bound to ``obj.attr`` (default attr = name)."""
        attr = attr or name

        def setter(v, obj=obj, attr=attr):
            setattr(obj, attr, v)
            self._dirty = True

        var = _KINDS[kind](name, causality=Causality.parameter,
                           variability=Variability.tunable if tunable else Variability.fixed,
                           description=description, getter=partial(getattr, obj, attr), setter=setter)
        self._register(var, kind, unit)

    def input(self, name, unit, description, start, kind=Real, on_change=None):
        """An input stored as an attribute of the slave (read it in ``do_step``).

        ``on_change()`` runs after every set: for outputs that feed the input through.
        """
        setattr(self, name, start)
        setter = partial(setattr, self, name)
        if on_change is not None:
            def setter(v, name=name):
                setattr(self, name, v)
                on_change()
        var = _KINDS[kind](name, causality=Causality.input, description=description,
                           variability=Variability.discrete if kind != Real else None,
                           getter=partial(getattr, self, name), setter=setter)
        self._register(var, kind, unit)

    def output(self, name, unit, description, getter, kind=Real, depends=()):
        """An output read through ``getter``; ``depends`` lists the inputs it feeds through."""
        var = _KINDS[kind](name, causality=Causality.output, initial=Initial.exact,
                           variability=Variability.discrete if kind != Real else None,
                           description=description, getter=getter)
        self._register(var, kind, unit)
        self._depends[name] = tuple(depends)

    def switch_counters(self, core, n=6):
        """Integer outputs ``n_on_S1..`` and ``n_com_S1..``: turn-ons and all state changes
        per switch, from ``core.n_on`` and ``core.n_com`` (so f_sw is exact at any record step)."""
        for key, what in (("on", "turn-on events"), ("com", "state changes")):
            for j in range(n):
                self.output(f"n_{key}_S{j + 1}", None, f"{what} of switch S{j + 1} since start",
                            lambda j=j, a=f"n_{key}": getattr(core, a)[j], kind=Integer)
        # read together: both lists once per call, not a property per counter
        names = [f"n_{key}_S{j + 1}" for key in ("on", "com") for j in range(n)]
        self.group(names, lambda: (*core.n_on[:n], *core.n_com[:n]))

    def dead_time_outputs(self, core):
        """Real outputs ``dead_an, dead_bn, dead_cn`` (V s) of a two-level plant with dead
        time, from the core's attributes of those names."""
        for x in "abc":
            self.output(f"dead_{x}n", "V.s", f"phase {x}: integral since the start of what the dead time "
                        "took from the ideal-switch voltage of the commanded gates (0 without dead time)",
                        partial(getattr, core, f"dead_{x}n"))

    def group(self, names, values):
        """Outputs read together: ``values()`` returns theirs in the order of ``names``; a
        get of several of them calls it once (their own getters stay for single reads)."""
        vrs = {v.name: v.value_reference for v in self.vars.values()}
        gid = len(self._group_fns)
        self._group_fns.append(values)
        for i, name in enumerate(names):
            self._grouped[vrs[name]] = (gid, i)
        self._plans.clear()

    def _register(self, var, kind, unit, settable=True):
        self.register_variable(var, nested=False)
        if not settable:
            var.setter = None
        self._getters.setdefault(kind, {})[var.value_reference] = var.getter
        if var.setter is not None:
            self._setters.setdefault(kind, {})[var.value_reference] = var.setter
        if unit is not None:
            self._units[var.name] = unit

    # -- fast get/set: pythonfmu's loop type-checks every variable on every call, which is
    #    most of the cost of a plant step; a dict per type does the same check once per vr
    def _get(self, kind, vrs):
        key = (kind, tuple(vrs))
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._plan(kind, key[1])
        return plan()

    def _plan(self, kind, vrs):
        """A function returning the values of ``vrs`` (cached per ``vrs``): each group they
        touch called once, a run of outputs that are attributes of one object
        (``partial(getattr, obj, name)``) read by one ``attrgetter``, every other getter
        called; the values picked in order."""
        try:
            getters = self._getters[kind]
            singles = [getters[vr] for vr in vrs]
        except KeyError:
            raise TypeError(f"{self.instance_name}: a value reference in {list(vrs)} is not a "
                            f"{kind} variable") from None
        if len(vrs) < 2:
            return lambda: [g() for g in singles]
        sizes = collections.Counter(g for g, _ in self._grouped.values())
        fetch, base, order, flat = [], {}, [], 0    # fetch: [kind, obj or fn, names]
        for vr, g in zip(vrs, singles):
            if vr in self._grouped:
                gid, i = self._grouped[vr]
                if gid not in base:
                    base[gid] = flat
                    fetch.append(["fn", self._group_fns[gid], None])
                    flat += sizes[gid]
                order.append(base[gid] + i)
                continue
            if isinstance(g, partial) and g.func is getattr and len(g.args) == 2 and not g.keywords:
                obj, name = g.args
                if fetch and fetch[-1][0] == "attr" and fetch[-1][1] is obj:
                    fetch[-1][2].append(name)
                else:
                    fetch.append(["attr", obj, [name]])
            else:
                fetch.append(["fn", lambda g=g: (g(),), None])
            order.append(flat)
            flat += 1
        fns = []
        for how, f, names in fetch:
            if how == "fn":
                fns.append(f)
            elif len(names) > 1:   # attrgetter of several names returns their tuple
                fns.append(partial(attrgetter(*names), f))
            else:
                fns.append(lambda a=attrgetter(names[0]), o=f: (a(o),))
        if order == list(range(flat)):
            if len(fns) == 1:
                one = fns[0]
                return lambda: list(one())
            pick = list
        else:
            pick = lambda vals, ig=itemgetter(*order): list(ig(vals))

        def values():
            vals = []
            for f in fns:
                vals += f()
            return pick(vals)
        return values

    def _set(self, kind, vrs, values):
        try:
            setters = self._setters[kind]
            for vr, v in zip(vrs, values):
                setters[vr](v)
        except KeyError:
            raise TypeError(f"{self.instance_name}: a value reference in {list(vrs)} is not a "
                            f"settable {kind} variable") from None

    def get_real(self, vrs):
        return self._get("Real", vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    # FMI 3.0 names (pythonfmu3)
    def get_float64(self, vrs):
        return self._get("Real", vrs)

    def get_int32(self, vrs):
        return self._get("Integer", vrs)

    def set_float64(self, vrs, values):
        self._set("Real", vrs, values)

    def set_int32(self, vrs, values):
        self._set("Integer", vrs, values)

    # -- FMI life cycle ------------------------------------------------------------------
    def _validate_core(self):
        try:
            self.core.validate()
        except ValueError as e:
            self.log(f"{self.instance_name}: {e}", Status.error)
            raise
        self._dirty = False

    def exit_initialization_mode(self):
        self._validate_core()

    def do_step(self, current_time, step_size):
        try:
            if self._dirty:
                self._validate_core()
            self.step(current_time, step_size)
        except Exception as e:  # the log is all a foreign host gets: make it say what failed
            self.log(f"{self.instance_name}: do_step at t={current_time!r} s failed: {e}\n"
                     + traceback.format_exc(), Status.error)
            return False
        self.time = current_time + step_size
        return True

    def step(self, t, h):  # pragma: no cover - subclasses implement
        raise NotImplementedError

    # -- modelDescription fixes ----------------------------------------------------------
    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        text = getattr(type(self), "description", None) or self.description
        root.set("description", f"{text} {PYTHON_NOTE}" if text else PYTHON_NOTE)
        if FMI == "3":
            self._fix_fmi3(root)
        else:
            self._fix_fmi2(root)
        unknown = sorted(set(self._units.values()) - set(_SI))
        if unknown:  # a unit without a definition fails fmpy's validation: refuse to build
            raise ValueError(f"{type(self).__name__}: units {unknown} have no entry in _SI")
        used = sorted(set(self._units.values()))
        if used:
            units = Element("UnitDefinitions")
            for u in used:
                base = SubElement(SubElement(units, "Unit", name=u), "BaseUnit")
                for k, e in _SI[u].items():
                    base.set(k, str(e))
            root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
        return root

    def _fix_fmi3(self, root):
        """FMI 3.0: a variable is one element (``<Float64 unit=...>``); an output's
        dependencies are value references."""
        vrs = {}
        for sv in root.find("ModelVariables"):
            vrs[sv.get("name")] = sv.get("valueReference")
            unit = self._units.get(sv.get("name"))
            if unit and sv.tag == "Float64":
                sv.set("unit", unit)
        names = {v: k for k, v in vrs.items()}
        for u in root.find("ModelStructure").findall("Output"):
            deps = self._depends.get(names[u.get("valueReference")], ())
            u.set("dependencies", " ".join(vrs[d] for d in deps))

    def _fix_fmi2(self, root):
        index = {}
        for i, sv in enumerate(root.find("ModelVariables")):
            index[sv.get("name")] = i + 1
            typ = sv[0]
            unit = self._units.get(sv.get("name"))
            if unit and typ.tag == "Real":
                typ.set("unit", unit)
        outputs = root.find("ModelStructure/Outputs")
        if outputs is not None:
            names = {v: k for k, v in index.items()}
            for u in outputs:
                deps = self._depends.get(names[int(u.get("index"))], ())
                u.set("dependencies", " ".join(str(index[d]) for d in deps))
