"""The FMI call layer: the one place that touches fmpy's raw function table.

The master calls FMI functions through ctypes directly (batched value-reference arrays,
no per-call Python wrapping): fmpy's ``FMU2Slave`` keeps them in a private dict,
``fmu._functions``, filled when the shared library is loaded. :func:`raw` is the only
reader of that dict (``tests/cosim/engine/test_fmi.py`` pins the fmpy behaviour it relies
on), for FMI 3.0 FMUs too (:class:`cosim.engine.fmi3.FMU3Adapter` offers the same table).
Also here: reading a model description (:func:`read_fmu`), the FMI 2.0 callbacks with the
log they fill (:class:`Logbook`), and freeing an instance without unloading its library.
"""
from __future__ import annotations

import collections
import ctypes

from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)

CTYPE = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
#: The FMI calls a note of the call in progress names (:class:`cosim.engine.master.Master`).
CALLS = ("", "fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
         "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Get*", "fmi2Set*", "fmi2Terminate",
         "fmi2FreeInstance")
CALL_INDEX = {name: i for i, name in enumerate(CALLS)}
CALL_INDEX.update({f"fmi2{op}{t}": CALL_INDEX[f"fmi2{op}*"] for op in ("Get", "Set")
                   for t in ("Real", "Integer", "Boolean", "String")})
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3   # fmi2StatusKind
TYPES = ("Real", "Integer", "Boolean")
_LOG_LINES = 50


def raw(fmu, function: str):
    """The ctypes function ``function`` (an FMI 2.0 name, e.g. ``"fmi2DoStep"``) of a loaded
    FMU: called as ``f(component, ...)``, it returns the FMI status as an int."""
    return fmu._functions[function]


_BARE = ctypes.CFUNCTYPE(ctypes.c_int)


def bare(fmu, function: str):
    """``function`` of a loaded FMI 2.0 library without ctypes' per-call argument
    conversion, for the master's hot get and set calls (0.6 us of 2.6 us per call on
    our FMUs here). Every argument must then be a ctypes object of the C type: a
    ``c_void_p`` component, a ``c_uint`` array, a ``c_size_t`` count and a value array.
    None when ``fmu`` has no such function (the FMI 3.0 adapter's Python wrappers)."""
    f = fmu._functions.get(function)
    if not isinstance(f, ctypes._CFuncPtr):
        return None
    return _BARE(ctypes.cast(f, ctypes.c_void_p).value)


def read_fmu(path):
    """The model description of an FMI 2.0 or 3.0 co-simulation FMU, FMI 3.0 types given
    the names the master knows (:func:`cosim.engine.fmi3.normalise`); ValueError saying why not."""
    from cosim.engine import fmi3

    try:
        md = read_model_description(path, validate=False)
    except Exception as e:
        raise ValueError(f"{path} is not a readable FMU: {e}") from None
    if (md.fmiVersion != "2.0" and not fmi3.is_fmi3(md)) or md.coSimulation is None:
        raise ValueError(f"{path}: expected an FMI 2.0 or 3.0 co-simulation FMU (fmiVersion "
                         f"{md.fmiVersion}{'' if md.coSimulation else ', model exchange only'})")
    if fmi3.is_fmi3(md):
        fmi3.normalise(md)  # Float64 -> Real, Int32 -> Integer: what check() and the master know
    return md


class Logbook:
    """Collects every instance's log messages: the last lines per instance, and warnings."""

    def __init__(self):
        self.lines = collections.defaultdict(lambda: collections.deque(maxlen=_LOG_LINES))
        self.warnings: list[str] = []
        self.status_warnings: dict = {}   # (instance, FMI function) -> fmi2Warning returns
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._formatted = None

    def callbacks_for(self, md):
        """The FMI 2.0 callbacks for an FMU. The logger is variadic (printf-style): ctypes
        sees only the format string, so FMUs that pass their text as arguments ("%s", text)
        get fmpy's native proxy, which formats it first. pythonfmu FMUs pass the text itself
        as the format, where a '%' would read arguments that are not there: they get the
        plain callback."""
        if (md.generationTool or "").startswith("PythonFMU"):
            return self.callbacks
        if self._formatted is None:
            from fmpy.logging import addLoggerProxy

            self._formatted = fmi2CallbackFunctions()
            self._formatted.logger = self.callbacks.logger
            self._formatted.allocateMemory = self.callbacks.allocateMemory
            self._formatted.freeMemory = self.callbacks.freeMemory
            addLoggerProxy(ctypes.byref(self._formatted))
        return self._formatted

    def _log(self, env, instance, status, category, message):
        name = instance.decode(errors="replace") if instance else "?"
        text = message.decode(errors="replace") if message else ""
        label = ["ok", "warning", "discard", "error", "fatal", "pending"][status] if 0 <= status <= 5 else str(status)
        self.lines[name].append(f"[{label}] {text}")
        if status == 1:
            self.warnings.append(f"{name}: {text}")


def variable_map(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def free_instance(fmu: FMU2Slave) -> None:
    """``fmi2FreeInstance`` without unloading the shared library.

    fmpy's ``freeInstance`` also ``dlclose``s the library. A pythonfmu FMU leaves Python
    objects behind whose code lives in that library, and the garbage collector then
    crashes the process when it reaches them (seen here after a few hundred instances).
    Libraries stay loaded until the process ends; a second load of the same file is
    only a reference count.
    """
    if fmu.component is not None:
        raw(fmu, "fmi2FreeInstance")(fmu.component)
        fmu.component = None


