"""C99 code of an estimator, generated from the kernels numba compiles (``vestim export c``).

An estimator that exports registers an export plan (:mod:`vestim.estimators.export_plan`): the
compiled kernel of its streaming step and the real Python objects it takes (the vehicle's kernel
arrays, the gains or the tuning's matrices, the workspaces), each tagged as a parameter, a state
or an input.  Here each array becomes a member of the C parameters or state struct, the kernel,
the plausibility test and the guard are translated (:mod:`vestim.deploy.translate`) into static
C functions, and the streaming step around them follows the plan's pattern
(:mod:`vestim.deploy.templates`).  The result is one header and one source per estimator: no
dynamic memory, no globals but the ``const`` default parameters, no I/O; the state in a struct
the caller owns.  See ``docs/deploy.md``.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vestim.constants import VERSION
from vestim.deploy import exportable, templates
from vestim.deploy.naming import entry_names
from vestim.deploy.storage import Storage
from vestim.deploy.translate import Emitter, Translator
from vestim.deploy.values import Array, Pack, Scalar, literal
from vestim.errors import InputError, shown
from vestim.estimators import registry
from vestim.estimators import export_plan
from vestim.estimators.export_plan import CURRENT, STEP, ExportPlan, Group, Input
from vestim.estimators.friction import FRICTION_KNOWN_MODE, FRICTION_MODES
from vestim.estimators.guard import FLAG_LABELS, guard_estimate, plausible
from vestim.estimators.offsets import OFFSET_MODES, OFFSETS_OFF
from vestim.estimators.safety_net import SAFETY_NET_OFF
from vestim.estimators.uncertainty import band_state, filter_sample_std, observer_sample_std
from vestim.layout import M_OMEGA, M_YAW_RATE, MEASUREMENT_FIELDS, MEASUREMENT_SIZE, STD_SIZE
from vestim.physics.model import WHEEL_RADIUS
from vestim.physics.params import VehicleFile, default_vehicle_file, default_vehicle_text
from vestim.physics.uncertainty import DEFAULT_UNCERTAINTY, UncertaintyModel

#: What a user's text (a file name) is cut to in the generated files: every character outside this set becomes ``_``.
#: None of ``/*``, ``*/``, ``??`` (a trigraph), a backslash, a backtick, a quote, a control or non-ASCII character survives.
UNSAFE_CHARACTER = re.compile(r"[^A-Za-z0-9._+ -]")
#: The longest a user's text stands in the generated files (characters).
SAFE_TEXT_LENGTH = 80
#: The hex digits of the vehicle file's SHA-256 that name it in the generated files.
DIGEST_DIGITS = 16
#: How the generated files name the default vehicle (no file of the user's).
DEFAULT_VEHICLE_NAME = "the default vehicle"
#: The ``--friction`` and ``--offsets`` modes of ``vestim estimate`` the C implements: the friction it is told, no offsets.
EXPORTED_FRICTION = FRICTION_KNOWN_MODE
EXPORTED_OFFSETS = OFFSETS_OFF

#: The status code of a sample the C step refuses (dt not > 0 or not finite); the state is unchanged.
STATUS_REJECTED = -1
#: The signature of every generated kernel function (``@NAME@`` the estimator's name).
#: ``restrict``: the kernels write only the state's own arrays, never the parameters or the measurements they read.
KERNEL_SIGNATURE = (
    "static int {function}(const vestim_@NAME@_parameters *restrict parameters, vestim_@NAME@_state *restrict state,"
    " const double *restrict previous, const double *restrict current, double dt)"
)


@dataclass(frozen=True)
class Parameter:
    """One double of the C parameters struct: ``parameters.<member>[index]``."""

    name: str  # e.g. "vehicle.mass"
    member: str
    index: int
    value: float
    description: str  # its unit


@dataclass(frozen=True)
class CSource:
    """The generated C of one estimator."""

    name: str  # smo, ekf or ukf
    files: dict  # file name -> text
    parameters: tuple  # of Parameter
    inputs: tuple = MEASUREMENT_FIELDS
    nominal_mu: float = 1.0  # the friction the curves describe: what the mu_* inputs take where the friction is not measured

    @property
    def behaviour(self) -> str:
        """One line: which ``vestim estimate`` the C equals (its friction and offsets modes)."""
        return exported_behaviour(self.nominal_mu)


def exported_behaviour(nominal_mu: float) -> str:
    """What the exported C does with the friction and the sensor offsets, and the ``vestim estimate`` flags it equals."""
    return (f"friction {EXPORTED_FRICTION}: the mu_* inputs as told (the vehicle's nominal {nominal_mu!r} where not measured),"
            f" sensor offsets {EXPORTED_OFFSETS}, no safety net: equal to vestim estimate --friction {EXPORTED_FRICTION}"
            f" --offsets {EXPORTED_OFFSETS} --safety-net {SAFETY_NET_OFF}")  # fmt: skip


def safe_text(text) -> str:
    """``text`` (a file name or any user text) as it may stand in generated C, a README or an FMU's XML.

    The one escaping of user text into generated files: every character but ASCII letters,
    digits, ``.``, ``_``, ``+``, ``-`` and the space becomes ``_``, so no comment delimiter,
    trigraph, line break or quote can reach the code, and the text is cut to
    :data:`SAFE_TEXT_LENGTH` characters.

    Parameters
    ----------
    text : object
        The user's text (``str`` of it).

    Returns
    -------
    str
        The text, safe inside a C comment, a Markdown code span and an XML attribute.
    """
    return UNSAFE_CHARACTER.sub("_", str(text))[:SAFE_TEXT_LENGTH]


def vehicle_identity(vehicle_file: VehicleFile) -> str:
    """How the generated files name a vehicle file: its base name (:func:`safe_text`) and the SHA-256 of its bytes.

    No folder of the user's machine goes into the files, and no character of the name can end
    a comment; the digest tells which file the code was made from.

    Parameters
    ----------
    vehicle_file : VehicleFile
        The parsed vehicle file; its ``source`` the path it was read from.

    Returns
    -------
    str
        E.g. ``the vehicle file car.toml (SHA-256 0123456789abcdef)``; without the digest if the file can no longer be read.
    """
    if vehicle_file.source == default_vehicle_file().source:
        name, data = DEFAULT_VEHICLE_NAME, default_vehicle_text().encode("utf-8")
    else:
        path = Path(vehicle_file.source)
        name = path.name
        try:
            data = path.read_bytes()
        except OSError:
            return f"the vehicle file {safe_text(name)}"
        name = f"the vehicle file {safe_text(name)}"
    return f"{name} (SHA-256 {hashlib.sha256(data).hexdigest()[:DIGEST_DIGITS]})"


def check_modes(friction: str | None, offsets: str | None) -> None:
    """Refuse, in one line, a ``--friction`` or ``--offsets`` mode of ``vestim estimate`` the C does not implement (None: the exported one)."""
    for option, mode, modes, exported in (("--friction", friction, FRICTION_MODES, EXPORTED_FRICTION), ("--offsets", offsets, OFFSET_MODES, EXPORTED_OFFSETS)):
        if mode is None or mode == exported:
            continue
        if mode not in modes:
            raise InputError(f"{option} must be one of {', '.join(modes)}, got {shown(mode)!r}")
        raise InputError(
            f"{option} {mode} is not exported: the C implements {option} {exported} only"
            f" (compare it with vestim estimate --friction {EXPORTED_FRICTION} --offsets {EXPORTED_OFFSETS} --safety-net {SAFETY_NET_OFF})"
        )


@dataclass
class Spec:
    """What one estimator's C is made of: its plan's values in the two structs, and the kernels to translate."""

    parameters: Storage
    state: Storage
    kernels: dict  # C function suffix -> (kernel, its argument values)
    extra_state: str  # the streaming step's own members of the state struct
    init: str  # lines of vestim_<name>_init after the parameters are copied
    step: str  # the streaming step template


#: Per streaming pattern: the step template and the members it keeps in the state struct.
_PATTERNS = {
    "hold-then-step": (templates.SMO_STEP, "double held[VESTIM_MEASUREMENT_SIZE]; double initial[3]; int has_initial; int started; int held_plausible;"),
    "predict-update": (templates.KALMAN_STEP, "double held[VESTIM_MEASUREMENT_SIZE]; double initial[3]; double since_previous; "
                       "int has_initial; int started; int has_x; int has_previous;"),
}  # fmt: skip


def _bind(argument, parameters: Storage, state: Storage, bound: dict):
    """The translator value of one plan argument, its arrays given members of the parameters or the state struct."""
    if isinstance(argument, Group):
        return Pack(tuple(_bind(item, parameters, state, bound) for item in argument.items))
    if isinstance(argument, Input):
        if argument is STEP:
            return Scalar("dt", "double")
        return Array(argument.name, (MEASUREMENT_SIZE,), (1,), writable=False)
    storage = parameters if isinstance(argument, export_plan.Parameter) else state
    value = storage.bind(argument.value, argument.name, getattr(argument, "fields", None))
    bound[argument.name] = value
    return value


def _spec(plan: ExportPlan, uncertainty: UncertaintyModel) -> Spec:
    parameters, state, bound = Storage("parameters->", False), Storage("state->", True), {}
    arguments = [_bind(argument, parameters, state, bound) for argument in plan.arguments]
    x, vehicle = bound[plan.estimate], bound[plan.vehicle]
    current = Array(CURRENT.name, (MEASUREMENT_SIZE,), (1,), writable=False)
    step = Scalar("dt", "double")
    model, band, std = parameters.bind(uncertainty.kernel_array(), "uncertainty"), state.bind(band_state(), "band"), state.bind(np.zeros(STD_SIZE), "std")
    if plan.covariance is None:
        spread = (observer_sample_std, [vehicle, bound[plan.tyre], model, band, current, x, step, std])
    else:
        spread = (filter_sample_std, [vehicle, bound[plan.tyre], model, band, current, x, bound[plan.covariance], step, std])
    kernels = {
        "update": (plan.kernel, arguments),
        "plausible": (plausible, [current]),
        "guard": (guard_estimate, [x, current, Scalar(vehicle.element_code([literal(WHEEL_RADIUS)]), "double")]),
        "uncertainty": spread,
    }
    init = "\n".join(
        f"    for (int i = 0; i < {state.member(target).size}; i += 1) {{\n        state->{target}[i] = parameters->{source}[i];\n    }}"
        for target, source in plan.starts_as
    )
    template, extra = _PATTERNS[plan.pattern]
    return Spec(parameters, state, kernels, extra, init, template)


def generate_c(vehicle_file: VehicleFile, observer: str, options=None, friction: str | None = None, offsets: str | None = None) -> CSource:
    """The C of ``observer`` on the vehicle of ``vehicle_file`` (its gains or the filter's default tuning).

    ``friction`` and ``offsets`` are the ``vestim estimate`` modes the C is to equal: only the
    ones it implements (:data:`EXPORTED_FRICTION`, :data:`EXPORTED_OFFSETS`; None means those).

    Raises :class:`~vestim.errors.InputError` for an estimator that does not export, a mode the C
    does not implement, a vehicle file the C cannot take (an ``[imu]`` table: the C takes
    accelerations at the CG; a ``[prefilter]``: its inputs as they come) or one whose values
    make a parameter that is not a finite number.
    """
    estimator = registry.get(observer)
    if estimator.export is None:
        raise InputError(f"cannot export estimator '{shown(observer)}' as C (exportable: {', '.join(exportable())})")
    check_modes(friction, offsets)
    if vehicle_file.imu is not None:
        raise InputError(f"{shown(vehicle_file.source)}: the [imu] table (accelerometer mounting) is not exported: the C takes accelerations at the CG")
    if vehicle_file.prefilter is not None:
        raise InputError(f"{shown(vehicle_file.source)}: the [prefilter] table (a low-pass on ax, ay, yaw rate) is not exported:"
                         " filter the C's inputs, and export without the table")
    if options is None:
        options = estimator.pick_options(*vehicle_file.options()) or estimator.defaults
    spec = _spec(estimator.export(vehicle_file.vehicle, options), vehicle_file.uncertainty or DEFAULT_UNCERTAINTY)
    parameters = _parameters(spec)
    for parameter in parameters:
        if not math.isfinite(parameter.value):
            raise InputError(f"{shown(vehicle_file.source)}: the exported parameter {parameter.name} [{parameter.description}] is {parameter.value},"
                             " not a finite number: a value of the vehicle file is out of range")  # fmt: skip
    nominal_mu = float(vehicle_file.vehicle.nominal_mu)
    identity = vehicle_identity(vehicle_file)
    body, tables = _kernel_functions(observer, spec)
    header = _header(observer, spec, identity, nominal_mu)
    source = _source(observer, spec, body, tables)
    readme = _readme(observer, identity, nominal_mu)
    files = {f"vestim_{observer}.h": header, f"vestim_{observer}.c": source, "README.md": readme}
    return CSource(observer, files, parameters, nominal_mu=nominal_mu)


def _kernel_functions(name: str, spec: Spec):
    emitter_tables = {}
    functions = []
    for suffix, (kernel, arguments) in spec.kernels.items():
        emitter = Emitter()
        emitter.tables = emitter_tables
        result = Translator(emitter).inline(kernel, arguments)
        kernel_name = getattr(kernel, "py_func", kernel)
        signature = KERNEL_SIGNATURE.format(function=f"vestim_{name}_{suffix}").replace("@NAME@", name)
        functions.append(
            f"/* {kernel_name.__module__}.{kernel_name.__name__} */\n{signature}\n{{\n"
            "    (void)parameters;\n    (void)state;\n    (void)previous;\n    (void)current;\n    (void)dt;\n"
            f"{emitter.text()}\n    return (int)({_returned_code(result)});\n}}\n"
        )
    return "\n".join(functions), emitter_tables


def _returned_code(result) -> str:
    """The one number a kernel returns (its flags), arrays it returns being updated in place."""
    if isinstance(result, Scalar):
        return result.code
    numbers = [item for item in (result.items if isinstance(result, Pack) else ()) if isinstance(item, Scalar)]
    if len(numbers) != 1:
        raise ValueError("an exported kernel must return one number (its flags)")
    return numbers[0].code


def _header(name: str, spec: Spec, identity: str, nominal_mu: float) -> str:
    guard = f"VESTIM_{name.upper()}_H"
    fields = ", ".join(MEASUREMENT_FIELDS)
    statuses = "\n".join(f"#define VESTIM_STATUS_{label.upper().replace('-', '_')} {flag}" for flag, label in FLAG_LABELS)
    return f"""\
/* vestim {VERSION}: the {name.upper()} as C99, generated from vestim's kernels for {identity}.
 * Do not edit: run `vestim export c` again.  See README.md beside this file.
 * {exported_behaviour(nominal_mu)}. */
#ifndef {guard}
#define {guard}

/* The friction the vehicle's tyre curves describe: the mu_* inputs where the road friction is not measured. */
#define VESTIM_{name.upper()}_NOMINAL_MU {nominal_mu!r}

#ifndef VESTIM_COMMON_TYPES
#define VESTIM_COMMON_TYPES
#define VESTIM_MEASUREMENT_SIZE {MEASUREMENT_SIZE}
/* One sample of the sensors (ISO 8855, SI: m/s^2, rad/s, rad) and the road friction per wheel. */
typedef struct {{ double {fields}; }} vestim_measurement;
/* An estimate: vx, vy [m/s], yaw rate [rad/s], sideslip beta = atan2(vy, vx) [rad], and one standard deviation of each. */
typedef struct {{ double vx, vy, yaw_rate, beta, vx_std, vy_std, yaw_rate_std, beta_std; }} vestim_estimate;
/* Status of a step: 0 ok, else a bit set of what the guard did; VESTIM_STATUS_REJECTED: dt not > 0 or not
 * finite, the sample refused and the state unchanged. */
#define VESTIM_STATUS_OK 0
{statuses}
#define VESTIM_STATUS_REJECTED ({STATUS_REJECTED})
#endif

typedef struct {{
{spec.parameters.declarations()}
}} vestim_{name}_parameters;

/* The parameters of the vehicle file this code was generated from. */
extern const vestim_{name}_parameters vestim_{name}_default_parameters;

/* The estimator's state: owned by the caller, no pointers inside (copy it to save it). */
typedef struct {{
    vestim_{name}_parameters parameters;  /* a copy: tune by writing here between steps */
{spec.state.declarations()}
    {spec.extra_state}
}} vestim_{name}_state;

/* Start the estimator with `parameters` (copied); `initial`: NULL (from the first sample) or vx, vy, yaw_rate. */
void vestim_{name}_init(vestim_{name}_state *state, const vestim_{name}_parameters *parameters, const double *initial);
/* Take one sample, dt [s] after the previous accepted one (ignored on the first); writes the estimate, returns the status. */
int vestim_{name}_step(vestim_{name}_state *state, const vestim_measurement *measurement, double dt, vestim_estimate *estimate);

#endif
"""


def _source(name: str, spec: Spec, body: str, tables: dict) -> str:
    table_text = "".join(f"static const double {table}[{len(values)}] = {{{', '.join(values)}}};\n" for table, values in tables.items())
    helpers = "" if "vestim_max(" not in body and "vestim_min(" not in body else templates.HELPERS
    pack = "\n".join(f"    row[{index}] = measurement->{field};" for index, field in enumerate(MEASUREMENT_FIELDS))
    substitutions = {"@NAME@": name, "@M_OMEGA@": str(M_OMEGA), "@M_YAW_RATE@": str(M_YAW_RATE), "@WHEEL_RADIUS@": str(WHEEL_RADIUS),
                     "@INIT@": spec.init, "@PACK@": pack, "@X@": "x"}  # fmt: skip
    wrapper = templates.COMMON + "\n" + spec.step
    for key, value in substitutions.items():
        wrapper = wrapper.replace(key, value)
    return f"""\
/* vestim {VERSION}: the {name.upper()} as C99, generated from vestim's kernels.  Do not edit. */
#include "vestim_{name}.h"

#include <float.h>
#include <math.h>
#include <string.h>

const vestim_{name}_parameters vestim_{name}_default_parameters = {spec.parameters.initializer()};

{table_text}
{helpers}
{body}
{wrapper}"""


def _parameters(spec: Spec) -> tuple:
    entries = []
    for member in spec.parameters.members:
        for index, ((name, unit), value) in enumerate(zip(entry_names(member.name, member.shape), member.values)):
            entries.append(Parameter(name, member.name, index, value, unit))
    return tuple(entries)


def _readme(name: str, identity: str, nominal_mu: float) -> str:
    return f"""\
# vestim {name.upper()} in C99

Generated by vestim {VERSION} (`vestim export c`) for {identity}.

**What it equals:** {exported_behaviour(nominal_mu)}. The C does not estimate the road friction
or the sensor offsets (`vestim estimate`'s default for a log without `mu_*` columns is
`--friction estimate`: run it with `--friction known` to compare). Where the friction is not
measured, pass `VESTIM_{name.upper()}_NOMINAL_MU` ({nominal_mu!r}) in `mu_fl` .. `mu_rr`, as
`vestim estimate` does.

`vestim_{name}.h` and `vestim_{name}.c` are plain C99: no dynamic memory, no globals but the
`const` default parameters, no I/O. Compile with the caller's code, e.g.

    cc -std=c99 -O2 -ffp-contract=off -c vestim_{name}.c

and link with `-lm`. Call `vestim_{name}_init(&state, &vestim_{name}_default_parameters, NULL)`
once, then `vestim_{name}_step(&state, &measurement, dt, &estimate)` at every sample: `dt` is the
time [s] since the previous accepted sample. The status it returns has the meaning of the
Python status labels (`VESTIM_STATUS_*` in the header); `VESTIM_STATUS_REJECTED` means dt was
not positive and finite, and the state is unchanged.

Without floating-point contraction (`-ffp-contract=off`, the default of `-std=c99`) the
estimates equal vestim's own bit for bit. The arithmetic was translated from vestim's kernels,
not typed by hand: see docs/deploy.md in vestim.
"""
