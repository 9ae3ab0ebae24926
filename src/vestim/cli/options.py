"""How the command line's option values become the jobs' typed arguments, with one-line errors."""

from __future__ import annotations

import math
from pathlib import Path

import click

from vestim.analysis.cluster import MAX_WORKERS_PER_CORE
from vestim.errors import InputError, shown
from vestim.estimators import estimators, names
from vestim.estimators.smo import NAME as SMO_NAME


def estimator_choice() -> click.Choice:
    """The registered estimators' names, as ``--observer`` takes them."""
    return click.Choice(list(names("estimator")))


#: The ``--observer`` help: each registered estimator in one line.
ESTIMATOR_HELP = "; ".join(f"{estimator.name}: {estimator.summary}" for estimator in estimators("estimator")) + "."


def observer_option(help_text: str = "Estimator."):
    """``--observer``: a registered estimator's name (default the paper's SMO); the help lists them."""
    return click.option("--observer", type=estimator_choice(), default=SMO_NAME, show_default=True, help=f"{help_text} {ESTIMATOR_HELP}")


def sensors_option(help_text: str):
    """``--sensors esp|FILE``, given to the command as a sensor model (or None)."""
    return click.option("--sensors", "sensors", default=None, metavar="FILE|esp", callback=sensor_model, help=help_text)


def friction_option(default_text: str):
    """``--friction known|estimate``: the friction the estimators are told, or estimated online (None: the command's default)."""
    from vestim.estimators.friction import FRICTION_MODES

    return click.option(
        "--friction", "friction", type=click.Choice(FRICTION_MODES), default=None,
        help="known: the estimators use the friction they are told (a log's mu_* columns, the scenario's, else the vehicle's nominal); "
             f"estimate: they estimate it online from there (docs/friction.md; the vehicle file's [friction] table) [default: {default_text}].",
    )  # fmt: skip


def columns_option(help_text: str = "Column map (TOML) for a log not in vestim's schema (names, units, signs, steering ratio)."):
    """``--columns FILE``: a column map's path, as ``columns_path``."""
    return click.option("--columns", "columns_path", type=click.Path(path_type=Path), default=None, help=help_text)


def three_numbers(text: str, option: str, meaning: str) -> tuple[float, float, float]:
    """``"a,b,c"`` as three finite floats; an :class:`InputError` naming ``option`` otherwise."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(map(math.isfinite, values)):
        raise InputError(f"{option} must be three numbers {meaning}, got {shown(repr(text))}")
    return values


#: Largest |vx|, |vy| [m/s] and |yaw rate| [rad/s] of an initial state ``--init`` takes: beyond any road vehicle's.
MAX_INITIAL_STATE = (150.0, 150.0, 10.0)
#: The initial state's components, as a message names them.
INITIAL_STATE_NAMES = (("vx", "m/s"), ("vy", "m/s"), ("yaw rate", "rad/s"))


def initial_state(context, parameter, text):
    """``--init VX,VY,R``: the initial estimate, or None; each within :data:`MAX_INITIAL_STATE`."""
    if text is None:
        return None
    values = three_numbers(text, "--init", "vx,vy,r (m/s, m/s, rad/s)")
    for value, limit, (name, unit) in zip(values, MAX_INITIAL_STATE, INITIAL_STATE_NAMES):
        if abs(value) > limit:
            raise InputError(f"--init: {name} = {value:g} {unit} is not a vehicle's (|{name}| <= {limit:g} {unit})")
    return values


class PlantStep(click.ParamType):
    """``--dt``: a plant step [s], a finite number > 0 (the scenario's length bounds it further: :func:`vestim.simulation.scenarios.check_plant_step`)."""

    name = "SECONDS"

    def convert(self, value, parameter, context):
        try:
            step = float(value)
        except (TypeError, ValueError):
            self.fail(f"{shown(repr(value))} is not a number of seconds", parameter, context)
        if not (math.isfinite(step) and step > 0.0):
            self.fail(f"the plant step must be a finite number of seconds > 0, got {shown(repr(value))}", parameter, context)
        return step


#: The ``--dt`` type of every command that simulates.
PLANT_STEP = PlantStep()


def plant_step_option(help_text: str, default: float | None = None):
    """``--dt SECONDS``: the plant step (:data:`PLANT_STEP`), ``default`` shown when given."""
    return click.option("--dt", type=PLANT_STEP, default=default, show_default=default is not None, help=help_text)


def workers_option(help_text: str = "Local worker processes."):
    """``--workers N``: 1 .. :func:`vestim.analysis.cluster.max_workers` (checked where the scheduler is known: with one, the bound is another)."""
    return click.option("--workers", type=click.IntRange(1), default=2, show_default=True, help=f"{help_text} At most {MAX_WORKERS_PER_CORE} per core.")


def initial_state_or_source(context, parameter, text):
    """``--init log|scenario|VX,VY,R`` (compare): where every estimator starts."""
    return text if text in ("log", "scenario") else initial_state(context, parameter, text)


def three_gains(context, parameter, text):
    """``--gains K_VX,K_VY,K_R``."""
    return None if text is None else three_numbers(text, "--gains", "k_vx,k_vy,k_r")


def sensor_model(context, parameter, spec):
    """``--sensors esp|FILE``: the sensor model (:func:`vestim.simulation.sensors.load_sensors`)."""
    from vestim.simulation.sensors import load_sensors

    return None if spec is None else load_sensors(spec)


def spread_file(path: Path | None):
    """``--spread FILE``: the spread (None: the default)."""
    from vestim.analysis.spread import load_spread

    return None if path is None else load_spread(path)


def progress_bar(*columns):
    """A transient rich progress bar on stderr, shown only when stderr is a terminal.

    Piped or logged, a bar has nothing to show and would leave an empty line before a
    one-line error.
    """
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    return Progress(*columns, transient=True, console=console, disable=not console.is_terminal)


def mode_option(flag: str, modes, default: str, text: str):
    """``flag`` taking one of ``modes`` (default ``default``, shown), with the help ``text``."""
    return click.option(flag, type=click.Choice(modes), default=default, show_default=True, help=text)


def checks_option():
    """``--checks strict|warn|off``: what the log's consistency checks do."""
    from vestim.io.log_checks import CHECK_MODES, DEFAULT_CHECKS

    return mode_option(
        "--checks", CHECK_MODES, DEFAULT_CHECKS,
        "Consistency checks of the log against the vehicle: strict refuses every disagreement; warn refuses unit and sign "
        "mistakes and warns (one line) about the rest (a wheel radius a few percent off, an ax bias); off checks nothing.",
    )  # fmt: skip


def report_option():
    """``--report``: also write the job's HTML report (see `vestim report`)."""
    return click.option("--report", "report", is_flag=True, help="Also write report.html: an interactive, self-contained HTML report of the job (see vestim report).")


def command_line() -> str | None:
    """The command line being run, as the manifests record it (set by :func:`vestim.cli.main.main`)."""
    context = click.get_current_context(silent=True)
    root = None if context is None else context.find_root()
    return getattr(root, "obj", None) if isinstance(getattr(root, "obj", None), str) else None


def trials_option(what: str, minimum: int = 1):
    """``--trials N`` (N >= ``minimum``): the tuning's trials per estimator settings (:data:`vestim.analysis.tune.DEFAULT_TRIALS` by default)."""
    from vestim.analysis.tune import DEFAULT_TRIALS

    return click.option(
        "--trials", type=click.IntRange(min=minimum), default=DEFAULT_TRIALS, show_default=True,
        help=f"Trials of the tuning's search ({what}).",
    )  # fmt: skip


def offsets_option():
    """``--offsets off|estimate``: the sensor offsets (ax, ay, yaw rate, steer) not estimated, or estimated online and removed."""
    from vestim.estimators.offsets import OFFSET_MODES, OFFSETS_OFF

    return mode_option(
        "--offsets", OFFSET_MODES, OFFSETS_OFF,
        "estimate: learn the ax, ay, yaw-rate biases and the steering offset online where the drive makes them observable, and "
        "remove them before the estimator (docs/real-data.md; the vehicle file's [offsets] table).",
    )  # fmt: skip


def safety_net_option():
    """``--safety-net on|off``: the safety net after the estimator (vestim.estimators.safety_net), or the estimator's estimate as it is."""
    from vestim.estimators.safety_net import SAFETY_NET_DEFAULT, SAFETY_NET_MODES

    return mode_option(
        "--safety-net", SAFETY_NET_MODES, SAFETY_NET_DEFAULT,
        "on: after the estimator, vx follows the wheel speeds where the car rolls freely (the vx_source column) and vy goes "
        "towards 0 where the kinematics contradict the model (vy_weight; docs/generalization.md); off: the estimator's estimate as it is.",
    )  # fmt: skip
