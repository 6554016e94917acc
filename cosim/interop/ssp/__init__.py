"""SSP 1.0 archives: a config out as an ``.ssp``, and an ``.ssp`` (ours or another tool's) in
as a :class:`~cosim.engine.config.Config`.

An ``.ssp`` is a zip of ``SystemStructure.ssd`` (the system: components, connectors,
parameter values, connections, default experiment) and the files it references.
:func:`export` writes one from a config; :func:`load` (what ``experiment.load("x.ssp")`` calls)
reads one back. This module maps between the two formats and nothing else: it reads model
descriptions to check names and types, but it never loads an FMU or runs anything.

Export (``cosim export-ssp CONFIG -o system.ssp``)
--------------------------------------------------
The built-in FMUs are built and every FMU path resolved as for ``cosim run``
(:func:`cosim.experiment.prepare`), then::

    system.ssp
      SystemStructure.ssd
      resources/<file>.fmu          each distinct FMU file once (a name clash gets _2, _3, ...)

``SystemStructure.ssd``, prefixes ``ssd:``, ``ssc:``, ``ssv:``, ``osp:`` written literally
(libcosim matches them as text)::

    ssd:SystemStructureDescription name=SCENARIO version="1.0" generationTool="fcsmpc-cosim X"
      ssd:System name=SCENARIO description=DESCRIPTION
        ssd:Elements
          ssd:Component name=INSTANCE type="application/x-fmu-sharedlibrary" source="resources/F.fmu"
            ssd:Connectors            model-description order; kind = the variable's causality
              ssd:Connector name=V kind="output|input|parameter"   <ssc:Real|Integer|Boolean|String/>
            ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues
              ssv:ParameterSet version="1.0" name="default"/ssv:Parameters   (one name: Ecos applies a set by name)
                ssv:Parameter name=V   <ssv:Real|Integer|Boolean|String value=.../>   config order
            ssd:Annotations/ssc:Annotation type="com.opensimulationplatform"
              osp:StepSizeHint value=STEP_S
        ssd:Connections
          ssd:Connection startElement startConnector endElement endConnector   config order
            ssc:LinearTransformation factor offset    only where factor != 1 or offset != 0
      ssd:DefaultExperiment startTime="0.0" stopTime=STOP_S
        ssd:Annotations/ssc:Annotation type="com.opensimulationplatform"
          osp:Algorithm/osp:FixedStepAlgorithm baseStepSize=BASE_S
      ssd:Annotations/ssc:Annotation type="org.fcsmpc-cosim"
        fcs:Config format="application/json"  {JSON}       xmlns:fcs = NS_OURS

Mapping rules:

- Connectors: every output and input used in a connection and every parameter with a
  start value. An input that has a start value but no connection gets no connector (fmpy's
  ``simulate_ssp`` writes every input connector each step, 0.0 when nothing drives it, and
  links an unconnected one to the wrong source); its value is still in the parameter set.
- Start values: the config's, typed by the model description (a Real written ``520`` is
  ``520.0``); floats are written with ``repr`` (``INF``, ``-INF``, ``NaN`` for non-finite),
  so they read back bit for bit.
- Steps, stop time: exact decimal seconds of the tick counts. ``baseStepSize`` is the
  greatest common divisor of the steps (the finest step when each step is a multiple of
  it, as in every built-in scenario): libcosim rounds each hint down to a multiple of it.
- Connections: type conversions between Real, Integer and Boolean are implicit in SSP;
  ``factor``/``offset`` become ``ssc:LinearTransformation`` (libcosim applies it on Real
  links and refuses it on Integer ones; fmpy ignores it).
- What SSP cannot say goes into our annotation, one JSON object whose keys are the config's:
  ``version`` (1), ``generator``, ``scenario``, ``config``, ``description``, ``tick``,
  ``align_events``, ``variables`` (the scenario's variables, for the record: they are
  already resolved into the steps and start values), ``fmus`` (``{instance: {"delay":
  0|1}}``: every controller's computation delay, and any other instance's if the config
  set it), ``connections`` (``[{"from", "to", "threshold"}]``: Boolean thresholds),
  ``events`` (``at`` in s), ``record``, ``metrics``, ``plots``. Other tools ignore it
  (SSP: unknown annotations are skipped), so they use their own delay and recording.

What other tools make of an exported archive (libcosim 0.11.2 through libcosimpy 0.0.6,
fmpy 0.3.32; both checked in ``tests/cosim/interop/test_ssp.py``):

- libcosim (``CosimExecution.from_ssp_file``) reads the step hints, the base step, the
  parameter bindings (Booleans included) and linear transformations on Real links. Its
  fixedStep algorithm is Jacobi with decimation, our ``delay = 1``: a ``delay = 0``
  controller acts one sample later there. With ``delay = 1`` the gates equal ours at every
  base step and the currents agree to round-off (it hands the FMUs
  ``double(t + h) - double(t)``, a few ulps off our step). It ignores ``stopTime`` (the
  caller gives the stop time) and our annotation (events, recording, thresholds).
- fmpy: ``fmpy.ssp.ssd.read_ssd`` validates the SSD against the SSP 1.0 schema and reads
  it, but never finds ``ssc:LinearTransformation`` (it looks in the ssd namespace).
  ``fmpy.ssp.simulation.simulate_ssp`` runs every FMU at one global step (no hints),
  Jacobi, without the parameter bindings (give them as ``parameter_set=``, names
  ``instance.variable``, Booleans as bools: a string "false" is set as true) and without
  transformations; its row labelled ``t`` holds the values after the step, at ``t + h``.

- Ecos 0.7.2 (ecospy; ``tests/cosim/interop/test_ecos.py``): reads the step hints and the
  parameter bindings, but applies a parameter set only when named: ``--parameterSet
  default`` (every component's set is called ``default`` for that). Jacobi with decimation
  like libcosim, but a decimated FMU's outputs are published after the first base step of
  its step: a controller's gates act one base step after the sample, not at the next
  sample. With every FMU at one step the gates and currents equal ours.

Import (``cosim run system.ssp``, ``experiment.load("system.ssp")``)
-----------------------------------------------------------------
The archive is extracted to a temporary folder that lives as long as the returned Config
(removed when it is garbage-collected, or at exit). Then:

- FMUs from ``ssd:Component`` (``source`` a relative path inside the archive); the step
  from its ``osp:StepSizeHint``, else the base step (``osp:FixedStepAlgorithm``
  ``baseStepSize``); start values from the component's ``ssd:ParameterBindings`` (inline
  ``ssv:ParameterSet`` or ``source=`` an ``.ssv`` file in the archive, with ``prefix``;
  later bindings win) and from the system's (names ``instance.variable``; they win over
  the component's, as SSP says);
- connections from ``ssd:Connection`` (with ``ssc:LinearTransformation``);
- the stop time from ``ssd:DefaultExperiment stopTime`` (``--set stop_time=S`` overrides;
  ``startTime`` must be 0);
- our annotation if present. Without it (a foreign ``.ssp``): the tick is 1 ns, delays
  follow the master's rule (1 for a controller, see :mod:`cosim.experiment`), every output is
  recorded at the finest step, no events, metrics or plots.

``--set`` takes ``instance.variable`` (a start value) and ``stop_time``; the exported
scenario's variables cannot be set, they are resolved already.

Stricter than SSP, so that a mistake is an error and not a silent change: a parameter
name that matches no variable is an error (SSP says ignore it), as is a connector whose
kind or type disagrees with the FMU's variable (SSP also calls this an error). Not
supported, each a :class:`ConfigError` naming the element: nested ``ssd:System``,
``ssd:SignalDictionaryReference``, connections to the system's own connectors, mapping
transformations (``ssc:BooleanMappingTransformation`` ...), ``ssd:ParameterMapping``,
unit conversion (Real connectors with different units), Enumeration or Binary values,
``sourceBase="component"``, a component that is not an FMI 2.0 co-simulation FMU (or
asks for ``implementation="ModelExchange"``), URIs that are not relative paths inside the
archive, an osp algorithm other than FixedStepAlgorithm, a ``startTime`` other than 0.
Ignored: geometry, graphical elements, signal dictionaries, unit definitions (a parameter
value's unit is not converted), enumerations, other tools' annotations. Every error names the archive, the file inside it and the element:
``system.ssp: SystemStructure.ssd: Connection plant.x -> ctrl.y (line 40): ...``.
"""
from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

from cosim.engine.check import check as engine_check
from cosim.engine.config import Config
from cosim.engine.errors import ConfigError
from cosim.interop.ssp.archive import add, extract, member_names
from cosim.interop.ssp.names import NS_OURS, SSD  # noqa: F401  (names other modules read)
from cosim.interop.ssp.reader import Reader
from cosim.interop.ssp.writer import ssd_text


def export(cfg: Config, mds: dict, out) -> Path:
    """Write ``cfg`` as an SSP 1.0 archive at ``out``; return its path. ``cfg`` is prepared
    (built-in FMUs built, checked: :func:`cosim.experiment.prepare`), ``mds`` its model
    descriptions, so a bad config was a :class:`ConfigError` before anything is written.
    """
    sources, files = member_names(cfg)
    text = ssd_text(cfg, mds, sources)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.is_dir():
        raise ConfigError(f"{out} is a folder; expected the archive to write", key="-o")
    part = out.with_name(out.name + ".part")
    try:
        with zipfile.ZipFile(part, "w") as z:
            add(z, SSD, text.encode(), zipfile.ZIP_DEFLATED)
            for arc, path in files.items():
                add(z, arc, Path(path).read_bytes(), zipfile.ZIP_STORED)  # an FMU is a zip already
        part.replace(out)
    except OSError as e:  # a full disk: no half archive left behind, and the file named
        part.unlink(missing_ok=True)
        raise OSError(e.errno, e.strerror, str(out)) from None
    except BaseException:  # Ctrl-C: no half archive left behind either
        part.unlink(missing_ok=True)
        raise
    return out


def load(path, sets: list[str] | None = None, check=None) -> Config:
    """Read an SSP 1.0 archive as a validated Config (see the module docstring); ``check(cfg,
    mds)`` validates it against the model descriptions (default :func:`cosim.engine.check.check`;
    the experiment layer passes its own, which checks the figures and plots too).

    The FMUs are extracted to a temporary folder kept alive by the Config (attribute
    ``ssp_dir``); every problem is a :class:`ConfigError` naming the archive, the file in it
    and the element.
    """
    path = Path(path)
    tmp = tempfile.TemporaryDirectory(prefix="cosim-ssp-")
    try:
        extract(path, Path(tmp.name))
        cfg = Reader(str(path), Path(tmp.name), check or engine_check).config(list(sets or []))
    except BaseException:
        tmp.cleanup()
        raise
    cfg.ssp_dir = tmp  # the extracted FMUs live as long as the Config
    return cfg
