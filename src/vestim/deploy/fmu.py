"""An estimator's generated C code as an FMI 2.0 co-simulation FMU for linux64.

:func:`build_fmu` compiles the C of :func:`vestim.deploy.c_export.generate_c` with the
wrapper ``fmi2_wrapper.c`` (beside this module) into ``binaries/linux64/vestim_<name>.so``
and zips it with its ``modelDescription.xml``, the sources and the README.

Value references (:func:`value_references`): the Reals are numbered from 0 in the order
inputs (``source.inputs``), outputs (``vx_hat``, ``vy_hat``, ``yaw_rate_hat``,
``beta_hat``), parameters (``source.parameters``); the Integer output ``status`` comes
after the last Real.  The generated ``vestim_fmu_table.h`` gives the wrapper, for each Real
value reference, where it lives: a field of the inputs (``vestim_measurement``), of the
outputs (``vestim_estimate``) or of the parameters struct (an ``offsetof`` the compiler
checks), and its start value.

Timing: ``fmi2DoStep(t, h)`` runs one estimator step on the inputs set for ``t`` (``dt``
the time since the previous accepted step's ``t``); its estimate is the output from
``t + h`` on, so the outputs lag the inputs by one communication step.
"""

from __future__ import annotations

import hashlib
import platform
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from vestim.constants import VERSION
from vestim.errors import InputError
from vestim.deploy.fmu_variables import (
    STRUCTURED_NAME, TABLE, UNITS, Variable, check_source, fmi_headers, fmu_table, value_references,
)  # fmt: skip
from vestim.deploy.native import compiler
from vestim.io.files import atomic_path

if TYPE_CHECKING:  # pragma: no cover
    from vestim.deploy.c_export import CSource

#: The wrapper template: the fmi2 functions, the same for every estimator.
WRAPPER = Path(__file__).with_name("fmi2_wrapper.c")
#: What the wrapper includes: its FMI-version-independent part.
CORE = Path(__file__).with_name("fmu_core.h")
#: The FMI platform this module builds for.
PLATFORM = "linux64"
#: The compiler's flags (the wrapper and the generated C are strict C99); the compiler is $CC, else cc (vestim.deploy.native.compiler).
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror")
TIMING = (
    "fmi2DoStep(t, h) runs one estimator step on the inputs set for time t, with dt the time since the previous accepted step's t;"
    " its estimate is output from t + h on (a delay of one communication step; no output depends on an input directly)."
    " The outputs are 0 before the first step."
)


def model_description(source: CSource, variables: tuple[Variable, ...], guid: str, sample_period: float) -> str:
    """The text of ``modelDescription.xml`` (FMI 2.0, co-simulation).

    Parameters
    ----------
    source : CSource
        The generated C of one estimator.
    variables : tuple of Variable
        From :func:`value_references`.
    guid : str
        The FMU's GUID.
    sample_period : float
        The default experiment's step size [s].

    Returns
    -------
    str
        The XML document.
    """
    identifier = f"vestim_{source.name}"
    naming = "structured" if all(STRUCTURED_NAME.fullmatch(v.name) for v in variables) else "flat"
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=identifier, guid=guid, generationTool=f"vestim {VERSION}",
                      variableNamingConvention=naming, numberOfEventIndicators="0")  # fmt: skip
    summary = f"vestim {source.name.upper()} vehicle state estimator (vx, vy, yaw rate, sideslip) from ESP sensors."
    root.set("description", f"{summary} {TIMING} Its {source.behaviour}.")
    cosimulation = ET.SubElement(root, "CoSimulation", modelIdentifier=identifier, canHandleVariableCommunicationStepSize="true",
                                 canGetAndSetFMUstate="false", canSerializeFMUstate="false", providesDirectionalDerivative="false")  # fmt: skip
    files = ET.SubElement(cosimulation, "SourceFiles")
    for name in sorted(source.files):
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    ET.SubElement(files, "File", name=WRAPPER.name)
    units = ET.SubElement(root, "UnitDefinitions")
    for name, exponents in UNITS.items():
        ET.SubElement(ET.SubElement(units, "Unit", name=name), "BaseUnit", {key: str(value) for key, value in exponents.items()})
    categories = ET.SubElement(root, "LogCategories")
    for name in ("logWarning", "logError"):
        ET.SubElement(categories, "Category", name=name)
    ET.SubElement(root, "DefaultExperiment", startTime="0", stepSize=repr(float(sample_period)))
    model_variables = ET.SubElement(root, "ModelVariables")
    for v in variables:
        causality, variability = {"input": ("input", "continuous"), "parameter": ("parameter", "tunable")}.get(v.kind, ("output", "discrete"))
        element = ET.SubElement(model_variables, "ScalarVariable", name=v.name, valueReference=str(v.value_reference),
                                causality=causality, variability=variability)  # fmt: skip
        if v.description:
            element.set("description", v.description)
        if v.kind in ("output", "status", "parameter"):
            element.set("initial", "exact")
        value = ET.SubElement(element, "Integer" if v.kind == "status" else "Real", start=str(v.start) if v.kind == "status" else repr(float(v.start)))
        if v.unit:
            value.set("unit", v.unit)
    outputs = ET.SubElement(ET.SubElement(root, "ModelStructure"), "Outputs")
    for index, v in enumerate(variables, start=1):
        if v.kind in ("output", "status"):
            ET.SubElement(outputs, "Unknown", index=str(index), dependencies="")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _readme(source: CSource, variables: tuple[Variable, ...], sample_period: float) -> str:
    """``documentation/README.md``: the generated C's README and a section on the FMU (timing, value references)."""
    kinds = {"input": "input (Real)", "output": "output (Real)", "status": "output (Integer)"}
    rows = [f"| {v.name} | {v.value_reference} | {kinds[v.kind]} | {v.unit or '-'} | {v.description} |" for v in variables if v.kind in kinds]
    count = sum(v.kind == "parameter" for v in variables)
    return "\n".join([
        source.files["README.md"].rstrip(), "", "## The FMU (FMI 2.0 co-simulation, linux64)", "",
        f"Built by vestim {VERSION}: model identifier `vestim_{source.name}`, default communication step {sample_period!r} s.", "",
        TIMING + " A step the estimator rejects (t did not advance) leaves the outputs as they were, sets status to -1"
        " and makes fmi2DoStep return fmi2Warning.", "",
        "| variable | value reference | kind | unit | description |", "|---|---|---|---|---|", *rows, "",
        f"The {count} parameters are tunable Reals (value references after the outputs; see modelDescription.xml): set before"
        " the end of initialization they are the parameters the estimator starts with, set later they change the running"
        " estimator's copy. Getting and setting the FMU state and directional derivatives are not supported.", "",
    ])  # fmt: skip


def compile_library(folder: Path, sources: list[str], library: str, headers: Path) -> None:
    """Compile ``sources`` (file names in ``folder``) into the shared library ``folder / library``.

    Parameters
    ----------
    folder : Path
        The build folder, holding the sources and the table header.
    sources : list of str
        The C files.
    library : str
        The file name of the shared library.
    headers : Path
        The FMI 2.0 headers' folder.

    Raises
    ------
    InputError
        If there is no C compiler or it fails (its first error line).
    """
    command = [compiler("vestim export fmu"), *CFLAGS, "-I", str(folder), "-I", str(headers), "-o", library, *sources, "-lm"]
    try:
        done = subprocess.run(command, cwd=folder, capture_output=True, text=True, check=False)
    except OSError as error:
        raise InputError(f"{command[0]} could not run: {error.strerror or error}") from None
    if done.returncode != 0:
        lines = [line.strip() for line in (done.stderr or done.stdout).splitlines() if line.strip()]
        first = next((line for line in lines if "error" in line), lines[0] if lines else f"exit code {done.returncode}")
        raise InputError(f"{command[0]} could not compile the FMU's C code: {first[:300]}")


def add_to_zip(archive: zipfile.ZipFile, name: str, data: bytes, mode: int = 0o644) -> None:
    """Add ``data`` as ``name`` with a fixed date (the same files give the same archive entries)."""
    entry = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    entry.compress_type = zipfile.ZIP_DEFLATED
    entry.external_attr = (0o100000 | mode) << 16
    archive.writestr(entry, data)


def build_fmu(source: CSource, out_path: Path, sample_period: float) -> Path:
    """Build the FMI 2.0 co-simulation FMU of an estimator's generated C code.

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
        platform is not linux64 or ``source`` cannot make a valid FMU.
    """
    return package_fmu(source, out_path, sample_period, FMI2, fmi_headers())


@dataclass(frozen=True)
class FmiVersion:
    """What differs between the FMI versions an FMU is built for (:func:`package_fmu`)."""

    tag: str  # in the GUID's hash and namespace
    wrapper: Path  # the fmi functions' C file
    platform: str  # the folder under binaries/
    describe: Callable  # (source, variables, guid, sample_period) -> modelDescription.xml
    readme: Callable  # (source, variables, sample_period) -> documentation/README.md
    reserved: tuple = ()  # variable names the version adds (no parameter may take them)
    extra: Callable = lambda source: {}  # (source) -> {archive name: text} of further files


def package_fmu(source: CSource, out_path: Path, sample_period: float, version: FmiVersion, headers: Path) -> Path:
    """Compile ``source`` with ``version``'s wrapper and write the FMU at ``out_path`` atomically (the steps of :func:`build_fmu`)."""
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "amd64")):
        raise InputError(
            f"vestim export fmu builds {version.platform} FMUs only, on a {version.platform} machine (this is {sys.platform} {platform.machine()})"
        )
    check_source(source, sample_period, version.reserved)
    identifier, out_path = f"vestim_{source.name}", Path(out_path)
    variables, wrapper, core = value_references(source), version.wrapper.read_text(encoding="utf-8"), CORE.read_text(encoding="utf-8")
    made_of = [version.tag, VERSION, wrapper, core, fmu_table(source, variables, ""), repr(float(sample_period)), *(source.files[name] for name in sorted(source.files))]
    digest = hashlib.sha256("\0".join(made_of).encode("utf-8")).hexdigest()
    guid = "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"vestim:{version.tag}:{digest}")  # the same build, the same GUID
    texts = {name: text for name, text in source.files.items() if name != "README.md"}
    texts.update({TABLE: fmu_table(source, variables, guid), version.wrapper.name: wrapper, CORE.name: core})
    with tempfile.TemporaryDirectory(prefix=f"vestim-{version.tag}-") as build:
        folder = Path(build)
        for name, text in texts.items():
            (folder / name).write_text(text, encoding="utf-8")
        compile_library(folder, sorted(name for name in texts if name.endswith(".c")), f"{identifier}.so", headers)
        with atomic_path(out_path) as temporary, zipfile.ZipFile(temporary, "w") as archive:
            add_to_zip(archive, "modelDescription.xml", version.describe(source, variables, guid, sample_period).encode("utf-8"))
            add_to_zip(archive, f"binaries/{version.platform}/{identifier}.so", (folder / f"{identifier}.so").read_bytes(), 0o755)
            for name, text in sorted({**{f"sources/{name}": text for name, text in texts.items()}, **version.extra(source)}.items()):
                add_to_zip(archive, name, text.encode("utf-8"))
            add_to_zip(archive, "documentation/README.md", version.readme(source, variables, sample_period).encode("utf-8"))
    return out_path


#: FMI 2.0 co-simulation for linux64.
FMI2 = FmiVersion("fmu", WRAPPER, PLATFORM, model_description, _readme)
