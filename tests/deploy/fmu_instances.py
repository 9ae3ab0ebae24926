"""An FMU of either FMI version instantiated and initialized with FMPy's low-level API (for the FMU tests; needs FMPy)."""

from __future__ import annotations

from contextlib import contextmanager

import fmpy
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


@contextmanager
def instantiated(path, folder):
    """The FMU at ``path`` unzipped into ``folder``, instantiated and initialized at t = 0: ``(instance, value references by name)``."""
    description = read_model_description(str(path))
    unzipped = fmpy.extract(str(path), unzipdir=str(folder))
    slave = FMU3Slave if description.fmiVersion.startswith("3") else FMU2Slave
    instance = slave(guid=description.guid, unzipDirectory=unzipped, modelIdentifier=description.coSimulation.modelIdentifier, instanceName="test")
    instance.instantiate()
    if slave is FMU2Slave:
        instance.setupExperiment(startTime=0.0)
        instance.enterInitializationMode()
    else:
        instance.enterInitializationMode(startTime=0.0)
    instance.exitInitializationMode()
    try:
        yield instance, {v.name: v.valueReference for v in description.modelVariables}
    finally:
        instance.terminate()
        instance.freeInstance()
