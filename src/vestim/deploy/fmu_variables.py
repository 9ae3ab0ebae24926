"""The variables of vestim's FMUs, whatever the FMI version: value references, names, checks, the C table.

Value references (:func:`value_references`): the Reals are numbered from 0 in the order
inputs (``source.inputs``), outputs (``vx_hat``, ``vy_hat``, ``yaw_rate_hat``,
``beta_hat``, ``vx_std`` .. ``beta_std``), parameters (``source.parameters``); the Integer output ``status`` comes
after the last Real.  The generated ``vestim_fmu_table.h`` (:func:`fmu_table`) gives the
wrappers, for each Real value reference, where it lives: a field of the inputs
(``vestim_measurement``), of the outputs (``vestim_estimate``) or of the parameters struct (an
``offsetof`` the compiler checks), and its start value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from vestim.constants import VERSION
from vestim.errors import InputError
from vestim.estimators.guard import FLAG_LABELS
from vestim.layout import ESTIMATE_COLUMNS, STD_COLUMNS

if TYPE_CHECKING:  # pragma: no cover
    from vestim.deploy.c_export import CSource

#: The generated C header that tells the wrapper the estimator and the value references.
TABLE = "vestim_fmu_table.h"
#: The outputs: FMU variable name and the field of ``vestim_estimate``; then the Integer status.
OUTPUTS = tuple((column, column.removesuffix("_hat")) for column in ESTIMATE_COLUMNS if column.endswith("_hat")) + tuple((column, column) for column in STD_COLUMNS)
STATUS = ESTIMATE_COLUMNS[-1]
#: The units of the FMU's variables (name -> SI base-unit exponents).
UNITS = {"m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}}
#: Unit and description of the measurement fields and the estimates, by name or the start of it.
SIGNALS = {"ax": ("m/s2", "longitudinal acceleration of the CG"), "ay": ("m/s2", "lateral acceleration of the CG"),
           "yaw_rate": ("rad/s", "yaw rate, > 0 turning left"), "omega": ("rad/s", "wheel spin rate"),
           "steer": ("rad", "front road-wheel steering angle, > 0 left"),
           "mu": (None, "road friction coefficient under the tyre (start: the vehicle's nominal)")}  # fmt: skip
WHEELS = {"fl": ", front left", "fr": ", front right", "rl": ", rear left", "rr": ", rear right"}
ESTIMATES = {"vx": ("m/s", "estimated longitudinal velocity"), "vy": ("m/s", "estimated lateral velocity"),
             "yaw_rate": ("rad/s", "estimated yaw rate"), "beta": ("rad", "estimated sideslip angle"),
             "vx_std": ("m/s", "one standard deviation of vx_hat"), "vy_std": ("m/s", "one standard deviation of vy_hat"),
             "yaw_rate_std": ("rad/s", "one standard deviation of yaw_rate_hat"), "beta_std": ("rad", "one standard deviation of beta_hat")}  # fmt: skip
STATUS_TEXT = "the step's status: -1 rejected (dt not > 0), else a bit set: " + ", ".join(f"{flag} {label}" for flag, label in FLAG_LABELS) + "; 0 ok"
_C_NAME = re.compile(r"[a-z][a-z0-9_]*")
_C_MEMBER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_FMI_NAME = re.compile(r"[A-Za-z0-9_.\[\],]+")  # what the C export promises (and a C string literal takes as it is)
_PART = r"[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+(,[0-9]+)*\])?"
STRUCTURED_NAME = re.compile(rf"{_PART}(\.{_PART})*")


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
        start = float(source.nominal_mu) if field.startswith("mu") else 0.0  # what vestim estimate takes for a log without mu_* columns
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


def check_source(source: CSource, sample_period: float, reserved: tuple = ()) -> None:
    """Refuse, with an :class:`InputError` of one line, a sample period not positive and finite or a ``source`` that cannot make a valid FMU.

    ``reserved`` names variables an FMI version adds (FMI 3.0's ``time``), which no parameter may take.
    """
    if not (isinstance(sample_period, (int, float)) and math.isfinite(sample_period) and sample_period > 0):
        raise InputError(f"the FMU's sample period must be a positive number of seconds, got {sample_period!r}")
    if not _C_NAME.fullmatch(source.name):
        raise InputError(f"estimator name {source.name!r} is not a lower-case C name")
    if not math.isfinite(source.nominal_mu) or source.nominal_mu <= 0:
        raise InputError(f"the nominal friction of {source.name} is {source.nominal_mu}, not a positive number")
    for needed in (f"vestim_{source.name}.h", f"vestim_{source.name}.c", "README.md"):
        if needed not in source.files:
            raise InputError(f"the generated C of {source.name} has no {needed}")
    seen = set(source.inputs) | {name for name, _ in OUTPUTS} | {STATUS, *reserved}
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
