"""SSP 1.0 archives (cosim.interop.ssp): ours read back into the same run, bit for bit; fmpy and
libcosim read and run them with the semantics they have; a foreign archive (no annotation
of ours) runs; a broken one is a ConfigError naming the archive, the file and the element."""
from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim import experiment
from cosim.engine.roles import resolve
from cosim.interop import ssp
from cosim.engine.errors import ConfigError

FMPY_SCHEMA = Path(importlib.util.find_spec("fmpy").origin).parent / "ssp" / "schema"


def rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    return r[0], r[1:]


def same_config(a, b) -> None:
    """Everything the master runs from is equal (start values by value: 520 == 520.0), the
    roles too (``a``, a TOML config, has its controllers' default delay from its model
    descriptions; ``b``, read from an archive, the delay our annotation states)."""
    ra, rb = resolve(a, experiment.prepare(a)), resolve(b, experiment.prepare(b))
    assert [(f.name, f.step, f.start, ra[f.name]) for f in a.fmus] == [(f.name, f.step, f.start, rb[f.name]) for f in b.fmus]
    assert [(c.src, c.dst, c.factor, c.offset, c.threshold) for c in a.connections] == \
        [(c.src, c.dst, c.factor, c.offset, c.threshold) for c in b.connections]
    assert [(e.at, e.target, e.value) for e in a.events] == [(e.at, e.target, e.value) for e in b.events]
    for k in ("stop", "tick", "record_step", "record", "record_edges", "align_events", "metrics"):
        assert getattr(a, k) == getattr(b, k), k
    assert a.raw.get("plots") == b.raw.get("plots")


# -- round trip: TOML and its .ssp give the same results.csv -------------------------------
ROUND_TRIPS = [
    # vsi-rl-fcs: delay 0, metrics over the last 5 periods of 50 Hz (0.1 s) -> 0.12 s run
    ("vsi-rl-fcs", ["stop_time=0.12"], []),
    # npc-startup: factor = -1 connection, Integer and String parameters, three rates; a
    # few ms (its figures are then n/a); ctrl.t_step is the host's wall time per step
    ("npc-startup", ["stop_time=0.003"], ["ctrl.t_step"]),
    # pmsm-torque-step: an event (ctrl.Te_ref at 0.02 s), delay 1
    ("pmsm-torque-step", ["stop_time=0.0205"], []),
    # vsi-rl-ff: steps landed on PWM edges, and a result row at every edge
    ("vsi-rl-ff", ["stop_time=0.01", "edges=true"], []),
]


@pytest.mark.parametrize("name,sets,wall_clock", ROUND_TRIPS, ids=[r[0] for r in ROUND_TRIPS])
def test_round_trip_same_results(tmp_path, built, name, sets, wall_clock):
    archive = experiment.export_ssp(experiment.load(name, sets), tmp_path / "system.ssp")
    toml_cfg, ssp_cfg = experiment.load(name, sets), experiment.load(str(archive))
    same_config(toml_cfg, ssp_cfg)
    a = experiment.run(toml_cfg, tmp_path / "toml", plots=False)
    b = experiment.run(ssp_cfg, tmp_path / "ssp", plots=False)
    if wall_clock:
        ca, ra = rows(tmp_path / "toml" / "results.csv")
        cb, rb = rows(tmp_path / "ssp" / "results.csv")
        assert ca == cb and len(ra) == len(rb)
        keep = [j for j, c in enumerate(ca) if c not in wall_clock]
        assert [[r[j] for j in keep] for r in ra] == [[r[j] for j in keep] for r in rb]
    else:
        assert (tmp_path / "toml" / "results.csv").read_bytes() == (tmp_path / "ssp" / "results.csv").read_bytes()
    drop = {"wall_s"} | {k for k in a["metrics"] if k.startswith("t_step")}
    assert {k: v for k, v in a["metrics"].items() if k not in drop} == \
        {k: v for k, v in b["metrics"].items() if k not in drop}
    assert a["controllers"] == b["controllers"]
    assert {n: f["parameters"] for n, f in a["fmus"].items()} == {n: f["parameters"] for n, f in b["fmus"].items()}
    if name == "vsi-rl-fcs":
        assert a["metrics"]["thd_h50_pct"] is not None  # the figures were computed, and agree


def test_archive_layout_and_schema(tmp_path, built):
    from lxml import etree

    cfg = experiment.load("npc-startup", ["stop_time=0.003"])
    archive = experiment.export_ssp(cfg, tmp_path / "a.ssp")
    with zipfile.ZipFile(archive) as z:
        assert z.namelist() == ["SystemStructure.ssd", "resources/npc_b2b.fmu", "resources/speed_pi.fmu",
                                "resources/npc_mpc.fmu"]
        text = z.read("SystemStructure.ssd")
    schema = etree.XMLSchema(file=str(FMPY_SCHEMA / "SystemStructureDescription.xsd"))
    root = etree.fromstring(text)
    assert schema.validate(root), schema.error_log
    # libcosim matches the prefixes literally
    for p in ("<ssd:System ", "<ssd:Component ", "<ssc:LinearTransformation factor=\"-1.0\" offset=\"0.0\"/>",
              "<osp:StepSizeHint value=\"5e-05\"/>", "<osp:FixedStepAlgorithm baseStepSize=\"5e-05\"/>",
              "<ssv:String value=\"sequential\"/>", "<ssc:Annotation type=\"org.fcsmpc-cosim\">"):
        assert p.encode() in text, p
    # the same config gives the same archive, byte for byte
    assert experiment.export_ssp(cfg, tmp_path / "b.ssp").read_bytes() == archive.read_bytes()


def test_set_on_an_archive(tmp_path, built):
    archive = experiment.export_ssp(experiment.load("vsi-rl-fcs", ["stop_time=0.01"]), tmp_path / "s.ssp")
    cfg = experiment.load(str(archive), ["stop_time=0.02", "ctrl.I_ref=5.0"])
    assert cfg.stop == 20_000_000 and cfg.fmu("ctrl").start["I_ref"] == 5.0
    with pytest.raises(ConfigError, match=r"s\.ssp: --set: Ts is a variable of the exported scenario"):
        experiment.load(str(archive), ["Ts=300e-6"])
    with pytest.raises(ConfigError, match=r"s\.ssp: --set ctrl\.two_step=1: ctrl\.two_step is a Boolean: expected true or false, got 1"):
        experiment.load(str(archive), ["ctrl.two_step=1"])
    # an archive read back exports to the same system
    again = experiment.export_ssp(experiment.load(str(archive)), tmp_path / "again.ssp")
    same_config(experiment.load("vsi-rl-fcs", ["stop_time=0.01"]), experiment.load(str(again)))
    from lxml import etree

    ours = etree.fromstring(zipfile.ZipFile(again).read("SystemStructure.ssd")).find(f".//{{{ssp.NS_OURS}}}Config")
    assert json.loads(ours.text)["variables"]["Ts"] == 1e-4  # the exported scenario's, for the record


# -- fmpy ---------------------------------------------------------------------------------
def test_fmpy_reads_and_runs_an_exported_system(tmp_path, built):
    """fmpy's simulate_ssp: one global step, Jacobi, and it ignores the SSD's parameter
    bindings (they go in as parameter_set=, Booleans as bools: it sets a Boolean as
    ``value != 0.0``, so the string "false" would be true). With every FMU at Ts and our
    delay 1 the semantics agree; fmpy's row j is labelled with its step's start time t_j
    but holds the values after the step, our row j + 1."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    sets = ["stop_time=0.02", "plant_step=100e-6"]  # the plant at the controller's Ts (delay 1 in the scenario)
    cfg = experiment.load("vsi-rl-fcs-delay", sets)
    archive = experiment.export_ssp(cfg, tmp_path / "s.ssp")
    ssd = read_ssd(str(archive))  # validates against the SSP 1.0 schema
    assert [(c.name, c.source) for c in ssd.system.elements] == [("plant", "resources/vsi_rl.fmu"),
                                                                 ("ctrl", "resources/fcs_mpc.fmu")]
    assert len(ssd.system.connections) == 6
    params = ParameterSet(name="start")
    for c in ssd.system.elements:
        for q in c.parameterBindings[0].parameterValues[0].parameters:
            value = q.value == "true" if q.type == "Boolean" else q.value
            params.parameters.append(Parameter(name=f"{c.name}.{q.name}", type=q.type, value=value))
    assert ("ctrl.two_step", True) in [(p.name, p.value) for p in params.parameters]
    theirs = simulate_ssp(str(archive), stop_time=0.02, step_size=100e-6, parameter_set=params)

    experiment.run(experiment.load("vsi-rl-fcs-delay", sets), tmp_path / "ours", plots=False)
    cols, ours = rows(tmp_path / "ours" / "results.csv")
    col = {c: j for j, c in enumerate(cols)}
    assert len(ours) == 201 and len(theirs) == 201  # fmpy accumulates time: a row labelled ~0.02 s too
    for j in range(200):
        assert theirs["time"][j] == pytest.approx(float(ours[j][0]), abs=1e-12)
        mine = ours[j + 1]
        assert [int(theirs[j][f"ctrl.S{x}"]) for x in "abc"] == [int(mine[col[f"ctrl.S{x}"]]) for x in "abc"], j
        for x in "abc":
            # round-off: fmpy passes h = 1e-4 and an accumulated t, we pass step * tick (seen: 5e-11 A)
            assert theirs[j][f"plant.i{x}"] == pytest.approx(float(mine[col[f"plant.i{x}"]]), rel=0, abs=1e-9)


# -- libcosim -----------------------------------------------------------------------------
LIBCOSIM = """
import json, sys
from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.WARNING)
path, stop_ns = sys.argv[1], int(sys.argv[2])
try:
    ex = CosimExecution.from_ssp_file(path)   # base step and hints from the SSD
except AssertionError:
    sys.exit("load: " + get_last_error_message())
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
p, c = ex.slave_index_from_instance_name("plant"), ex.slave_index_from_instance_name("ctrl")
pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
out = []
while ex.status().current_time < stop_ns:
    if not ex.step(1):
        sys.exit("step: " + get_last_error_message())
    out.append([ex.status().current_time, obs.last_real_values(p, [pv[f"i{x}"] for x in "abc"]),
                obs.last_integer_values(c, [cv[f"S{x}"] for x in "abc"]),
                obs.last_boolean_values(c, [cv["two_step"]])[0]])
print("ROWS " + json.dumps(out))
"""


@pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None,
                    reason="libcosimpy (the test extra) is not installed")
def test_libcosim_runs_an_exported_system(tmp_path, built):
    """libcosim's fixedStep (Jacobi with decimation: base 25 us, ctrl at 4 base steps) is our
    delay 1: the gates equal ours at every base step, the currents to round-off (libcosim
    hands the FMU double(t + h) - double(t), a few ulps off our h; seen 5e-11 A). Run in a
    subprocess: an FMU error during libcosim's initialisation aborts the process."""
    sets = ["stop_time=0.02"]
    cfg = experiment.load("vsi-rl-fcs-delay", sets)
    archive = experiment.export_ssp(cfg, tmp_path / "s.ssp")
    stop_ns = round(cfg.t(cfg.stop) * 1e9)
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM, str(archive), str(stop_ns)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    lc = json.loads(next(line for line in proc.stdout.splitlines() if line.startswith("ROWS "))[5:])

    experiment.run(experiment.load("vsi-rl-fcs-delay", sets), tmp_path / "ours", plots=False)
    cols, ours = rows(tmp_path / "ours" / "results.csv")
    col = {c: j for j, c in enumerate(cols)}
    by_ns = {round(float(r[0]) * 1e9): r for r in ours}
    assert len(lc) == 800 and all(t in by_ns for t, *_ in lc)
    assert all(two_step for *_, two_step in lc)  # the parameter binding reached the FMU
    for t, currents, gates, _ in lc:
        mine = by_ns[t]
        assert gates == [int(mine[col[f"ctrl.S{x}"]]) for x in "abc"], t
        assert currents == pytest.approx([float(mine[col[f"plant.i{x}"]]) for x in "abc"], rel=0, abs=1e-9), t


# -- a foreign archive ----------------------------------------------------------------------
# default namespace for the SSD, other prefixes than ssc:/ssv:, no annotation of ours, the
# plant's parameters in an .ssv file, the plant at the base step (no hint)
FOREIGN = """<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:o="http://opensimulationplatform.com/SSP/OSPAnnotations" name="loop" version="1.0">
  <System name="loop">
    <Elements>
      <Component name="plant" source="resources/vsi_rl.fmu">
        <Connectors>
          <Connector name="Sa" kind="input"><c:Integer/></Connector>
          <Connector name="Sb" kind="input"><c:Integer/></Connector>
          <Connector name="Sc" kind="input"/>
          <Connector name="ia" kind="output"><c:Real/></Connector>
          <Connector name="ib" kind="output"><c:Real/></Connector>
          <Connector name="ic" kind="output"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding source="resources/plant.ssv"/>
        </ParameterBindings>
      </Component>
      <Component name="ctrl" type="application/x-fmu-sharedlibrary" source="resources/fcs_mpc.fmu">
        <Connectors>
          <Connector name="ia" kind="input"><c:Real/></Connector>
          <Connector name="ib" kind="input"><c:Real/></Connector>
          <Connector name="ic" kind="input"><c:Real/></Connector>
          <Connector name="Sa" kind="output"><c:Integer/></Connector>
          <Connector name="Sb" kind="output"><c:Integer/></Connector>
          <Connector name="Sc" kind="output"><c:Integer/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding>
            <ParameterValues>
              <v:ParameterSet version="1.0" name="ctrl">
                <v:Parameters>
                  <v:Parameter name="Ts"><v:Real value="100e-6"/></v:Parameter>
                  <v:Parameter name="two_step"><v:Boolean value="true"/></v:Parameter>
                  <v:Parameter name="I_ref"><v:Real value="8"/></v:Parameter>
                </v:Parameters>
              </v:ParameterSet>
            </ParameterValues>
          </ParameterBinding>
        </ParameterBindings>
        <Annotations>
          <c:Annotation type="com.opensimulationplatform"><o:StepSizeHint value="100e-6"/></c:Annotation>
        </Annotations>
      </Component>
    </Elements>
    <Connections>
      <Connection startElement="ctrl" startConnector="Sa" endElement="plant" endConnector="Sa"/>
      <Connection startElement="ctrl" startConnector="Sb" endElement="plant" endConnector="Sb"/>
      <Connection startElement="ctrl" startConnector="Sc" endElement="plant" endConnector="Sc"/>
      <Connection startElement="plant" startConnector="ia" endElement="ctrl" endConnector="ia">
        <c:LinearTransformation factor="1.0" offset="0.0"/>
      </Connection>
      <Connection startElement="plant" startConnector="ib" endElement="ctrl" endConnector="ib"/>
      <Connection startElement="plant" startConnector="ic" endElement="ctrl" endConnector="ic"/>
    </Connections>
    <Annotations>
      <c:Annotation type="com.example.tool"><Whatever xmlns="urn:example"/></c:Annotation>
    </Annotations>
  </System>
  <DefaultExperiment startTime="0" stopTime="0.01">
    <Annotations>
      <c:Annotation type="com.opensimulationplatform">
        <o:Algorithm><o:FixedStepAlgorithm baseStepSize="25e-6"/></o:Algorithm>
      </c:Annotation>
    </Annotations>
  </DefaultExperiment>
</SystemStructureDescription>
"""
PLANT_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="plant">
  <ssv:Parameters>
    <ssv:Parameter name="R"><ssv:Real value="8.0"/></ssv:Parameter>
    <ssv:Parameter name="L"><ssv:Real value="12e-3"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
# the same system as a config of ours: delays and recording left to the master's defaults
EQUIVALENT = """
stop_time = 0.01
[[fmus]]
name = "plant"
fmu = "{plant}"
step = 25e-6
[fmus.start]
R = 8.0
L = 12e-3
[[fmus]]
name = "ctrl"
fmu = "{ctrl}"
step = 100e-6
[fmus.start]
Ts = 100e-6
two_step = true
I_ref = 8.0
""" + "".join(f'[[connections]]\nfrom = "ctrl.S{x}"\nto = "plant.S{x}"\n' for x in "abc") \
    + "".join(f'[[connections]]\nfrom = "plant.i{x}"\nto = "ctrl.i{x}"\n' for x in "abc")


def write_archive(path: Path, built, ssd: str | None = FOREIGN, ssv: str = PLANT_SSV) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        if ssd is not None:
            z.writestr("SystemStructure.ssd", ssd)
        z.writestr("resources/plant.ssv", ssv)
        z.write(built["vsi_rl"], "resources/vsi_rl.fmu")
        z.write(built["fcs_mpc"], "resources/fcs_mpc.fmu")
    return path


def test_foreign_archive_runs_as_the_equivalent_config(tmp_path, built):
    archive = write_archive(tmp_path / "foreign.ssp", built)
    toml = tmp_path / "same.toml"
    toml.write_text(EQUIVALENT.format(plant=built["vsi_rl"], ctrl=built["fcs_mpc"]))
    a, b = experiment.load(str(toml)), experiment.load(str(archive))
    same_config(a, b)
    info = experiment.run(b, tmp_path / "ssp", plots=False)
    experiment.run(a, tmp_path / "toml", plots=False)
    assert (tmp_path / "toml" / "results.csv").read_bytes() == (tmp_path / "ssp" / "results.csv").read_bytes()
    cols, data = rows(tmp_path / "ssp" / "results.csv")
    assert "plant.van" in cols and "ctrl.cost" in cols  # every output, at the finest step
    assert len(data) == 401 and float(data[1][0]) == 25e-6
    assert info["controllers"]["ctrl"] == {"delay_samples": 1, "two_step": True}
    assert info["fmus"]["plant"]["parameters"]["L"] == 12e-3
    assert info["config"]["ssp"]["annotation"] is False
    # the folder of extracted FMUs lives as long as the Config
    folder = Path(b.ssp_dir.name)
    assert (folder / "resources" / "vsi_rl.fmu").is_file()
    del b, info
    import gc

    gc.collect()
    assert not folder.exists()


# -- broken archives ----------------------------------------------------------------------
def line(s: str) -> int:
    """The line of FOREIGN where ``s`` is."""
    return FOREIGN[:FOREIGN.index(s)].count("\n") + 1


LINE = {k: line(s) for k, s in [
    ("plant", '<Component name="plant"'), ("ctrl", '<Component name="ctrl"'), ("Sa", '<Connector name="Sa"'),
    ("elements", "<Elements>"), ("ia", 'startConnector="ia"'), ("lt", "<c:LinearTransformation"),
    ("binding", "<ParameterBinding>"), ("two_step", '"two_step"'), ("I_ref", '"I_ref"'),
    ("hint", "<o:StepSizeHint"), ("experiment", "<DefaultExperiment")]}
PLANT, CTRL = f"Component plant (line {LINE['plant']})", f"Component ctrl (line {LINE['ctrl']})"


def swap(old: str, new: str):
    def f(text):
        assert old in text, old
        return text.replace(old, new, 1)
    return f


BAD = [
    # (id, change of FOREIGN, words of the element named, words of the message)
    ("missing-fmu", swap('source="resources/vsi_rl.fmu"', 'source="resources/nope.fmu"'),
     f"SystemStructure.ssd: {PLANT}: source", "'resources/nope.fmu': no such file in the archive"),
    ("unknown-connector", swap('endElement="plant" endConnector="Sa"', 'endElement="plant" endConnector="Sx"'),
     "SystemStructure.ssd: Connection ctrl.Sa -> plant.Sx (line", "unknown connector 'Sx' of component 'plant'"),
    ("connector-not-in-fmu", swap('<Connector name="Sa" kind="input">', '<Connector name="Sx" kind="input">'),
     f"SystemStructure.ssd: {PLANT}: Connector Sx (line {LINE['Sa']})",
     "FMU resources/vsi_rl.fmu has no variable 'Sx'"),
    ("connector-kind", swap('<Connector name="ia" kind="output">', '<Connector name="ia" kind="input">'),
     f"{PLANT}: Connector ia", "kind='input' but the FMU's variable has causality 'output'"),
    ("connector-type", swap('<Connector name="Sb" kind="input"><c:Integer/>',
                            '<Connector name="Sb" kind="input"><c:Real/>'),
     "Connector Sb", "declared ssc:Real but the FMU's variable is Integer"),
    ("nested-system", swap("<Elements>", '<Elements><System name="sub"/>'),
     f"SystemStructure.ssd: System sub (line {LINE['elements']})", "a nested ssd:System is not supported"),
    ("signal-dictionary", swap("<Elements>", '<Elements><SignalDictionaryReference name="d" dictionary="x"/>'),
     "SignalDictionaryReference d (line", "unsupported element ssd:SignalDictionaryReference"),
    ("map-transformation", swap('<c:LinearTransformation factor="1.0" offset="0.0"/>',
                                '<c:BooleanMappingTransformation><c:MapEntry source="true" target="false"/>'
                                '</c:BooleanMappingTransformation>'),
     f"SystemStructure.ssd: Connection plant.ia -> ctrl.ia (line {LINE['ia']})",
     f"unsupported element ssc:BooleanMappingTransformation (line {LINE['lt']})"),
    ("system-connector", swap('startElement="plant" startConnector="ib" ', 'startConnector="ib" '),
     "Connection ib -> ctrl.ib", "the system's own connector 'ib'"),
    ("parameter-unknown", lambda s: s, "resources/plant.ssv: Parameter Lx (line 5)",
     "the FMU resources/vsi_rl.fmu has no variable 'Lx'"),
    ("parameter-type", swap('<v:Boolean value="true"/>', '<v:Real value="1"/>'),
     f"{CTRL}: ParameterBinding (line {LINE['binding']}): Parameter two_step (line {LINE['two_step']})",
     "ctrl.two_step is a Boolean: expected true or false, got 1.0"),
    ("parameter-value", swap('<v:Real value="8"/>', '<v:Real value="eight"/>'),
     f"Parameter I_ref (line {LINE['I_ref']})", "ssv:Real value='eight': not a valid Real"),
    ("step-vs-Ts", swap('<o:StepSizeHint value="100e-6"/>', '<o:StepSizeHint value="50e-6"/>'),
     f"{CTRL}: osp:StepSizeHint (line {LINE['hint']})", "Ts = 0.0001 s but its step is 5e-05 s"),
    ("step-not-ticks", swap('baseStepSize="25e-6"', 'baseStepSize="25.0000001e-6"'),
     "osp:FixedStepAlgorithm (line", "not a whole number of ticks"),
    ("no-step", swap('<o:Algorithm><o:FixedStepAlgorithm baseStepSize="25e-6"/></o:Algorithm>', ""),
     f"SystemStructure.ssd: {PLANT}", "no communication step"),
    ("other-algorithm", swap("o:FixedStepAlgorithm baseStepSize", "o:EccoAlgorithm baseStepSize"),
     "osp:Algorithm", "only osp:FixedStepAlgorithm is supported"),
    ("no-stop-time", swap(' stopTime="0.01"', ""),
     f"SystemStructure.ssd: DefaultExperiment (line {LINE['experiment']})",
     "no stopTime (give one, or --set stop_time=SECONDS)"),
    ("start-time", swap('startTime="0"', 'startTime="0.5"'), "DefaultExperiment", "the master starts at 0 s"),
    ("model-exchange", swap('<Component name="ctrl" ', '<Component name="ctrl" implementation="ModelExchange" '),
     "Component ctrl", "co-simulation FMUs"),
    ("nested-ssp", swap('<Component name="ctrl" type="application/x-fmu-sharedlibrary"',
                        '<Component name="ctrl" type="application/x-ssp-package"'),
     "Component ctrl", "only FMUs"),
    ("uri-outside", swap('source="resources/vsi_rl.fmu"', 'source="../vsi_rl.fmu"'),
     f"{PLANT}: source", "not a file inside the archive"),
    ("xml-syntax", lambda s: s[: len(s) // 2], "SystemStructure.ssd", "not well-formed XML"),
    ("not-ssp", swap("<SystemStructureDescription ", '<SystemStructureDescriptio '), "SystemStructure.ssd",
     "expected an ssd:SystemStructureDescription"),
]


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_archive(tmp_path, built, case):
    name, change, element, words = case
    ssv = PLANT_SSV.replace('"L"', '"Lx"') if name == "parameter-unknown" else PLANT_SSV
    ssd = change(FOREIGN)
    if name == "not-ssp":
        ssd = ssd.replace("</SystemStructureDescription>", "</SystemStructureDescriptio>")
    archive = write_archive(tmp_path / "system.ssp", built, ssd, ssv)
    with pytest.raises(ConfigError) as e:
        experiment.load(str(archive))
    text = str(e.value)
    assert text.startswith(f"{archive}: "), text
    assert element in text, text
    assert words in text, text


def test_not_an_archive(tmp_path, built, capsys):
    from cosim.cli import main

    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    with pytest.raises(ConfigError, match=r"bad\.ssp: not an SSP archive"):
        experiment.load(str(bad))
    empty = write_archive(tmp_path / "empty.ssp", built, ssd=None)
    with pytest.raises(ConfigError, match=r"empty\.ssp: no SystemStructure\.ssd in the archive"):
        experiment.load(str(empty))
    assert main(["run", str(empty)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim run: error: ") and "no SystemStructure.ssd" in err and "\n" not in err


def test_cli_export_then_run(tmp_path, built, capsys):
    from cosim.cli import main

    out = tmp_path / "system.ssp"
    assert main(["export-ssp", "vsi-rl-fcs-delay", "--set", "stop_time=0.005", "-o", str(out)]) == 0
    assert f"{out}: 2 components, 6 connections, stop time 0.005 s" in capsys.readouterr().out
    assert main(["run", str(out), "--out", str(tmp_path / "run")]) == 0
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "ok" and info["controllers"]["ctrl"]["delay_samples"] == 1
    assert info["config"]["ssp"]["scenario"] == "vsi-rl-fcs-delay"
