"""An estimator's generated C code as an FMI 3.0 co-simulation FMU for x86_64-linux.

:func:`build_fmu3` compiles the C of :func:`vestim.deploy.c_export.generate_c` with the
wrapper ``fmi3_wrapper.c`` (beside this module) into
``binaries/x86_64-linux/vestim_<name>.so`` and zips it with its ``modelDescription.xml``
(FMI 3.0), the sources with their ``buildDescription.xml`` and the README.

The variables and their value references are those of the FMI 2.0 export
(:func:`vestim.deploy.fmu.value_references`; unique over all types, as FMI 3.0 wants): the
inputs, the outputs ``vx_hat``, ``vy_hat``, ``yaw_rate_hat``, ``beta_hat`` and the tunable
parameters are ``Float64``, the output ``status`` is ``Int32``; the independent variable
``time`` (``Float64``, FMI 3.0 wants one) has the value reference after the status.  The C table the wrapper
reads is :func:`vestim.deploy.fmu.fmu_table`'s, its GUID the instantiation token here.

Timing: ``fmi3DoStep(t, h)`` runs one estimator step on the inputs set for ``t`` (``dt``
the time since the previous accepted step's ``t``); its estimate is the output from
``t + h`` on, so the outputs lag the inputs by one communication step.  The FMI 2.0 and
FMI 3.0 FMUs of one estimator compile the same C with the same flags: their outputs are
equal to the bit.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

from vestim.constants import VERSION
from vestim.deploy.fmu import STRUCTURED_NAME, UNITS, FmiVersion, Variable, fmi_headers, package_fmu
from vestim.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from vestim.deploy.c_export import CSource

#: The wrapper template: the fmi3 functions, the same for every estimator.
WRAPPER = Path(__file__).with_name("fmi3_wrapper.c")
#: What the wrapper includes: its FMI-version-independent part.
CORE = Path(__file__).with_name("fmu_core.h")
#: The FMI 3.0 platform tuple this module builds for (the folder under ``binaries/``).
PLATFORM = "x86_64-linux"
TIMING = (
    "fmi3DoStep(t, h) runs one estimator step on the inputs set for time t, with dt the time since the previous accepted step's t;"
    " its estimate is output from t + h on (a delay of one communication step; no output depends on an input directly)."
    " The outputs are 0 before the first step."
)
#: The independent variable, a Float64 after the status (value reference ``VESTIM_FMU_STATUS_VR + 1`` in the wrapper).
TIME = "time"


def fmi3_headers() -> Path:
    """The folder with the FMI 3.0 C headers: FMPy's ``c-code``.

    Returns
    -------
    Path
        The folder holding ``fmi3Functions.h`` and the headers it includes.

    Raises
    ------
    InputError
        If FMPy is not installed or has no FMI 3.0 headers.
    """
    folder = fmi_headers()  # the one-line error when FMPy is missing
    for name in ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
        if not (folder / name).is_file():
            raise InputError(f"vestim export fmu: FMPy has no FMI 3.0 headers in {folder}: reinstall FMPy")
    return folder


def model_description3(source: CSource, variables: tuple[Variable, ...], token: str, sample_period: float) -> str:
    """The text of ``modelDescription.xml`` (FMI 3.0, co-simulation).

    Parameters
    ----------
    source : CSource
        The generated C of one estimator.
    variables : tuple of Variable
        From :func:`vestim.deploy.fmu.value_references`.
    token : str
        The FMU's instantiation token.
    sample_period : float
        The default experiment's step size [s].

    Returns
    -------
    str
        The XML document.
    """
    identifier = f"vestim_{source.name}"
    naming = "structured" if all(STRUCTURED_NAME.fullmatch(v.name) for v in variables) else "flat"
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=identifier, instantiationToken=token,
                      generationTool=f"vestim {VERSION}", variableNamingConvention=naming)  # fmt: skip
    summary = f"vestim {source.name.upper()} vehicle state estimator (vx, vy, yaw rate, sideslip) from ESP sensors."
    root.set("description", f"{summary} {TIMING} Its {source.behaviour}.")
    ET.SubElement(root, "CoSimulation", modelIdentifier=identifier, canHandleVariableCommunicationStepSize="true",
                  canGetAndSetFMUState="false", canSerializeFMUState="false", providesDirectionalDerivatives="false",
                  providesAdjointDerivatives="false", hasEventMode="false", canReturnEarlyAfterIntermediateUpdate="false")  # fmt: skip
    units = ET.SubElement(root, "UnitDefinitions")
    for name, exponents in {**UNITS, "s": {"s": 1}}.items():
        ET.SubElement(ET.SubElement(units, "Unit", name=name), "BaseUnit", {key: str(value) for key, value in exponents.items()})
    categories = ET.SubElement(root, "LogCategories")
    for name in ("logWarning", "logError"):
        ET.SubElement(categories, "Category", name=name)
    ET.SubElement(root, "DefaultExperiment", startTime="0", stepSize=repr(float(sample_period)))
    model_variables = ET.SubElement(root, "ModelVariables")
    for v in variables:
        causality, variability = {"input": ("input", "continuous"), "parameter": ("parameter", "tunable")}.get(v.kind, ("output", "discrete"))
        element = ET.SubElement(model_variables, "Int32" if v.kind == "status" else "Float64", name=v.name,
                                valueReference=str(v.value_reference), causality=causality, variability=variability)  # fmt: skip
        if v.description:
            element.set("description", v.description)
        if v.kind in ("output", "status", "parameter"):
            element.set("initial", "exact")
        element.set("start", str(v.start) if v.kind == "status" else repr(float(v.start)))
        if v.unit:
            element.set("unit", v.unit)
    ET.SubElement(model_variables, "Float64", name=TIME, valueReference=str(len(variables)), causality="independent",
                  variability="continuous", description="the communication time: t + h of the last fmi3DoStep", unit="s")  # fmt: skip
    structure = ET.SubElement(root, "ModelStructure")
    for v in variables:
        if v.kind in ("output", "status"):
            ET.SubElement(structure, "Output", valueReference=str(v.value_reference), dependencies="")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_description(source: CSource) -> str:
    """The text of ``sources/buildDescription.xml``: the C files that make the FMU's library.

    Parameters
    ----------
    source : CSource
        The generated C of one estimator.

    Returns
    -------
    str
        The XML document (FMI 3.0 build description, C99).
    """
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=f"vestim_{source.name}")
    files = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in [*sorted(name for name in source.files if name.endswith(".c")), WRAPPER.name]:
        ET.SubElement(files, "SourceFile", name=name)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _readme(source: CSource, variables: tuple[Variable, ...], sample_period: float) -> str:
    """``documentation/README.md``: the generated C's README and a section on the FMU (timing, value references)."""
    kinds = {"input": "input (Float64)", "output": "output (Float64)", "status": "output (Int32)"}
    rows = [f"| {v.name} | {v.value_reference} | {kinds[v.kind]} | {v.unit or '-'} | {v.description} |" for v in variables if v.kind in kinds]
    count = sum(v.kind == "parameter" for v in variables)
    return "\n".join([
        source.files["README.md"].rstrip(), "", f"## The FMU (FMI 3.0 co-simulation, {PLATFORM})", "",
        f"Built by vestim {VERSION}: model identifier `vestim_{source.name}`, default communication step {sample_period!r} s.", "",
        TIMING + " A step the estimator rejects (t did not advance) leaves the outputs as they were, sets status to -1"
        " and makes fmi3DoStep return fmi3Warning.", "",
        "| variable | value reference | kind | unit | description |", "|---|---|---|---|---|", *rows, "",
        f"The {count} parameters are tunable Float64 (value references after the outputs; see modelDescription.xml): set before"
        " the end of initialization they are the parameters the estimator starts with, set later they change the running"
        " estimator's copy. Event mode, early return, getting and setting the FMU state and derivatives are not supported.", "",
    ])  # fmt: skip


def build_fmu3(source: CSource, out_path: Path, sample_period: float) -> Path:
    """Build the FMI 3.0 co-simulation FMU of an estimator's generated C code.

    Parameters
    ----------
    source : CSource
        From :func:`vestim.deploy.c_export.generate_c`.
    out_path : Path
        The ``.fmu`` file to write; replaced only once the whole FMU is built.
    sample_period : float
        The default communication step [s] (``DefaultExperiment/@stepSize``).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        If FMPy (for the FMI headers) or the C compiler is missing, the compiler fails, the
        platform is not x86_64-linux or ``source`` cannot make a valid FMU.
    """
    return package_fmu(source, out_path, sample_period, FMI3, fmi3_headers())


#: FMI 3.0 co-simulation for x86_64-linux: its own model description and README, a build description, the variable ``time``.
FMI3 = FmiVersion("fmu3", WRAPPER, PLATFORM, model_description3, _readme, (TIME,), lambda source: {"sources/buildDescription.xml": build_description(source)})
