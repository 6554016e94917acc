"""Helpers shared by the FMU tests (tests/fmus is on sys.path through its conftest)."""
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def open_fmu(path, name="inst", start=None):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    for k, v in (start or {}).items():
        if isinstance(v, bool):
            fmu.setBoolean([vr[k]], [v])
        elif isinstance(v, int) and types[k] == "Integer":
            fmu.setInteger([vr[k]], [v])
        else:
            fmu.setReal([vr[k]], [v])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr
