"""``vestim fit-tyre``, ``tune`` and ``validate``: a real drive's tyres fitted, the estimators tuned on it, and every estimator scored on it."""

from __future__ import annotations

from pathlib import Path

import click

from vestim.cli.options import checks_option, columns_option, command_line, friction_option, observer_option, offsets_option, progress_bar, report_option, trials_option


@click.command("fit-tyre")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Vehicle file (TOML): mass and geometry, starting curves.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Fitted vehicle file [default: LOG stem + _fitted.toml].")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Figure of force against slip with the fitted curves (PNG).")
@columns_option()
@click.option("--until", type=float, default=None, help="Fit only on samples with t < UNTIL [s] [default: all].")
def fit_tyre_command(log, vehicle_path, out_path, plot_path, columns_path, until):
    """Identify the lateral Magic Formula curves (front, rear) from a drive with a velocity reference.

    Axle forces from ay and the yaw acceleration, slip angles from the reference vx, vy;
    robust least squares; also the yaw inertia and CG position where the data determine them.

    \b
    Example:
      vestim fit-tyre ../shared/datasets/stanford-20140222 --vehicle examples/vehicles/stanford_base.toml \\
          --columns examples/columns/stanford_filtered.toml --until 300 --out fitted.toml --plot fit.png
    """
    from vestim.jobs.logs import fit_tyre_and_write

    click.echo(fit_tyre_and_write(log, vehicle_path, out_path, plot_path, columns_path, until))


@click.command("calibrate")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Vehicle file (TOML): its wheel radius, tracks and [imu] position.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The vehicle file written with the measured [imu] roll, pitch, yaw.")
@columns_option()
def calibrate_command(log, vehicle_path, out_path, columns_path):
    """Measure the IMU's mounting (roll, pitch, yaw) and the wheel speeds' delay from the drive itself.

    Gravity at rest and at steady speed gives roll and pitch; braking and accelerating give the
    yaw (ay against the wheel speed times the yaw rate, ax against the wheel speed's rate of
    change); the wheels' yaw rate against the gyro's gives the wheel speeds' delay. Each with
    its one-sigma uncertainty; the vehicle file is written with [imu] (docs/logs.md, "An IMU
    that is not aligned"). The delay is printed: it belongs in the column map.

    \b
    Example:
      vestim calibrate examples/can/drive.log --vehicle examples/vehicles/commonroad_vehicle2.toml \\
          --columns examples/columns/can_dbc.toml --out calibrated.toml
    """
    from vestim.jobs.logs import calibrate_and_write

    click.echo(calibrate_and_write(log, vehicle_path, out_path, columns_path))


@click.command("calibrate-uncertainty")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Vehicle file (TOML) whose [uncertainty] is calibrated.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The vehicle file written with the calibrated scales.")
@columns_option()
@observer_option()
@click.option("--until", type=float, default=None, help="Calibrate only on samples with t < UNTIL [s] [default: all].")
def calibrate_uncertainty_command(log, vehicle_path, out_path, columns_path, observer, until):
    """Scale the vx_std, vy_std intervals so that they cover what they say on a drive with a reference.

    Split conformal prediction: the estimator runs as vestim estimate runs it, and the scales of
    the vehicle file's [uncertainty] table become those under which the 95% interval (+-1.96 std)
    covers 95% of the errors on t < UNTIL, at least 50 s of it with a reference (docs/uncertainty.md).

    \b
    Example:
      vestim calibrate-uncertainty ../shared/datasets/stanford-20140222 --vehicle examples/vehicles/stanford_base.toml \\
          --columns examples/columns/stanford.toml --until 300 --observer ekf --out calibrated.toml
    """
    from vestim.jobs.logs import calibrate_uncertainty_and_write

    click.echo(calibrate_uncertainty_and_write(log, vehicle_path, out_path, columns_path, observer, until))


@click.command("validate")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Base vehicle file (TOML).")
@click.option("--split", type=float, required=True, help="Fit on t < SPLIT, score on t >= SPLIT [s].")
@columns_option()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Output folder [default: runs/validate-LOG].")
@report_option()
@checks_option()
@friction_option("known (docs/generalization.md: estimated, it made vy worse on cars it was not chosen on)")
@trials_option("0: no tuning, the fitted file's settings only", minimum=0)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the tuning's sampler.")
@offsets_option()
def validate_command(log, vehicle_path, split, columns_path, out_dir, report, checks, friction, trials, seed, offsets):
    """Fit the tyres and tune the estimators on the first part of a drive, score every estimator on the rest.

    \b
    Example (the Stanford protocol: fit on the first 150 s, score on the last 150 s):
      vestim validate ../shared/datasets/stanford-20140222 --vehicle examples/vehicles/stanford_base.toml \\
          --columns examples/columns/stanford_filtered.toml --split 300 --out runs/stanford --report
      (add --friction known to score them with the vehicle's nominal friction instead)
    """
    from vestim.jobs.logs import validate_and_write

    click.echo(validate_and_write(log, vehicle_path, split, out_dir, columns_path, report, command_line(), checks, friction, trials, seed, _trial_progress, offsets))


def _trial_progress():
    """A progress bar over the tuning's trials: (bar, progress(done, total))."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

    bar = progress_bar(TextColumn("tune"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    task = bar.add_task("trials", total=None)
    return bar, lambda done, total: bar.update(task, completed=done, total=total)


@click.command("tune")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Vehicle file (TOML), e.g. from vestim fit-tyre.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Tuned vehicle file (TOML).")
@columns_option()
@click.option("--until", type=float, default=None, help="Tune only on samples with t < UNTIL [s] [default: all].")
@trials_option("per estimator settings: the SMO's, the Kalman filters'")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the sampler: the same log and seed give the same settings.")
@friction_option("known (docs/generalization.md: estimated, it made vy worse on cars it was not chosen on)")
@checks_option()
@offsets_option()
def tune_command(log, vehicle_path, out_path, columns_path, until, trials, seed, friction, checks, offsets):
    """Choose the SMO's gains and the Kalman filters' noise on a drive with a velocity reference.

    Optuna's seeded TPE search with pruning, scored by sideslip and vx RMSE on t < UNTIL;
    writes the vehicle file with its [observer] and [filter] tables chosen.

    \b
    Example (the Stanford drive: fit the tyres, then tune on the same part):
      vestim fit-tyre ../shared/datasets/stanford-20140222 --vehicle examples/vehicles/stanford_base.toml \\
          --columns examples/columns/stanford.toml --until 300 --out fitted.toml
      vestim tune ../shared/datasets/stanford-20140222 --vehicle fitted.toml \\
          --columns examples/columns/stanford.toml --until 300 --out tuned.toml
    """
    from vestim.jobs.logs import tune_and_write

    click.echo(tune_and_write(log, vehicle_path, out_path, columns_path, until, trials, seed, friction, _trial_progress, checks, offsets))
