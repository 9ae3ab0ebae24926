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
import math
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from vestim.constants import VERSION
from vestim.errors import InputError
from vestim.estimators.guard import FLAG_LABELS
from vestim.io.files import atomic_path
from vestim.layout import ESTIMATE_COLUMNS

if TYPE_CHECKING:  # pragma: no cover
    from vestim.deploy.c_export import CSource

#: The wrapper template: the fmi2 functions, the same for every estimator.
WRAPPER = Path(__file__).with_name("fmi2_wrapper.c")
#: The generated C header that tells the wrapper the estimator and the value references.
TABLE = "vestim_fmu_table.h"
#: The FMI platform this module builds for.
PLATFORM = "linux64"
#: The compiler command and its flags (the wrapper and the generated C are strict C99).
COMPILER = "cc"
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror")
#: The outputs: FMU variable name and the field of ``vestim_estimate``; then the Integer status.
OUTPUTS = tuple((column, column.removesuffix("_hat")) for column in ESTIMATE_COLUMNS if column.endswith("_hat"))
STATUS = ESTIMATE_COLUMNS[-1]
#: The units of the FMU's variables (name -> SI base-unit exponents).
UNITS = {"m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}}
#: Unit and description of the measurement fields and the estimates, by name or the start of it.
SIGNALS = {"ax": ("m/s2", "longitudinal acceleration of the CG"), "ay": ("m/s2", "lateral acceleration of the CG"),
           "yaw_rate": ("rad/s", "yaw rate, > 0 turning left"), "omega": ("rad/s", "wheel spin rate"),
           "steer": ("rad", "front road-wheel steering angle, > 0 left"), "mu": (None, "road friction coefficient under the tyre")}  # fmt: skip
WHEELS = {"fl": ", front left", "fr": ", front right", "rl": ", rear left", "rr": ", rear right"}
ESTIMATES = {"vx": ("m/s", "estimated longitudinal velocity"), "vy": ("m/s", "estimated lateral velocity"),
             "yaw_rate": ("rad/s", "estimated yaw rate"), "beta": ("rad", "estimated sideslip angle")}  # fmt: skip
STATUS_TEXT = "the step's status: -1 rejected (dt not > 0), else a bit set: " + ", ".join(f"{flag} {label}" for flag, label in FLAG_LABELS) + "; 0 ok"
TIMING = (
    "fmi2DoStep(t, h) runs one estimator step on the inputs set for time t, with dt the time since the previous accepted step's t;"
    " its estimate is output from t + h on (a delay of one communication step; no output depends on an input directly)."
    " The outputs are 0 before the first step."
)
_C_NAME = re.compile(r"[a-z][a-z0-9_]*")
_C_MEMBER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_FMI_NAME = re.compile(r"[A-Za-z0-9_.\[\],]+")  # what the C export promises (and a C string literal takes as it is)
_PART = r"[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+(,[0-9]+)*\])?"
_STRUCTURED = re.compile(rf"{_PART}(\.{_PART})*")


@dataclass(frozen=True)
class Variable:
    """One variable of the FMU.

    Attributes
    ----------
    name : str
        The FMU variable name.
    value_reference : int
        Its value reference.
    kind : str
        ``"input"``, ``"output"``, ``"parameter"`` (Reals) or ``"status"`` (the Integer output).
    start : float
        Its start value.
    field : str
        Where it lives in C: the measurement or estimate field, or ``member[index]`` of the parameters.
    unit : str or None
        Its unit (a key of :data:`UNITS`), if any.
    description : str
        One line for the model description.
    """

    name: str
    value_reference: int
    kind: str
    start: float
    field: str
    unit: str | None
    description: str


def fmi_headers() -> Path:
    """The folder with the FMI 2.0 C headers: FMPy's ``c-code``.

    Returns
    -------
    Path
        The folder holding ``fmi2Functions.h`` and the headers it includes.

    Raises
    ------
    InputError
        If FMPy is not installed.
    """
    try:
        import fmpy
    except ImportError:
        raise InputError("vestim export fmu needs FMPy for the FMI headers: pip install 'vestim[fmu]'") from None
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise InputError(f"vestim export fmu: FMPy has no FMI 2.0 headers in {folder}: reinstall FMPy")
    return folder


def value_references(source: CSource) -> tuple[Variable, ...]:
    """The FMU's variables, numbered as the module docstring says.

    Parameters
    ----------
    source : CSource
        The generated C of one estimator.

    Returns
    -------
    tuple of Variable
        Inputs, outputs, parameters, then the status, their value references 0, 1, ...
    """
    variables = []
    for field in source.inputs:
        unit, text = SIGNALS.get(field, SIGNALS.get(field.split("_")[0], (None, "")))
        wheel = WHEELS.get(field.rsplit("_", 1)[-1], "") if field.startswith(("omega_", "mu_")) else ""
        start = 1.0 if field.startswith("mu") else 0.0
        variables.append(Variable(field, len(variables), "input", start, field, unit, text + wheel))
    for name, field in OUTPUTS:
        unit, text = ESTIMATES[field]
        variables.append(Variable(name, len(variables), "output", 0.0, field, unit, text))
    for parameter in source.parameters:
        field = f"{parameter.member}[{parameter.index}]"
        text = " ".join(str(parameter.description).split())  # one line
        variables.append(Variable(parameter.name, len(variables), "parameter", float(parameter.value), field, None, text))
    variables.append(Variable(STATUS, len(variables), "status", 0, "", None, STATUS_TEXT))
    return tuple(variables)


def _check_source(source: CSource, sample_period: float) -> None:
    """Refuse, with an :class:`InputError` of one line, a sample period not positive and finite or a ``source`` that cannot make a valid FMU."""
    if not (isinstance(sample_period, (int, float)) and math.isfinite(sample_period) and sample_period > 0):
        raise InputError(f"the FMU's sample period must be a positive number of seconds, got {sample_period!r}")
    if not _C_NAME.fullmatch(source.name):
        raise InputError(f"estimator name {source.name!r} is not a lower-case C name")
    for needed in (f"vestim_{source.name}.h", f"vestim_{source.name}.c", "README.md"):
        if needed not in source.files:
            raise InputError(f"the generated C of {source.name} has no {needed}")
    seen = set(source.inputs) | {name for name, _ in OUTPUTS} | {STATUS}
    for parameter in source.parameters:
        if not _FMI_NAME.fullmatch(parameter.name):
            raise InputError(f"parameter name {parameter.name!r} of {source.name} has a character other than letters, digits and _.[],")
        if parameter.name in seen:
            raise InputError(f"parameter {parameter.name!r} of {source.name} is not unique among the FMU's variables")
        seen.add(parameter.name)
        if not _C_MEMBER.fullmatch(parameter.member) or not isinstance(parameter.index, int) or parameter.index < 0:
            raise InputError(f"parameter {parameter.name!r} of {source.name} is at {parameter.member}[{parameter.index}], not in a double array")
        if not math.isfinite(parameter.value):
            raise InputError(f"parameter {parameter.name!r} of {source.name} is {parameter.value}, not a finite number")


def fmu_table(source: CSource, variables: tuple[Variable, ...], guid: str) -> str:
    """The text of ``vestim_fmu_table.h``: the estimator's names, the GUID and the value-reference table.

    Parameters
    ----------
    source : CSource
        The generated C of one estimator.
    variables : tuple of Variable
        From :func:`value_references`.
    guid : str
        The FMU's GUID, which ``fmi2Instantiate`` checks.

    Returns
    -------
    str
        A C99 header; each parameter's index is checked against its member's size at compile time.
    """
    prefix, reals = f"vestim_{source.name}", [v for v in variables if v.kind != "status"]
    struct = {"input": "vestim_measurement", "output": "vestim_estimate", "parameter": f"{prefix}_parameters"}
    lines = [
        f"/* Generated by vestim {VERSION} for the FMU {prefix}: what fmi2_wrapper.c needs of the estimator. Do not edit. */",
        "#ifndef VESTIM_FMU_TABLE_H", "#define VESTIM_FMU_TABLE_H", "", "#include <stddef.h>", f'#include "{prefix}.h"', "",
        f'#define VESTIM_FMU_GUID "{guid}"',
        f"typedef {prefix}_parameters vestim_fmu_parameters;", f"typedef {prefix}_state vestim_fmu_state;",
        f"#define VESTIM_FMU_DEFAULT_PARAMETERS {prefix}_default_parameters",
        f"#define VESTIM_FMU_INIT {prefix}_init", f"#define VESTIM_FMU_STEP {prefix}_step", "",
        "enum { VESTIM_FMU_INPUT, VESTIM_FMU_OUTPUT, VESTIM_FMU_PARAMETER };",
        "/* A Real: inputs, outputs or parameters; its byte offset in that struct; its start value; its name. */",
        "typedef struct { int kind; size_t offset; double start; const char *name; } vestim_fmu_real;",
        f"#define VESTIM_FMU_REAL_COUNT {len(reals)}u", f"#define VESTIM_FMU_STATUS_VR {variables[-1].value_reference}u", "",
        "static const vestim_fmu_real vestim_fmu_reals[VESTIM_FMU_REAL_COUNT] = {",
    ]  # fmt: skip
    for v in reals:
        member, _, index = v.field.partition("[")
        offset = f"offsetof({struct[v.kind]}, {member})" + (f" + {index.rstrip(']')} * sizeof(double)" if index else "")
        lines.append(f'    {{VESTIM_FMU_{v.kind.upper()}, {offset}, {float(v.start)!r}, "{v.name}"}}, /* vr {v.value_reference} */')
    lines += ["};", "", "/* compile-time checks: each parameter is a double inside its member */"]
    for v in reals:
        if v.kind == "parameter":
            member, index = v.field[:-1].split("[")
            size = f"sizeof((({prefix}_parameters *)0)->{member})"
            check = f"{index}u < {size} / sizeof(double) && sizeof((({prefix}_parameters *)0)->{member}[0]) == sizeof(double)"
            lines.append(f"typedef char vestim_fmu_check_{v.value_reference}[({check}) ? 1 : -1];")
    return "\n".join(lines + ["", "#endif", ""])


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
    naming = "structured" if all(_STRUCTURED.fullmatch(v.name) for v in variables) else "flat"
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=identifier, guid=guid, generationTool=f"vestim {VERSION}",
                      variableNamingConvention=naming, numberOfEventIndicators="0")  # fmt: skip
    root.set("description", f"vestim {source.name.upper()} vehicle state estimator (vx, vy, yaw rate, sideslip) from ESP sensors. {TIMING}")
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
    compiler = shutil.which(COMPILER)
    if compiler is None:
        raise InputError(f"vestim export fmu needs a C compiler: no {COMPILER!r} on PATH")
    command = [compiler, *CFLAGS, "-I", str(folder), "-I", str(headers), "-o", library, *sources, "-lm"]
    try:
        done = subprocess.run(command, cwd=folder, capture_output=True, text=True, check=False)
    except OSError as error:
        raise InputError(f"{COMPILER} could not run: {error.strerror or error}") from None
    if done.returncode != 0:
        lines = [line.strip() for line in (done.stderr or done.stdout).splitlines() if line.strip()]
        first = next((line for line in lines if "error" in line), lines[0] if lines else f"exit code {done.returncode}")
        raise InputError(f"{COMPILER} could not compile the FMU's C code: {first[:300]}")


def _add(archive: zipfile.ZipFile, name: str, data: bytes, mode: int = 0o644) -> None:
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
    headers = fmi_headers()
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "amd64")):
        raise InputError(f"vestim export fmu builds {PLATFORM} FMUs only, on a {PLATFORM} machine (this is {sys.platform} {platform.machine()})")
    _check_source(source, sample_period)
    identifier, out_path = f"vestim_{source.name}", Path(out_path)
    variables, wrapper = value_references(source), WRAPPER.read_text(encoding="utf-8")
    made_of = [VERSION, wrapper, fmu_table(source, variables, ""), repr(float(sample_period)), *(source.files[name] for name in sorted(source.files))]
    digest = hashlib.sha256("\0".join(made_of).encode("utf-8")).hexdigest()
    guid = "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"vestim:fmu:{digest}")  # the same build, the same GUID
    texts = {name: text for name, text in source.files.items() if name != "README.md"}
    texts.update({TABLE: fmu_table(source, variables, guid), WRAPPER.name: wrapper})
    with tempfile.TemporaryDirectory(prefix="vestim-fmu-") as build:
        folder = Path(build)
        for name, text in texts.items():
            (folder / name).write_text(text, encoding="utf-8")
        compile_library(folder, sorted(name for name in texts if name.endswith(".c")), f"{identifier}.so", headers)
        with atomic_path(out_path) as temporary, zipfile.ZipFile(temporary, "w") as archive:
            _add(archive, "modelDescription.xml", model_description(source, variables, guid, sample_period).encode("utf-8"))
            _add(archive, f"binaries/{PLATFORM}/{identifier}.so", (folder / f"{identifier}.so").read_bytes(), 0o755)
            for name in sorted(texts):
                _add(archive, f"sources/{name}", texts[name].encode("utf-8"))
            _add(archive, "documentation/README.md", _readme(source, variables, sample_period).encode("utf-8"))
    return out_path
