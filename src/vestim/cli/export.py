"""``vestim export c`` and ``vestim export fmu``: the observer where it runs (a C loop, an FMI tool chain)."""

from __future__ import annotations

from pathlib import Path

import click

from vestim.cli.options import friction_option, offsets_option
from vestim.deploy import exportable
from vestim.estimators.smo import NAME as SMO_NAME

_vehicle = click.option("--vehicle", "vehicle_path", type=click.Path(path_type=Path), default=None,
                        help="Vehicle file (TOML): its values and [observer] gains go into the code [default: the default vehicle].")  # fmt: skip
#: The --friction default of the export: the one mode the C implements (estimate is refused).
_friction = friction_option("known, the only mode the C implements: compare with vestim estimate --friction known")
_observer = click.option("--observer", type=click.Choice(exportable()), default=SMO_NAME, show_default=True, help="The estimator to export.")


@click.group("export")
def export_group():
    """The estimator as C99 code or as an FMU.

    \b
    Examples:
      vestim export c --vehicle my_car.toml --out observer_c
      vestim export fmu --vehicle my_car.toml --observer ekf --out ekf.fmu
    """


@export_group.command("c")
@_vehicle
@_observer
@_friction
@offsets_option()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True, help="Folder for the header, the source and a README.")
def export_c_command(vehicle_path, observer, friction, offsets, out_dir):
    """Plain C99 of the estimator: one header, one source, a README.

    No dynamic memory, no globals, no I/O; the state in a struct you own; the vehicle's values
    in a const struct.  Generated from the same kernels vestim runs (docs/deploy.md).  It equals
    vestim estimate --friction known --offsets off --safety-net off: it neither estimates the friction nor the
    sensor offsets, and refuses --friction estimate and --offsets estimate.

    \b
    Examples:
      vestim export c --out observer_c
      vestim export c --vehicle my_car.toml --observer ukf --out ukf_c
      cc -std=c99 -O2 -c observer_c/vestim_smo.c
    """
    from vestim.jobs.export import export_c

    click.echo(export_c(vehicle_path, observer, out_dir, friction, offsets))


@export_group.command("fmu")
@_vehicle
@_observer
@_friction
@offsets_option()
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The FMU file to write (.fmu).")
@click.option("--step", "sample_period", type=float, default=1e-3, show_default=True, help="The default experiment step [s] (the sample period).")
@click.option("--fmi", type=click.Choice(("2", "3")), default="2", show_default=True, help="FMI version: 2.0 (linux64) or 3.0 (x86_64-linux).")
def export_fmu_command(vehicle_path, observer, friction, offsets, out_path, sample_period, fmi):
    """An FMI 2.0 or 3.0 co-simulation FMU (Linux, x86-64) of the estimator, built with the system C compiler.

    Inputs ax, ay, yaw_rate, omega_fl..omega_rr, steer, mu_fl..mu_rr; outputs vx_hat, vy_hat,
    yaw_rate_hat, beta_hat and status; the vehicle's values as tunable parameters; mu_* start at
    the vehicle's nominal friction.  Equals vestim estimate --friction known --offsets off --safety-net off (the
    one-step output delay aside).  Needs FMPy for the FMI headers (pip install 'vestim[fmu]').

    \b
    Examples:
      vestim export fmu --out observer.fmu
      vestim export fmu --vehicle my_car.toml --observer ekf --step 0.01 --out ekf.fmu
      vestim export fmu --fmi 3 --out observer3.fmu
    """
    from vestim.jobs.export import export_fmu

    click.echo(export_fmu(vehicle_path, observer, out_path, sample_period, fmi, friction, offsets))
