"""Our FMUs: zero validation problems, FMU output equals core output to round-off, many
FMUs and many instances in one process, and the builder's vendoring and staleness."""
from __future__ import annotations

import json
import math
import random
import zipfile
import xml.etree.ElementTree as ET

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controllers.fcs_mpc import FcsMpc
from cosim.engine.fmi import free_instance
from fmus import builder
from plants.vsi_rl import VsiRl
from tests_helpers_fmu import open_fmu


def test_every_fmu_has_no_validation_problems(built):
    for name, path in built.items():
        assert validate_fmu(str(path)) == [], name


def test_model_description_fixes(built):
    for name, path in built.items():
        root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
        assert root.find("CoSimulation").get("needsExecutionTool") == "false"
        assert root.get("version").endswith(builder.core_hash()[:12])
        assert "libpython" in root.get("description")
        units = {u.get("name") for u in root.find("UnitDefinitions")}
        svs = list(root.find("ModelVariables"))
        for sv in svs:
            typ = sv[0]
            assert sv.get("description"), sv.get("name")
            if typ.tag == "Integer" and sv.get("causality") != "parameter":
                assert sv.get("variability") == "discrete", sv.get("name")
            if sv.get("causality") == "output":
                assert sv.get("initial") == "exact" and typ.get("start") is not None
            if typ.get("unit"):
                assert typ.get("unit") in units
        for u in root.find("ModelStructure/Outputs"):
            assert u.get("dependencies") is not None  # state-only outputs: empty list


@pytest.mark.parametrize("t_dead", [0.0, 3e-6])
def test_plant_fmu_equals_core(built, t_dead):
    fmu, vr = open_fmu(built["vsi_rl"], start={"R": 7.5, "L": 12e-3, "Vdc": 600.0, "t_dead": t_dead})
    core = VsiRl(Vdc=600.0, R=7.5, L=12e-3, t_dead=t_dead)
    rng = random.Random(2)
    t = 0.0
    reals = [vr[n] for n in ("ia", "ib", "ic", "van", "vbn", "vcn")]
    ints = [vr[f"n_on_S{j}"] for j in range(1, 7)] + [vr[f"n_com_S{j}"] for j in range(1, 7)]
    for _ in range(300):
        gates = [rng.randint(0, 1) for _ in range(3)]
        h = rng.choice([1e-6, 25e-6, 1e-4, 3.3e-4])
        fmu.setInteger([vr["Sa"], vr["Sb"], vr["Sc"]], gates)
        fmu.doStep(t, h)
        core.step(gates, h)
        t += h
        o = core.outputs()
        assert fmu.getReal(reals) == pytest.approx([o[k] for k in ("ia", "ib", "ic", "van", "vbn", "vcn")],
                                                   rel=1e-12, abs=1e-12)  # round-off: same code
        assert fmu.getInteger(ints) == list(core.n_on) + list(core.n_com)
    fmu.terminate()
    free_instance(fmu)


@pytest.mark.parametrize("two_step", [False, True])
def test_controller_fmu_equals_core(built, two_step):
    Ts = 100e-6
    fmu, vr = open_fmu(built["fcs_mpc"], start={"Ts": Ts, "I_ref": 12.0, "two_step": two_step})
    core = FcsMpc(Ts=Ts, I_ref=12.0, two_step=two_step)
    rng = random.Random(3)
    for k in range(500):
        i = [rng.uniform(-15, 15) for _ in range(2)]
        i.append(-i[0] - i[1])
        fmu.setReal([vr["ia"], vr["ib"], vr["ic"]], i)
        fmu.doStep(k * Ts, Ts)
        gates = core.step(i, k * Ts)
        assert fmu.getInteger([vr["Sa"], vr["Sb"], vr["Sc"]]) == list(gates)
        assert fmu.getReal([vr["ia_ref"], vr["ib_ref"], vr["ic_ref"], vr["cost"]]) == pytest.approx(
            list(core.i_ref) + [core.cost], rel=1e-12, abs=1e-12)
    fmu.terminate()
    free_instance(fmu)


def test_all_fmus_together_in_one_process(built, probes):
    """Ours and the probes at once, each stepped while the others are alive."""
    opened = []
    for name, path in list(built.items()) + list(probes.items()):
        for copy in range(2):
            fmu, vr = open_fmu(path, name=f"{name}_{copy}")
            opened.append((fmu, vr))
    for k in range(20):
        for fmu, _ in opened:
            fmu.doStep(k * 1e-4, 1e-4)
    for fmu, _ in opened:
        md = read_model_description(fmu.unzipDirectory)
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        values = fmu.getReal(outs)
        assert values and all(math.isfinite(v) for v in values)
    for fmu, _ in opened:
        fmu.terminate()
        free_instance(fmu)


def test_instantiate_and_free_200_times(built):
    path = built["vsi_rl"]
    md = read_model_description(path)
    unzip = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for n in range(200):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"p{n}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setInteger([vr["Sa"]], [1])
        fmu.doStep(0.0, 1e-3)
        ia = fmu.getReal([vr["ia"]])[0]
        fmu.terminate()
        free_instance(fmu)
        # closed form: van = 2/3 Vdc, ia(t) = van/R (1 - exp(-R t/L)), default parameters
        assert ia == pytest.approx(2 / 3 * 520 / 10 * (1 - math.exp(-10 * 1e-3 / 10e-3)), rel=1e-12)


def test_builder_staleness_and_atomic_output(tmp_path):
    path, rebuilt = builder.ensure_built("vsi_rl", tmp_path)
    assert rebuilt and not builder.is_stale("vsi_rl", path)
    assert builder.ensure_built("vsi_rl", tmp_path) == (path, False)
    info = json.loads(zipfile.ZipFile(path).read("resources/fcsmpc_build.json"))
    assert info["core_hash"] == builder.core_hash()
    # a file that is not one of our FMUs counts as stale and is replaced
    path.write_bytes(b"not a zip")
    assert builder.is_stale("vsi_rl", path)
    assert builder.ensure_built("vsi_rl", tmp_path)[1]
    assert not list(tmp_path.glob(".*part"))  # no temporary left behind


def test_vendored_core_has_its_own_package(built):
    with zipfile.ZipFile(built["vsi_rl"]) as z:
        names = z.namelist()
        pkg = builder.package_name("vsi_rl")
        assert f"resources/{pkg}/plants/vsi_rl.py" in names
        src = z.read(f"resources/{pkg}/controllers/fcs_mpc.py").decode()
    assert "from plants." not in src and f"from {pkg}.plants." in src


def test_rewrite_refuses_other_import_forms():
    with pytest.raises(builder.BuildError, match="absolute 'from' imports"):
        builder._rewrite("import plants.vsi_rl\n", "fcsmpc_x", "f.py")
    with pytest.raises(builder.BuildError):
        builder._rewrite("from .frames import clarke\n", "fcsmpc_x", "f.py")
    assert builder._rewrite("from plants.frames import x\n", "fcsmpc_x", "f.py") == \
        "from fcsmpc_x.plants.frames import x\n"


def test_bind_refuses_a_core_from_another_package(monkeypatch):
    from fmus import _slave

    monkeypatch.setattr(_slave, "PACKAGE", "fcsmpc_vsi_rl_0123456789")

    class Slave(_slave.CoreSlave):
        def step(self, t, h):
            pass

    with pytest.raises(ImportError, match="not this FMU's vendored copy"):
        Slave(instance_name="x").bind(VsiRl())


def test_cli_validate_inspect_build(built, probes, tmp_path, capsys):
    from cosim.cli import main

    assert main(["validate", *map(str, built.values())]) == 0
    assert "no problems" in capsys.readouterr().out
    # plain pythonfmu 0.7.0 defaults are what our builder fixes: the probe has problems
    assert main(["validate", str(probes["probe_plant"])]) == 1
    assert "problem" in capsys.readouterr().out
    assert main(["validate", str(tmp_path / "missing.fmu")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["inspect", str(built["vsi_rl"])]) == 0
    out = capsys.readouterr().out
    assert "causality" in out and "unit" in out
    assert any(l.split()[:5] == ["L", "parameter", "tunable", "Real", "H"] for l in out.splitlines())
    assert main(["build", "--out", str(tmp_path / "b"), "vsi_rl"]) == 0
    assert [p.name for p in (tmp_path / "b").iterdir()] == ["vsi_rl.fmu"]      # no lock file left there
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "building: vsi_rl ..."
    assert lines[1].startswith(f"built: vsi_rl     {tmp_path / 'b' / 'vsi_rl.fmu'} (") and lines[1].endswith(" s)")
    assert main(["build", "nonesuch"]) == 2


def test_fmus_instantiate_after_a_run_removed_its_extraction(built, tmp_path):
    """A master removes the folders it extracted FMUs to; pythonfmu keeps the modules it
    imported from there. Every FMU must still instantiate afterwards in the same process
    (a sweep worker runs hundreds of points): each FMU build has a package of its own."""
    from cosim import experiment

    experiment.run(experiment.load("vsi-rl-fcs", ["stop_time=0.02"]), tmp_path / "r", plots=False)
    for name, path in built.items():
        fmu, _ = open_fmu(path, name=f"again_{name}")
        fmu.doStep(0.0, 1e-4)
        fmu.terminate()
        free_instance(fmu)
