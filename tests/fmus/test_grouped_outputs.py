"""Outputs read together (CoreSlave.group: the switch counters, issue 20): a get of many
returns what a get of each one returns, in any order and mixed with other outputs."""
from __future__ import annotations

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def test_grouped_counters_equal_single_reads(tmp_path, built):
    path = built["vsi_rl"]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, tmp_path / "x"),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    counters = [f"n_{k}_S{j}" for k in ("on", "com") for j in range(1, 7)]
    t = 0.0
    for k, gates in enumerate([(1, 0, 0), (1, 1, 0), (0, 1, 1), (0, 0, 1), (1, 0, 1)] * 3):
        fmu.setInteger([vr["Sa"], vr["Sb"], vr["Sc"]], list(gates))
        fmu.doStep(t, 25e-6)
        t += 25e-6
    together = fmu.getInteger([vr[c] for c in counters])
    alone = [fmu.getInteger([vr[c]])[0] for c in counters]
    assert together == alone and sum(alone) > 0
    shuffled = counters[::-1][:5] + ["n_on_S1"]
    assert fmu.getInteger([vr[c] for c in shuffled]) == [alone[counters.index(c)] for c in shuffled]
    fmu.terminate()
    fmu.freeInstance()
