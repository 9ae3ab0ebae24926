"""The ``vestim`` subcommands: each parses its options, calls one job (:mod:`vestim.jobs`), prints its summary."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from vestim.cli.options import (
    checks_option, columns_option, command_line, friction_option, initial_state, initial_state_or_source, observer_option, offsets_option, plant_step_option, report_option,
    sensors_option, spread_file, progress_bar, three_gains, safety_net_option, workers_option,
)  # fmt: skip
from vestim.constants import COARSE_STEP

#: Runs expected to take longer than this [plant steps] show a progress bar (about 2 s).
PROGRESS_MIN_STEPS = 400_000


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="vestim")
def cli():
    """vestim: vehicle state estimation (vx, vy, yaw rate) from ESP sensors.

    \b
    Example:
      vestim run paper          # the paper's simulation study, files in runs/paper
      vestim scenarios          # what can be run
      vestim vehicle > car.toml # a vehicle file to edit
    """


@cli.command("scenarios")
def scenarios_command():
    """List the scenarios, one line each.

    \b
    Example:
      vestim scenarios
    """
    from vestim.simulation.scenarios import SCENARIOS

    width = max(len(name) for name in SCENARIOS)
    for scenario in SCENARIOS.values():
        click.echo(f"{scenario.name:<{width}}  {scenario.summary}")


@cli.command("vehicle")
def vehicle_command():
    """Print the default vehicle file (a valid file to copy and edit).

    \b
    Example:
      vestim vehicle > my_car.toml
      vestim run paper --vehicle my_car.toml
    """
    from vestim.physics.params import default_vehicle_text

    click.echo(default_vehicle_text(), nl=False)


@cli.command("examples")
@click.argument("out_dir", type=click.Path(path_type=Path))
def examples_command(out_dir):
    """Copy the example vehicle files, column maps and scenario file the package ships into OUT_DIR.

    OUT_DIR gets vehicles/, columns/ and scenarios/; a file that exists is never replaced (one
    line, exit code 2, nothing written).

    \b
    Example:
      vestim examples examples
      vestim estimate drive.csv --vehicle examples/vehicles/stanford_base.toml --columns examples/columns/stanford.toml
    """
    from vestim.jobs.examples import copy_examples

    written = copy_examples(out_dir)
    click.echo(f"{len(written)} example files in {out_dir}")


@cli.command("run")
@click.argument("scenario")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder [default: runs/SCENARIO].")
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None,
              help="Vehicle file (TOML) of the truth; its [observer] gains, if any, replace the scenario's.")
@plant_step_option("Plant step [s], RK4 [default: 5e-6, the paper's].")
@click.option("--observer-rate", type=float, default=None,
              help="Run the observer at this sensor rate [Hz], samples held in between [default: every plant step].")
@click.option("--no-plots", is_flag=True, help="Do not write the figures.")
@observer_option("Estimator: the paper's SMO runs at the plant step (or --observer-rate), the others on the 1 kHz sensors.")
@sensors_option("Sensor model for the estimator's inputs: 'esp' or a sensor file (TOML) [default: ideal sensors at the plant step].")
@click.option("--seed", type=click.IntRange(0), default=None, help="Replay one sweep run: its seed (see vestim sweep).")
@click.option("--spread", "spread_path", type=click.Path(path_type=Path), default=None,
              help="With --seed: the sweep's spread file [default: the default spread].")
@report_option()
@friction_option("the scenario's: known for the paper's, estimate for mu-step and wet")
@offsets_option()
def run_command(scenario, out_dir, vehicle_path, dt, observer_rate, no_plots, observer, sensors, seed, spread_path, report, friction, offsets):
    """Simulate SCENARIO with the truth plant and the sliding mode observer.

    SCENARIO is a name from `vestim scenarios` or a scenario file (*.toml, format in
    docs/scenarios.md).  Writes timeseries.csv (1 ms rows), metrics.json (errors for
    t >= 2 s) and the paper-style figures into the output folder.

    \b
    Examples:
      vestim run paper
      vestim run paper-mu --observer-rate 1000 --out runs/mu-1khz
      vestim run paper --vehicle my_car.toml --dt 1e-5 --no-plots
      vestim run paper --observer ukf --dt 1e-4
      vestim run paper --sensors esp --dt 1e-4                  # ESP-level noise on the 1 kHz sensors
      vestim run paper-mu --spread spread.toml --seed 1234567   # replay a sweep run
      vestim run locked-wheel --dt 1e-4                          # an edge scenario
      vestim run examples/scenarios/split_brake_turn.toml        # a scenario file
      vestim run paper --dt 1e-4 --report                        # and an interactive report.html
      vestim run paper-mu --friction estimate --dt 1e-4          # the observer estimates the friction
      vestim run mu-step --dt 1e-4                               # mu 1.0 -> 0.5 at 6 s, estimated
      vestim run paper --sensors biased.toml --offsets estimate  # sensor offsets learnt and removed
    """
    from vestim.estimators.offsets import OFFSETS_OFF
    from vestim.jobs.run import replay_and_write, run_and_write

    if seed is not None and offsets != OFFSETS_OFF:
        raise click.UsageError("--offsets estimate is not for a sweep run's replay (--seed)")
    if seed is not None:
        click.echo(replay_and_write(scenario, seed, spread_file(spread_path), out_dir, vehicle_path, dt, not no_plots, observer, report, command_line(), friction))
        return
    if spread_path is not None:
        raise click.UsageError("--spread replays a sweep run and needs --seed")

    def make_progress(total_steps):
        if total_steps < PROGRESS_MIN_STEPS:
            return None, None
        from rich.progress import BarColumn, TextColumn, TimeRemainingColumn

        bar = progress_bar(TextColumn(f"simulating {scenario}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), TimeRemainingColumn())
        task = bar.add_task("run", total=1.0)
        return bar, lambda fraction: bar.update(task, completed=fraction)

    summary = run_and_write(scenario, out_dir=out_dir, vehicle_path=vehicle_path, dt=dt,
                            observer_rate=observer_rate, plots=not no_plots, make_progress=make_progress, observer=observer,
                            sensors=sensors, report=report, command=command_line(), friction=friction, offsets=offsets)
    click.echo(summary)


@cli.command("estimate")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True)
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), required=True, help="Vehicle file (TOML).")
@click.option("--out", "out_path", type=click.Path(path_type=Path), default=None,
              help="Estimate file, .csv or .parquet [default: LOG stem + _estimate.csv next to LOG]; with several logs, "
                   "the output folder [default: runs/fleet].")
@columns_option()
@click.option("--init", "initial", default=None, metavar="VX,VY,R", callback=initial_state,
              help="Initial estimate [default: vx from the wheel speeds, vy = 0, r measured].")
@click.option("--metrics", "metrics_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write RMSE and max error against the log's reference vx, vy (JSON; one log).")
@click.option("--max-missing", type=click.FloatRange(0.0, 1.0), default=None,
              help="Largest fraction of samples that may miss a measurement [default: 0.2].")
@observer_option()
@sensors_option("Pass the log's signals through a sensor model first ('esp' or a sensor file).")
@report_option()
@workers_option("Several logs: local worker processes.")
@click.option("--scheduler", default=None, metavar="ADDRESS", help="Several logs: an existing dask scheduler, e.g. tcp://host:8786, instead of local workers.")
@click.option("--resume", is_flag=True, help="Several logs: skip the logs whose estimate is already in --out.")
@checks_option()
@friction_option("known (docs/generalization.md: estimated, it made vy worse on cars it was not chosen on)")
@offsets_option()
@safety_net_option()
@click.option("--max-beta-std", "max_beta_std", type=float, default=None, metavar="RAD",
              help="Status low-confidence where beta_std (one sigma of the sideslip) exceeds this [rad], e.g. 0.01 [default: none].")
def estimate_command(logs, vehicle_path, out_path, columns_path, initial, metrics_path, max_missing, observer, sensors, report, workers, scheduler, resume, checks, friction,
                     offsets, safety_net, max_beta_std):  # fmt: skip
    """Estimate vx, vy, yaw rate and sideslip of recorded drives (CSV, Parquet, MF4).

    LOG has vestim's columns (t, ax, ay, yaw_rate, omega_fl..rr, steer; optional
    mu_fl..rr and a reference vx, vy; SI, ISO 8855), or any layout with --columns.
    Writes t, vx_hat, vy_hat, yaw_rate_hat, beta_hat, their one-sigma uncertainty vx_std, vy_std,
    yaw_rate_std, beta_std (docs/uncertainty.md; the vehicle file's [uncertainty]), status, the safety net's vx_source
    (estimator, or wheels where the car rolls freely and the wheel speeds lead vx) and vy_weight
    (the share of the estimator's vy kept; both absent with --safety-net off), the friction used
    mu_hat_fl..rr and friction_status (known, adapting, frozen), with --offsets estimate the
    sensor offsets removed (ax_bias_hat, ay_bias_hat, yaw_rate_bias_hat, steer_offset_hat); beside it, its manifest
    (<stem>.manifest.json) and with --report an HTML report (<stem>.report.html).

    Several logs, a folder of logs (searched in its subfolders; a folder of .txt signals is
    one log) or a quoted glob make a fleet: the logs are estimated on dask workers into
    --out with their relative paths, with fleet.parquet and fleet.md (one row per log, the
    error of a log that failed).  Exit code 1 if a log failed.

    \b
    Examples:
      vestim estimate drive.csv --vehicle car.toml
      vestim estimate drive.mf4 --vehicle car.toml --columns can.toml --out est.parquet
      vestim estimate drive.parquet --vehicle car.toml --init 25,0,0 --metrics errors.json
      vestim estimate drive.csv --vehicle car.toml --observer ukf --report
      vestim estimate drive.csv --vehicle car.toml --friction estimate  # mu_* columns as a start only
      vestim estimate drive.csv --vehicle car.toml --offsets estimate  # sensor offsets learnt and removed
      vestim estimate drive.csv --vehicle car.toml --safety-net off  # the estimator's estimate as it is (as the exported C)
      vestim estimate drive.csv --vehicle car.toml --max-beta-std 0.01  # status low-confidence where beta_std > 0.01 rad
      vestim estimate campaign/ --vehicle car.toml --out runs/campaign --workers 2
      vestim estimate 'campaign/**/*.parquet' --vehicle car.toml --out runs/campaign --resume
    """
    from vestim.jobs.fleet import estimate_logs

    def make_progress(total):
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

        bar = progress_bar(TextColumn("estimate"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        task = bar.add_task("logs", total=total)
        return bar, lambda done, count: bar.update(task, completed=done, total=count)

    summary, failed = estimate_logs(logs, vehicle_path, out_path, columns_path, initial, metrics_path, max_missing, observer, sensors,
                                    workers, scheduler, resume, report, command_line(), make_progress, checks, friction, offsets, safety_net, max_beta_std)  # fmt: skip
    click.echo(summary)
    if failed:
        sys.exit(1)


@cli.command("compare")
@click.argument("source", metavar="SCENARIO_OR_LOG")
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None,
              help="Vehicle file (TOML) [default for scenarios: the default vehicle; required for logs].")
@sensors_option("Sensor model: 'esp' (ESP-like noise) or a sensor file (TOML) [default: ideal sensors].")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder [default: runs/compare-NAME].")
@columns_option()
@plant_step_option("Plant step of a scenario [s]; sensors are sampled at 1 kHz.", default=COARSE_STEP)
@click.option("--init", "initial", default="log", metavar="log|scenario|VX,VY,R", callback=initial_state_or_source,
              help="Common initial state: from the first sample (default), the scenario's observer state, or given.")
@report_option()
@checks_option()
@friction_option("both: every estimator that can with the friction known and estimated (smo and smo+mu ...)")
@offsets_option()
def compare_command(source, vehicle_path, sensors, out_dir, columns_path, dt, initial, report, checks, friction, offsets):
    """Run every registered estimator and the references on the same data, side by side.

    Writes comparison.csv, comparison.md, estimates.parquet (every estimate, the truth and the
    inputs), estimates.png and errors.png (and report.html with --report).  Errors are over
    t >= 2 s for scenarios, over the whole log for logs (which need a reference vx, vy).

    \b
    Examples:
      vestim compare paper
      vestim compare paper --sensors esp --out runs/compare-noisy
      vestim compare paper --init scenario        # from the paper's initial error
      vestim compare drive.csv --vehicle car.toml --report
      vestim compare wet --friction estimate      # only with the friction estimated
    """
    from vestim.jobs.studies import compare_and_write

    click.echo(compare_and_write(source, vehicle_path, sensors, out_dir, columns_path, dt, initial, report, command_line(), checks, friction, offsets))


@cli.command("sweep")
@click.argument("scenario")
@click.option("--runs", type=click.IntRange(1), required=True, help="Number of runs.")
@click.option("--spread", "spread_path", type=click.Path(path_type=Path), default=None,
              help="Spread file (TOML) [default: +-15% vehicle parameters, -20..+10% friction, ESP noise].")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="Root seed; each run's seed derives from it.")
@workers_option()
@click.option("--scheduler", default=None, metavar="ADDRESS", help="An existing dask scheduler, e.g. tcp://host:8786, instead of local workers.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Output folder [default: runs/sweep-SCENARIO].")
@click.option("--resume", is_flag=True, help="Finish an interrupted sweep in --out without recomputing its runs.")
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None, help="Vehicle file (TOML) of the truth.")
@plant_step_option("Plant step of each run [s] [default: 1e-4].")
@observer_option()
@report_option()
@friction_option("the scenario's: known for the paper's, estimate for mu-step and wet")
def sweep_command(scenario, runs, spread_path, seed, workers, scheduler, out_dir, resume, vehicle_path, dt, observer, report, friction):
    """Monte Carlo robustness sweep of SCENARIO on dask.distributed.

    Writes runs.parquet (one row per run), summary.json (percentiles, worst runs),
    histograms.png and influence.png.  Same seed, same per-run numbers, however scheduled.

    \b
    Examples:
      vestim sweep paper-mu --runs 200 --workers 2
      vestim sweep paper --runs 1000 --spread spread.toml --out runs/big --resume
      vestim sweep paper-mu --runs 200 --scheduler tcp://127.0.0.1:8786
      vestim sweep paper-mu --runs 200 --report     # histograms, influence, worst runs in report.html
      vestim sweep paper-mu --runs 200 --friction estimate   # the observer estimates the friction
    """
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

    from vestim.jobs.studies import sweep_and_write

    with progress_bar(TextColumn(f"sweep {scenario}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()) as bar:
        task = bar.add_task("runs", total=runs)
        summary = sweep_and_write(scenario, runs, spread_file(spread_path), seed, workers, scheduler, out_dir, resume, vehicle_path, dt, observer, spread_path=spread_path,
                                  progress=lambda done, total: bar.update(task, completed=done), report=report, command=command_line(), friction=friction)
    click.echo(summary)


@cli.command("bench")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write the measurements as JSON.")
@click.option("--quick", is_flag=True, help="Shorter runs, fewer repetitions of the wall times (about a minute).")
def bench_command(json_path, quick):
    """Measure what the compiled kernels cost on this machine (medians of repetitions).

    \b
    Examples:
      vestim bench --quick
      vestim bench --json bench.json
    """
    from vestim.analysis.bench import bench_and_write

    click.echo(bench_and_write(json_path, quick, progress=lambda text: click.echo(text, err=True)))


@cli.command("stability")
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None,
              help="Vehicle file (TOML); its [observer] gains and boundary layers are analysed [default: the default vehicle].")
@click.option("--gains", "gains", default=None, metavar="K_VX,K_VY,K_R", callback=three_gains,
              help="Gains to analyse instead of the vehicle file's, e.g. 10,5,5.")
@click.option("--envelope", "envelope_path", type=click.Path(path_type=Path), default=None,
              help="Envelope file (TOML: [envelope] ranges, [error] bounds, [sampling]); see docs/stability.md.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write the results as JSON.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the certified-region figure (PNG).")
@click.option("--trials", type=click.IntRange(0, 100_000), default=200, show_default=True,
              help="Simulated trials checking that the Lyapunov function decreases (0: skip).")
def stability_command(vehicle_path, gains, envelope_path, json_path, plot_path, trials):
    """The paper's Lyapunov / Sylvester gain conditions (section 3), computed.

    Prints the constants c1..c9 (eqs 55-57), Q (eq 59), its leading minors, the verdict,
    the smallest k_r, the corrected eq 62 and the certified region.

    \b
    Examples:
      vestim stability
      vestim stability --gains 10,5,0.5 --json stability.json
      vestim stability --vehicle my_car.toml --envelope envelope.toml --plot region.png
    """
    from vestim.jobs.studies import stability_and_write

    click.echo(stability_and_write(vehicle_path, gains, envelope_path, json_path, plot_path, trials))


@cli.command("reliability")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Output folder [default: runs/reliability].")
@click.option("--case", "names", multiple=True, metavar="NAME", help="Run only this case (repeatable) [default: all].")
@click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None, help="Vehicle file (TOML) [default: the default vehicle].")
@plant_step_option("Plant step [s] [default: 1e-4]; sensors are sampled at 1 kHz.")
@report_option()
@friction_option("known: the cases' scenarios tell the estimators the friction")
def reliability_command(out_dir, names, vehicle_path, dt, report, friction):
    """Every estimator through sensor faults and edge-of-envelope driving.

    Faults (bias, quantisation, delay, dropout, stuck and dead wheel sensors) act on the
    paper scenario in [7, 9] s; the edge scenarios (standstill, reverse, locked wheel,
    wheel spin, low-speed steering) each have their own window.  ESP-like noise on every
    case.  Writes reliability.csv and reliability.md: errors during and after the window
    and the recovery time (both errors back within 0.5 m/s for good).

    \b
    Examples:
      vestim reliability
      vestim reliability --case locked-wheel --case dropout --out runs/rel --report
      vestim reliability --friction estimate          # the estimators estimate the friction
    """
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn

    from vestim.jobs.studies import reliability_and_write

    with progress_bar(TextColumn("reliability"), BarColumn(), MofNCompleteColumn()) as bar:
        task = bar.add_task("cases", total=None)
        summary = reliability_and_write(out_dir, names or None, vehicle_path, dt, progress=lambda done, total: bar.update(task, completed=done, total=total),
                                        report=report, command=command_line(), friction=friction)
    click.echo(summary)


@cli.command("report")
@click.argument("output", type=click.Path(path_type=Path))
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Report file (.html) [default: report.html in OUTPUT, or <stem>.report.html beside an estimate].")
def report_command(output, out_path):
    """Write the HTML report of a finished job's OUTPUT (a folder of run, compare, validate,
    sweep or reliability, or an estimate file).

    One self-contained file (plotly.js embedded; opens from file:// with no network): the
    header (vestim version, the command, the vehicle's values, the date), the tables, and
    interactive figures with linked time axes, zoom and hover.

    \b
    Examples:
      vestim report runs/compare-paper
      vestim report drive_estimate.csv --out drive.html
    """
    from vestim.report import write_report

    click.echo(f"report in {write_report(output, out_path)}")


from vestim.cli.export import export_group  # noqa: E402  (its own module: this one is full)
from vestim.cli.real_data import calibrate_command, calibrate_uncertainty_command, fit_tyre_command, tune_command, validate_command  # noqa: E402

cli.add_command(export_group)
cli.add_command(fit_tyre_command)
cli.add_command(calibrate_command)
cli.add_command(calibrate_uncertainty_command)
cli.add_command(validate_command)
cli.add_command(tune_command)
