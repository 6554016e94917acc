"""An archive's ``SystemStructure.ssd`` (and its ``.ssv`` files) read into the raw table of
:func:`cosim.engine.config.from_dict`, checked against the FMUs' model descriptions; every
problem a :class:`ConfigError` naming the archive, the file in it and the element."""
from __future__ import annotations

import posixpath
import urllib.parse
from pathlib import Path

from cosim.engine.config import Config, from_dict, key_prefix
from cosim.engine.errors import ConfigError
from cosim.engine.fmi import read_fmu
from cosim.interop.ssp.annotation import AnnotationReader
from cosim.interop.ssp.elements import children, split_tag
from cosim.interop.ssp.names import (FMU_MIME, NS_OSP, NS_SSC, NS_SSD, NS_SSV, OSP_TYPE, OUR_TYPE, SSD, _ANNOTATED, _VALUE_TYPES)
from cosim.interop.ssp.ssv import SsvReader


class Reader(SsvReader, AnnotationReader):
    """One archive's SSD (and .ssv files) -> the raw dict of :func:`cosim.engine.config.from_dict`."""

    def __init__(self, file: str, root: Path, check):
        self.file, self.root, self.check = file, root, check
        self.where: dict[str, str] = {}   # config key -> the SSD element it came from
        self.ann_loc = f"{SSD}: Annotation {OUR_TYPE}"

    # -- small helpers
    def err(self, loc: str, message: str) -> ConfigError:
        return ConfigError(message, self.file, loc)

    def unsupported(self, loc: str, el, what: str | None = None) -> ConfigError:
        ns, name = split_tag(el)
        prefix = {NS_SSD: "ssd:", NS_SSC: "ssc:", NS_SSV: "ssv:", NS_OSP: "osp:"}.get(ns, f"{{{ns}}}" if ns else "")
        return self.err(loc, f"unsupported element {prefix}{name} (line {el.sourceline})"
                        + (f": {what}" if what else ""))

    def parse(self, rel: str):
        from lxml import etree

        parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True,
                                 remove_pis=True, huge_tree=False)
        try:
            return etree.fromstring((self.root / rel).read_bytes(), parser)
        except etree.XMLSyntaxError as e:
            raise self.err(rel, f"not well-formed XML: {e}") from None
        except OSError as e:
            raise self.err(rel, f"cannot read: {e}") from None

    def double(self, el, attr: str, loc: str, default=None):
        text = el.get(attr)
        if text is None:
            return default
        try:
            return float(text.strip())
        except ValueError:
            raise self.err(loc, f"{attr}={text!r} (line {el.sourceline}): expected a number") from None

    def member(self, uri: str, loc: str, what: str) -> tuple[str, Path]:
        """A relative URI inside the archive -> (normalised name, extracted file)."""
        parts = urllib.parse.urlsplit(uri)
        if parts.scheme or parts.netloc or parts.query or parts.fragment:
            raise self.err(loc, f"{what} {uri!r}: only relative paths inside the archive are supported")
        rel = urllib.parse.unquote(parts.path)
        norm = posixpath.normpath(rel)
        if rel.startswith("/") or norm == "." or norm.startswith(".."):
            raise self.err(loc, f"{what} {uri!r} is not a file inside the archive")
        f = self.root / norm
        if not f.is_file():
            raise self.err(loc, f"{what} {uri!r}: no such file in the archive")
        return norm, f

    # -- the SSD
    def config(self, sets: list[str]) -> Config:
        system, experiment, ann = self.document()
        stop, base, base_loc = self.experiment(experiment)
        comps, connections, system_params = self.system(system)
        self.check_sets(sets, ann, stop, experiment)
        fmus_raw, mds, by_name = self.fmus(comps, base, base_loc)
        self.start_values(comps, fmus_raw, system_params, sets, mds)
        raw = {"stop_time": "$stop_time", "variables": {"stop_time": stop}, "units": {"stop_time": "s"},
               "fmus": fmus_raw, "connections": self.connections(connections, by_name)}
        if system.get("description"):
            raw["description"] = system.get("description")
        self.apply_annotation(ann, raw, by_name)
        try:
            cfg = from_dict(raw, self.file, sets, base=self.root)
            self.check(cfg, mds)  # now, so that its errors name the SSD's elements
        except ConfigError as e:
            raise self.remap(e) from None
        cfg.raw["ssp"] = {"archive": self.file, "annotation": bool(ann),
                          **{k: ann[k] for k in ("scenario", "config", "generator", "variables") if k in ann}}
        return cfg

    def document(self):
        """(ssd:System, ssd:DefaultExperiment or None, our annotation's object or {})."""
        root = self.parse(SSD)
        ns, name = split_tag(root)
        if ns != NS_SSD or name != "SystemStructureDescription":
            raise self.err(SSD, f"expected an ssd:SystemStructureDescription (SSP 1.0, namespace {NS_SSD}), "
                                f"got {root.tag}")
        system, experiment, ours = None, None, None
        for el in children(root):
            ns, local = split_tag(el)
            if ns == NS_SSD and local == "System" and system is None:
                system = el
            elif ns == NS_SSD and local == "DefaultExperiment":
                experiment = el
            elif ns == NS_SSD and local == "Annotations":
                ours = self.our_annotation(el) or ours
            elif ns == NS_SSD and local in ("Enumerations", "Units", "MetaData"):
                pass
            else:
                raise self.unsupported(SSD, el)
        if system is None:
            raise self.err(SSD, "no ssd:System")
        return system, experiment, ours or {}

    def check_sets(self, sets: list[str], ann: dict, stop, experiment) -> None:
        """--set takes stop_time and instance.variable: the exported variables are resolved."""
        names = ann.get("variables") or {}
        keys = [s.split("=", 1)[0].strip() for s in sets if "=" in s]
        for k in keys:
            if "." not in k and k != "stop_time" and k in names:
                raise ConfigError(f"{k} is a variable of the exported scenario, resolved already into "
                                  f"this archive's steps and start values; set instance.variable or "
                                  f"stop_time instead", self.file, "--set")
        if stop is None and "stop_time" not in keys:
            loc = f"{SSD}: DefaultExperiment" + (f" (line {experiment.sourceline})" if experiment is not None else "")
            raise self.err(loc, "no stopTime (give one, or --set stop_time=SECONDS)")

    def fmus(self, comps: list, base, base_loc):
        """The [[fmus]] tables (start values empty), model descriptions, components by name."""
        mds, fmus_raw, by_name = {}, [], {}
        for i, c in enumerate(comps):
            loc = c["loc"]
            if c["name"] in by_name:
                raise self.err(loc, f"duplicate component name {c['name']!r}")
            by_name[c["name"]] = c
            mds[c["name"]] = self.model_description(c)
            self.check_connectors(c, mds[c["name"]])
            if c["hint"] is not None:
                step, self.where[f"fmus[{i}].step"] = c["hint"], c["hint_loc"]
            elif base is not None:
                step, self.where[f"fmus[{i}].step"] = base, base_loc
            else:
                raise self.err(loc, "no communication step: neither an osp:StepSizeHint in the component's "
                                    "annotations nor a base step (DefaultExperiment: osp:FixedStepAlgorithm "
                                    "baseStepSize)")
            self.where[f"fmus[{i}]"] = loc
            self.where[f"fmus[{i}].fmu"] = f"{loc}: source"
            # a path, never a built-in FMU's name (a source "vsi_rl" would be one)
            fmu = c["file"] if "/" in c["file"] else "./" + c["file"]
            fmus_raw.append({"name": c["name"], "fmu": fmu, "step": step, "start": {}})
        return fmus_raw, mds, by_name

    def start_values(self, comps: list, fmus_raw: list, system_params: list, sets: list, mds: dict) -> None:
        """Components' bindings, then the system's (which win, as in SSP), into the tables."""
        index = {c["name"]: i for i, c in enumerate(comps)}
        for i, c in enumerate(comps):
            for pname, value, origin in c["params"]:
                fmus_raw[i]["start"][pname] = value
                self.where[f"fmus[{i}].start.{pname}"] = origin
        for pname, value, origin in system_params:
            inst, _, var = pname.partition(".")
            if inst not in index or not var:
                raise self.err(origin, f"system-level parameter {pname!r}: expected 'component.variable' of a "
                                       f"component ({', '.join(index)})")
            fmus_raw[index[inst]]["start"][var] = value
            self.where[f"fmus[{index[inst]}].start.{var}"] = origin
        for s in sets:  # an error in a value given with --set names the --set
            k = s.split("=", 1)[0].strip()
            inst, _, var = k.partition(".")
            if inst in index and var:
                self.where[f"fmus[{index[inst]}].start.{var}"] = f"--set {k}"
        for i, c in enumerate(comps):
            vm = {v.name for v in mds[c["name"]].modelVariables}
            for pname in fmus_raw[i]["start"]:
                if pname not in vm:
                    raise self.err(self.where[f"fmus[{i}].start.{pname}"],
                                   f"the FMU {c['file']} has no variable {pname!r}")

    def connections(self, connections: list, by_name: dict) -> list:
        """The [[connections]] tables; every end a declared connector of a component."""
        out = []
        for j, c in enumerate(connections):
            loc = c["loc"]
            for end in ("start", "end"):
                el_name, conn_name = c[f"{end}Element"], c[f"{end}Connector"]
                if el_name is None:
                    raise self.err(loc, f"a connection to the system's own connector {conn_name!r}: only "
                                        "component-to-component connections are supported")
                if el_name not in by_name:
                    raise self.err(loc, f"{end}Element {el_name!r} is not a component ({', '.join(by_name)})")
                declared = by_name[el_name]["connectors"]
                if conn_name not in declared:
                    raise self.err(loc, f"unknown connector {conn_name!r} of component {el_name!r}: it is not in "
                                        f"its ssd:Connectors ({', '.join(declared) or 'none'})")
            su = by_name[c["startElement"]]["connectors"][c["startConnector"]]["unit"]
            eu = by_name[c["endElement"]]["connectors"][c["endConnector"]]["unit"]
            if su and eu and su != eu and not c["suppress_units"]:
                raise self.err(loc, f"unit conversion ({su} -> {eu}) is not supported")
            raw = {"from": f"{c['startElement']}.{c['startConnector']}",
                   "to": f"{c['endElement']}.{c['endConnector']}"}
            if c["factor"] is not None:
                raw.update(factor=c["factor"], offset=c["offset"])
            self.where[f"connections[{j}]"] = loc
            out.append(raw)
        return out

    def experiment(self, el):
        """(stop s or None, base step s or None, where the base step is written)."""
        if el is None:
            return None, None, None
        loc = f"{SSD}: DefaultExperiment (line {el.sourceline})"
        self.where["stop_time"] = loc
        start = self.double(el, "startTime", loc, 0.0)
        if start != 0.0:
            raise self.err(loc, f"startTime={el.get('startTime')}: the master starts at 0 s")
        stop = self.double(el, "stopTime", loc)
        base = base_loc = None
        for kid in children(el):
            ns, local = split_tag(kid)
            if ns != NS_SSD or local != "Annotations":
                raise self.unsupported(loc, kid)
            for a in self.annotations(kid, OSP_TYPE):
                for algo in children(a):
                    if split_tag(algo) != (NS_OSP, "Algorithm"):
                        raise self.unsupported(f"{loc}: Annotation {OSP_TYPE}", algo)
                    for fixed in children(algo):
                        aloc = f"{loc}: osp:FixedStepAlgorithm (line {fixed.sourceline})"
                        if split_tag(fixed) != (NS_OSP, "FixedStepAlgorithm"):
                            raise self.unsupported(f"{loc}: osp:Algorithm", fixed,
                                                   "only osp:FixedStepAlgorithm is supported")
                        base = self.double(fixed, "baseStepSize", aloc)
                        base_loc = f"{aloc}: baseStepSize"
        return stop, base, base_loc

    def system(self, el):
        if el.get("name") is None:
            raise self.err(f"{SSD}: System (line {el.sourceline})", "missing name")
        loc = f"{SSD}: System {el.get('name')} (line {el.sourceline})"
        comps, connections, params = [], [], []
        for kid in children(el):
            ns, local = split_tag(kid)
            if ns != NS_SSD:
                raise self.unsupported(loc, kid)
            if local == "Elements":
                for e in children(kid):
                    ns2, l2 = split_tag(e)
                    if (ns2, l2) == (NS_SSD, "Component"):
                        comps.append(self.component(e))
                    elif (ns2, l2) == (NS_SSD, "System"):
                        raise self.err(f"{SSD}: System {e.get('name')} (line {e.sourceline})",
                                       "a nested ssd:System is not supported (flatten it into its parent)")
                    else:
                        raise self.err(f"{SSD}: {l2} {e.get('name')} (line {e.sourceline})",
                                       f"unsupported element {'ssd:' if ns2 == NS_SSD else ''}{l2}: only "
                                       "ssd:Component elements are supported")
            elif local == "Connections":
                for c in children(kid):
                    if split_tag(c) != (NS_SSD, "Connection"):
                        raise self.unsupported(f"{loc}: Connections", c)
                    connections.append(self.connection(c))
            elif local == "ParameterBindings":
                params += self.bindings(kid, loc)
            elif local in ("Connectors", "ElementGeometry", "SignalDictionaries", "SystemGeometry",
                           "GraphicalElements", "Annotations"):
                pass  # system connectors are refused where a connection uses one
            else:
                raise self.unsupported(loc, kid)
        return comps, connections, params

    def component(self, el) -> dict:
        name = el.get("name")
        loc = f"{SSD}: Component {name} (line {el.sourceline})"
        if name is None:
            raise self.err(f"{SSD}: Component (line {el.sourceline})", "missing name")
        typ = el.get("type", FMU_MIME)
        if typ != FMU_MIME:
            raise self.err(loc, f"type={typ!r}: only FMUs ({FMU_MIME}) are supported (no nested SSP/SSD)")
        if el.get("implementation", "any") == "ModelExchange":
            raise self.err(loc, "implementation=\"ModelExchange\": the master runs co-simulation FMUs")
        if el.get("source") is None:
            raise self.err(loc, "missing source")
        file, _ = self.member(el.get("source"), f"{loc}: source", "component file")
        c = {"name": name, "loc": loc, "file": file, "connectors": {}, "params": [], "hint": None,
             "hint_loc": None}
        for kid in children(el):
            ns, local = split_tag(kid)
            if ns != NS_SSD:
                raise self.unsupported(loc, kid)
            if local == "Connectors":
                for k in children(kid):
                    self.connector(k, c)
            elif local == "ParameterBindings":
                c["params"] += self.bindings(kid, loc)
            elif local == "Annotations":
                for a in self.annotations(kid, OSP_TYPE):
                    for h in children(a):
                        if split_tag(h) == (NS_OSP, "StepSizeHint"):
                            c["hint_loc"] = f"{loc}: osp:StepSizeHint (line {h.sourceline})"
                            c["hint"] = self.double(h, "value", c["hint_loc"])
                            if c["hint"] is None:
                                raise self.err(c["hint_loc"], "missing value (the step in seconds)")
            elif local == "ElementGeometry":
                pass
            else:
                raise self.unsupported(loc, kid)
        return c

    def connector(self, el, comp: dict) -> None:
        loc = f"{comp['loc']}: Connector {el.get('name')} (line {el.sourceline})"
        if split_tag(el) != (NS_SSD, "Connector"):
            raise self.unsupported(comp["loc"], el)
        if el.get("name") is None or el.get("kind") is None:
            raise self.err(loc, "expected the attributes name and kind")
        typ, unit = None, None
        for k in children(el):
            ns, local = split_tag(k)
            if ns == NS_SSC and local in _VALUE_TYPES:
                typ, unit = local, k.get("unit")
            elif ns == NS_SSC and local in ("Enumeration", "Binary"):
                raise self.unsupported(loc, k, "Real, Integer, Boolean and String connectors only")
            elif ns == NS_SSD and local in ("ConnectorGeometry", "Annotations"):
                pass
            else:
                raise self.unsupported(loc, k)
        comp["connectors"][el.get("name")] = {"kind": el.get("kind"), "type": typ, "unit": unit, "loc": loc}

    def connection(self, el) -> dict:
        c = {k: el.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")}
        a = f"{c['startElement']}.{c['startConnector']}" if c["startElement"] else str(c["startConnector"])
        b = f"{c['endElement']}.{c['endConnector']}" if c["endElement"] else str(c["endConnector"])
        loc = f"{SSD}: Connection {a} -> {b} (line {el.sourceline})"
        if c["startConnector"] is None or c["endConnector"] is None:
            raise self.err(loc, "expected the attributes startConnector and endConnector")
        c.update(loc=loc, factor=None, offset=None,
                 suppress_units=el.get("suppressUnitConversion", "false").strip() in ("true", "1"))
        for k in children(el):
            ns, local = split_tag(k)
            if (ns, local) == (NS_SSC, "LinearTransformation"):
                if k.get("unit") is not None:
                    raise self.unsupported(loc, k, "a unit on a linear transformation (unit conversion)")
                c["factor"] = self.double(k, "factor", loc, 1.0)
                c["offset"] = self.double(k, "offset", loc, 0.0)
            elif ns == NS_SSC:
                raise self.unsupported(loc, k, "the only transformation supported is ssc:LinearTransformation")
            elif ns == NS_SSD and local in ("ConnectionGeometry", "Annotations"):
                pass
            else:
                raise self.unsupported(loc, k)
        return c

    def model_description(self, c: dict):
        try:
            return read_fmu(self.root / c["file"])
        except ValueError as e:
            raise self.err(f"{c['loc']}: source", str(e).replace(str(self.root / c["file"]), c["file"])) from None

    def check_connectors(self, c: dict, md) -> None:
        vm = {v.name: v for v in md.modelVariables}
        for name, k in c["connectors"].items():
            if name not in vm:
                raise self.err(k["loc"], f"the FMU {c['file']} has no variable {name!r}")
            v = vm[name]
            if k["kind"] != v.causality:
                raise self.err(k["loc"], f"kind={k['kind']!r} but the FMU's variable has causality {v.causality!r}")
            if k["type"] is not None and k["type"] != v.type:
                raise self.err(k["loc"], f"declared ssc:{k['type']} but the FMU's variable is {v.type}")

    def remap(self, e: ConfigError) -> ConfigError:
        """A from_dict/check error keyed by config key -> the same, keyed by SSD element."""
        message = e.message
        key = e.key or ""
        best = key_prefix(key, self.where)
        if best is not None:
            rest = key[len(best):].lstrip(".")
            if best.startswith("connections[") and rest in ("from", "to"):
                rest = ""  # the message names the variable
            new = self.where[best] + (f": {rest}" if rest else "")
        elif key.split(".")[0].split("[")[0] in _ANNOTATED:
            new = f"{self.ann_loc}: {key}"
        else:
            new = key or None
        return ConfigError(message, self.file, new)
