"""The study jobs: `vestim compare`, `sweep`, `stability` and `reliability`."""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path

import pandas as pd

from vestim.analysis.compare import log_data, plot_comparison, run_comparison, scenario_data
from vestim.analysis.reliability import STUDY_STEP, TABLE_COLUMNS, run_study, to_markdown
from vestim.analysis.stability import Envelope, analyse_stability, load_envelope, report_text
from vestim.analysis.sweep import REPLAY_SEED, SWEEP_STEP, replay_with_seed, run_sweep
from vestim.constants import COARSE_STEP
from vestim.errors import InputError
from vestim.estimators import get
from vestim.estimators.friction import FRICTION_ESTIMATE_MODE, FRICTION_MODES, adaptation_for, check_friction_mode
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.io.columns import load_column_map
from vestim.io.files import write_json, write_table, write_text
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.estimators.offsets import OFFSETS_OFF, remove_offsets
from vestim.jobs.common import RUNS_DIR, friction_choice, offset_tracking, offsets_summary, output_set, record_output, recorded_warnings, scenario_vehicle_file, vehicle_and_gains, vehicle_file_or_default
from vestim.physics.params import load_vehicle_file
from vestim.io.manifest import JOB_COMPARE, JOB_RELIABILITY, JOB_SWEEP, MANIFEST_NAME
from vestim.pipeline.outputs import refuse_overwriting_inputs
from vestim.pipeline.sources import load_log
from vestim.plots import plot_stability_region
from vestim.simulation.scenario_files import get_scenario
from vestim.simulation.scenarios import SCENARIOS


#: What stands for the seed at the end of a sweep's replay command (:func:`replay_command`).
#: The files of the study jobs' output folders the manifests list: role -> name.
COMPARE_FILES = {"comparison": "comparison.csv", "estimates": "estimates.parquet"}
SWEEP_FILES = {"runs": "runs.parquet", "summary": "summary.json"}
RELIABILITY_FILES = {"reliability": "reliability.csv"}


def replay_command(
    scenario: str, spread_path: Path | None = None, observer: str = SMO_NAME, vehicle_path: Path | None = None, dt: float | None = None, friction: str | None = None
) -> str:  # fmt: skip
    """The command that replays one run of a sweep alone, ending in :data:`REPLAY_SEED` to fill in (:func:`replay_with_seed`).

    Each path is quoted for a POSIX shell, so a path with spaces, braces or quotes replays as it is.
    """
    parts = ["vestim run", shlex.quote(str(scenario))]
    for option, value in (("--spread", spread_path), ("--vehicle", vehicle_path), ("--dt", dt), ("--friction", friction)):
        if value is not None:
            parts.append(f"{option} {shlex.quote(str(value))}")
    if observer != SMO_NAME:
        parts.append(f"--observer {observer}")
    return " ".join(parts) + f" --seed {REPLAY_SEED}"


def compare_and_write(
    source: str,
    vehicle_path: Path | None = None,
    sensors=None,
    out_dir: Path | None = None,
    columns_path: Path | None = None,
    dt: float = COARSE_STEP,
    initial="log",
    report: bool = False,
    command: str | None = None,
    checks: str = DEFAULT_CHECKS,
    friction: str | None = None,
    offsets: str = OFFSETS_OFF,
) -> str:
    """Run every estimator on a scenario or a log; write comparison.csv/.md, estimates.parquet, figures and the manifest.

    ``source`` is a scenario name, a scenario file (``.toml``) or a log; ``initial`` is
    ``"log"`` (each from the first sample), ``"scenario"`` (the scenario's observer state)
    or an initial state (vx, vy, yaw rate).  ``report`` adds ``report.html``; ``command``
    is the command line the manifest records.  ``friction`` (``known`` or ``estimate``) runs
    the estimators with that friction only; by default with both (``smo`` and ``smo+mu`` ...).
    ``offsets`` ``estimate``: the sensor offsets are learnt and removed before every estimator.
    """
    with recorded_warnings() as said:  # the manifest keeps what was warned about
        if source in SCENARIOS or source.endswith(".toml"):
            scenario = get_scenario(source)
            vehicle_file, gains = vehicle_and_gains(scenario, vehicle_path)
            data = scenario_data(scenario, vehicle_file.vehicle, gains, sensors, dt=dt, initial=initial, tuning=vehicle_file.filter_tuning)
            name = scenario.name + ("" if sensors is None else f"-{sensors.name}")
            truth_label = "truth"
        else:
            if vehicle_path is None:
                raise InputError(f"'{source}' is not a scenario ({', '.join(SCENARIOS)}); comparing on a log needs a vehicle file")
            vehicle_file = load_vehicle_file(vehicle_path)
            log = load_log(source, None if columns_path is None else load_column_map(columns_path), vehicle_file.vehicle, vehicle_file.imu,
                           speed_radius=vehicle_file.speed_radius)  # fmt: skip
            gains = vehicle_file.observer_gains
            data = log_data(log, vehicle_file.vehicle, vehicle_file.options(), sensors, initial=initial, checks=checks, prefilter=vehicle_file.prefilter)
            name = Path(source).stem
            truth_label = "reference"
        tracking = offset_tracking(offsets, vehicle_file)
        removed = remove_offsets(data.vehicle, tracking, data.times, data.measurements)
        modes = FRICTION_MODES if friction is None else (check_friction_mode(friction),)
        data = dataclasses.replace(data, friction=modes, adaptation=adaptation_for(FRICTION_ESTIMATE_MODE, vehicle_file.friction))
        comparison = run_comparison(data)
    out_dir = RUNS_DIR / f"compare-{name}" if out_dir is None else Path(out_dir)
    source_file = None if source in SCENARIOS else Path(source)
    refuse_overwriting_inputs([out_dir / name for name in (*COMPARE_FILES.values(), MANIFEST_NAME)], [source_file, vehicle_path, columns_path])
    settings = dict(
        source=source, sensors=None if sensors is None else sensors.name, columns=columns_path, dt=dt,
        initial=initial if isinstance(initial, str) else list(initial), t_from=data.t_from, truth_label=truth_label, friction=list(modes), offsets=offsets,
        warnings=said,
    )  # fmt: skip
    with output_set(out_dir):
        write_table(out_dir / "comparison.csv", comparison.to_pandas())
        write_text(out_dir / "comparison.md", comparison.to_markdown())
        write_table(out_dir / "estimates.parquet", comparison.side_by_side())
        plot_comparison(comparison, out_dir)
        reported = record_output(out_dir, JOB_COMPARE, COMPARE_FILES, vehicle_file, gains, settings, command=command, report=report)
    removed_line = offsets_summary(removed, "sensor offsets learnt online and removed before every estimator; at the end: ") + ("" if removed is None else "\n")
    return f"{data.label}: errors over t >= {data.t_from:g} s\n{removed_line}{comparison.to_markdown()}files in {out_dir}{reported}"


def sweep_and_write(
    scenario_name: str,
    runs: int,
    spread=None,
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    out_dir: Path | None = None,
    resume: bool = False,
    vehicle_path: Path | None = None,
    dt: float | None = None,
    observer: str = SMO_NAME,
    progress=None,
    spread_path: Path | None = None,
    report: bool = False,
    command: str | None = None,
    friction: str | None = None,
) -> str:
    """Run a Monte Carlo sweep; return a summary with the worst runs and how to replay them.

    ``spread`` is a :class:`~vestim.analysis.spread.Spread` (None: the default spread);
    ``spread_path``, the file it came from, only appears in the replay commands.  ``report``
    adds ``report.html``; ``command`` is the command line the manifest records; ``friction``
    (``known`` or ``estimate``, default the scenario's) what the estimator does with the friction.
    """
    scenario = get_scenario(scenario_name)
    vehicle_file, gains = vehicle_and_gains(scenario, vehicle_path)
    mode, adaptation = friction_choice(friction, scenario, vehicle_file, get(observer, "estimator"))
    out_dir = RUNS_DIR / f"sweep-{scenario.name}" if out_dir is None else Path(out_dir)
    result = run_sweep(
        scenario.name, runs, out_dir, vehicle_file.vehicle, gains, spread, seed, workers, scheduler, resume,
        SWEEP_STEP if dt is None else dt, observer, progress, adaptation, vehicle_file.filter_tuning,
    )  # fmt: skip
    summary = result.summary
    p = summary["percentiles"]
    lines = [
        f"{scenario.name}: {summary['runs']} runs ({result.computed} computed now, {summary['failed']} failed) in {result.wall_time:.1f} s"
        + (f" ({result.computed / result.wall_time:.2f} runs/s)" if result.computed else ""),
        "RMSE percentiles 50/90/99: " + "; ".join(
            f"{state} {p[f'rmse_{state}']['p50']:.4g} / {p[f'rmse_{state}']['p90']:.4g} / {p[f'rmse_{state}']['p99']:.4g}"
            for state in ("vx", "vy", "yaw_rate") if p[f"rmse_{state}"]["p50"] is not None
        ),
        "worst runs (vy RMSE), replay one with the command shown:",
    ]
    replay = replay_command(scenario.name, spread_path, observer, vehicle_path, dt, None if mode == scenario.friction else mode)
    for worst in summary["worst_runs"]:
        lines.append(f"  run {worst['run']}: vy RMSE {worst['rmse_vy']:.4g} m/s  ->  {replay_with_seed(replay, int(worst['seed']))}")
    settings = dict(scenario=scenario.name, runs=runs, seed=seed, observer=observer, dt=summary["dt"], spread=summary["spread"], replay=replay, friction=mode)
    reported = record_output(out_dir, JOB_SWEEP, SWEEP_FILES, vehicle_file, gains, settings, command=command, report=report)
    lines.append(f"files in {out_dir}{reported}")
    return "\n".join(lines)


def stability_and_write(
    vehicle_path: Path | None = None,
    gains: tuple[float, float, float] | None = None,
    envelope_path: Path | None = None,
    json_path: Path | None = None,
    plot_path: Path | None = None,
    trials: int = 200,
) -> str:
    """Run the stability analysis; write the JSON and the figure if asked; return the report text.

    ``gains`` (k_vx, k_vy, k_r) replace the vehicle file's (or the default) gains.
    """
    vehicle_file = vehicle_file_or_default(vehicle_path)
    observer_gains = vehicle_file.observer_gains
    if gains is not None:
        observer_gains = observer_gains.replace(k_vx=gains[0], k_vy=gains[1], k_r=gains[2])
    envelope = Envelope() if envelope_path is None else load_envelope(envelope_path)
    report = analyse_stability(
        vehicle_file.vehicle, observer_gains, envelope, trials=trials, region=plot_path is not None or json_path is not None, friction=vehicle_file.friction
    )  # fmt: skip
    if json_path is not None:
        write_json(json_path, report.to_json())
    if plot_path is not None:
        plot_stability_region(report.certified_region, envelope, plot_path)
    return report_text(report)


def reliability_and_write(out_dir: Path | None = None, names=None, vehicle_path: Path | None = None, dt: float | None = None, progress=None,
                          report: bool = False, command: str | None = None, friction: str | None = None) -> str:  # fmt: skip
    """Run the fault and edge-scenario study; write reliability.csv, reliability.md and the manifest (and the report); return the table.

    ``friction``: ``known`` or ``estimate`` (default: each case's scenario's, ``known`` for all of today's).
    """
    vehicle_file = scenario_vehicle_file(vehicle_path)
    vehicle = None if vehicle_path is None else vehicle_file.vehicle
    if friction is not None:
        check_friction_mode(friction)
    rows = run_study(names, vehicle, STUDY_STEP if dt is None else dt, progress, friction, vehicle_file.friction)
    out_dir = RUNS_DIR / "reliability" if out_dir is None else Path(out_dir)
    table = to_markdown(rows)
    write_table(out_dir / "reliability.csv", pd.DataFrame(rows, columns=list(TABLE_COLUMNS)))
    write_text(out_dir / "reliability.md", table)
    settings = dict(cases=None if names is None else list(names), dt=STUDY_STEP if dt is None else dt, friction=friction)
    reported = record_output(out_dir, JOB_RELIABILITY, RELIABILITY_FILES, vehicle_file, vehicle_file.gains, settings, command=command, report=report)
    return f"{table}files in {out_dir}{reported}"


__all__ = ["compare_and_write", "sweep_and_write", "stability_and_write", "reliability_and_write"]
