"""The ``SystemStructure.ssd`` a config is written as (see the package docstring)."""
from __future__ import annotations

import json
import math
from pathlib import Path

from cosim.engine.config import Config
from cosim.engine.fmi import variable_map
from cosim.interop.ssp.annotation import _generator, _seconds, annotation
from cosim.interop.ssp.names import FMU_MIME, NSMAP, OSP_TYPE, OUR_TYPE, PARAMETER_SET_NAME


def _xs_double(x) -> str:
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(x)


def _xs_value(value, typ: str) -> str:
    if typ == "Real":
        return _xs_double(value)
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def ssd_text(cfg: Config, mds: dict, sources: dict) -> str:
    """The ``SystemStructure.ssd`` of a prepared config (see the module docstring).

    ``mds``: instance -> model description; ``sources``: instance -> archive path.
    """
    from lxml import etree

    def q(prefix, local):
        return f"{{{NSMAP[prefix]}}}{local}"

    def sub(parent, prefix, local, **attrs):
        return etree.SubElement(parent, q(prefix, local), {k: str(v) for k, v in attrs.items()})

    name = cfg.scenario or Path(cfg.file).stem
    description = cfg.raw.get("description")
    root = etree.Element(q("ssd", "SystemStructureDescription"), nsmap=NSMAP)
    root.set("name", name)
    root.set("version", "1.0")
    root.set("generationTool", _generator())
    system = sub(root, "ssd", "System", name=name)
    if isinstance(description, str) and description:
        system.set("description", description)
    elements = sub(system, "ssd", "Elements")
    connected = {(c.src[0], c.src[1]) for c in cfg.connections} | {(c.dst[0], c.dst[1]) for c in cfg.connections}
    for spec in cfg.fmus:
        md = mds[spec.name]
        vm = variable_map(md)
        comp = sub(elements, "ssd", "Component", name=spec.name, type=FMU_MIME, source=sources[spec.name])
        wanted = {v for i, v in connected if i == spec.name}
        wanted |= {n for n in spec.start if vm[n].causality == "parameter"}
        if wanted:
            connectors = sub(comp, "ssd", "Connectors")
            for v in md.modelVariables:
                if v.name in wanted:
                    conn = sub(connectors, "ssd", "Connector", name=v.name, kind=v.causality)
                    sub(conn, "ssc", v.type)
        if spec.start:
            binding = sub(sub(comp, "ssd", "ParameterBindings"), "ssd", "ParameterBinding")
            pset = sub(sub(binding, "ssd", "ParameterValues"), "ssv", "ParameterSet", version="1.0",
                       name=PARAMETER_SET_NAME)
            params = sub(pset, "ssv", "Parameters")
            for n, value in spec.start.items():
                typ = vm[n].type
                sub(sub(params, "ssv", "Parameter", name=n), "ssv", typ, value=_xs_value(value, typ))
        hint = sub(sub(comp, "ssd", "Annotations"), "ssc", "Annotation", type=OSP_TYPE)
        sub(hint, "osp", "StepSizeHint", value=_xs_double(_seconds(spec.step, cfg.tick)))
    if cfg.connections:
        connections = sub(system, "ssd", "Connections")
        for c in cfg.connections:
            e = sub(connections, "ssd", "Connection", startElement=c.src[0], startConnector=c.src[1],
                    endElement=c.dst[0], endConnector=c.dst[1])
            if c.transformed:
                sub(e, "ssc", "LinearTransformation", factor=_xs_double(c.factor), offset=_xs_double(c.offset))
    base = 0
    for spec in cfg.fmus:
        base = math.gcd(base, spec.step)
    experiment = sub(root, "ssd", "DefaultExperiment", startTime="0.0",
                     stopTime=_xs_double(_seconds(cfg.stop, cfg.tick)))
    algo = sub(sub(experiment, "ssd", "Annotations"), "ssc", "Annotation", type=OSP_TYPE)
    sub(sub(algo, "osp", "Algorithm"), "osp", "FixedStepAlgorithm", baseStepSize=_xs_double(_seconds(base, cfg.tick)))
    ours = sub(sub(root, "ssd", "Annotations"), "ssc", "Annotation", type=OUR_TYPE)
    sub(ours, "fcs", "Config", format="application/json").text = json.dumps(annotation(cfg, mds), indent=1)
    etree.indent(root, space="  ")
    for el in root.iter(q("ssd", "Connector"), q("ssv", "Parameter")):
        el.text = el[0].tail = None  # one line each: <ssd:Connector ...><ssc:Real/></ssd:Connector>
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + etree.tostring(root, encoding="unicode") + "\n"
