"""The names an SSP 1.0 archive uses: files, namespaces, annotation types, MIME types."""
from __future__ import annotations

SSD = "SystemStructure.ssd"
NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
NS_OURS = "urn:fcsmpc-cosim:ssp:1"
NSMAP = {"ssd": NS_SSD, "ssc": NS_SSC, "ssv": NS_SSV, "osp": NS_OSP, "fcs": NS_OURS}
OSP_TYPE = "com.opensimulationplatform"
OUR_TYPE = "org.fcsmpc-cosim"
ANNOTATION_VERSION = 1
FMU_MIME = "application/x-fmu-sharedlibrary"
PARAMETER_SET_MIME = "application/x-ssp-parameter-set"
# every component's parameter set has this name: a host that applies a set by name (Ecos:
# ``--parameterSet``) gets every start value with one name; libcosim takes each component's own
PARAMETER_SET_NAME = "default"
_VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
_OUR_KEYS = {"version", "generator", "scenario", "config", "description", "tick", "align_events",
             "variables", "fmus", "connections", "events", "record", "metrics", "plots", "timeout",
             "allow_nonfinite"}
# config keys that come from our annotation (an error under one names the annotation)
_ANNOTATED = {"tick", "align_events", "description", "events", "record", "metrics", "plots", "timeout",
              "allow_nonfinite"}
_ROLE_KEYS = ("role", "event_output", "compensation")  # [[fmus]] keys carried as they are
_FIXED_DATE = (1980, 1, 1, 0, 0, 0)  # the same config gives the same archive, byte for byte
