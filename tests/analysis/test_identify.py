"""Tyre identification: it recovers a known curve from a simulated drive, and writes a readable file."""

import numpy as np
import pytest

from vestim.analysis.identify import fit_tyres
from vestim.io.logs import Log
from vestim.physics.params import AxleTyres, VehicleFile, load_vehicle_file
from vestim.physics.tyre import TyreCurve
from vestim.physics.vehicle_writer import vehicle_file_to_toml
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS


@pytest.fixture(scope="module")
def known(vehicle):
    truth = vehicle.replace(
        tyre_front=AxleTyres(vehicle.tyre_front.longitudinal, TyreCurve(B=11.0, C=1.35, D=1.0, E=-0.5)),
        tyre_rear=AxleTyres(vehicle.tyre_rear.longitudinal, TyreCurve(B=13.0, C=1.4, D=1.0, E=0.0)),
    )
    columns = run_scenario(SCENARIOS["paper"], truth, dt=1e-4).columns
    log = Log(columns={name: columns[name] for name in ("t", "ax", "ay", "yaw_rate", "steer", "vx", "vy", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "mu_fl", "mu_fr", "mu_rl", "mu_rr")}, source="sim")
    return truth, log


def test_recovers_a_known_lateral_curve(vehicle, known):
    """On the part before the mu-split (t < 6 s; on a split the axle-mean friction is only approximate)."""
    truth, log = known
    fit = fit_tyres(log, vehicle, until=6.0)
    for axle in ("tyre_front", "tyre_rear"):
        fitted, expected = getattr(fit.vehicle, axle).lateral, getattr(truth, axle).lateral
        used = np.abs(fit.points["sin_alpha_front" if axle == "tyre_front" else "sin_alpha_rear"])
        slips = np.linspace(-np.percentile(used, 99), np.percentile(used, 99), 21)
        worst = np.abs(fitted(slips) - expected(slips)).max()
        assert worst < 0.005, (axle, worst)  # over the range driven
    assert fit.rms_lateral < 0.01  # the model explains the simulated data
    assert fit.determined == {"yaw_inertia": True, "lf": True}
    for axle in ("front", "rear"):  # the paper's drive excites both axles: every value fitted, tightly
        identified = fit.identified[axle]
        assert identified.fitted == ("B", "C", "D", "E") and identified.slip_range > 0.02
        assert identified.standard_error["B C D"] < 0.05, identified  # the slope is well determined, B, C, D, E alone are not (a peak beyond the slips driven)
    assert fit.vehicle.yaw_inertia == pytest.approx(vehicle.yaw_inertia, rel=0.03)
    assert fit.vehicle.lf == pytest.approx(vehicle.lf, rel=0.01)


def test_fitted_vehicle_file_reads_back(vehicle, known, tmp_path):
    _, log = known
    fit = fit_tyres(log, vehicle, until=10.0)
    path = tmp_path / "fitted.toml"
    path.write_text(vehicle_file_to_toml(fit.vehicle_file(VehicleFile(vehicle=vehicle, gains=None, source="<test>")), "# test"))
    again = load_vehicle_file(path)
    assert again.vehicle == fit.vehicle
    assert again.sensors == fit.sensors  # measured on the fit part, written as [sensors]
    assert fit.until == 10.0 and fit.samples > 1000


def test_noisy_inertial_signals_get_the_prefilter_and_the_noise_behind_it(vehicle, known):
    from dataclasses import replace

    from vestim.physics.prefilter import Prefilter

    _, log = known
    decimated = Log(columns={name: values[::10] for name, values in log.columns.items()}, source="sim")  # 1 kHz -> 100 Hz
    assert fit_tyres(decimated, vehicle, until=6.0).prefilter is None  # a noise-free simulation: nothing to filter
    noisy = dict(decimated.columns)
    noisy["ay"] = noisy["ay"] + np.random.default_rng(0).normal(0.0, 0.8, noisy["ay"].size)
    fit = fit_tyres(Log(columns=noisy, source="sim"), vehicle, until=6.0)
    gain = Prefilter(10.0).noise_gain(100.0)
    assert fit.prefilter == Prefilter(10.0) and fit.sensors.ay == pytest.approx(0.8 * gain, rel=0.1)  # measured raw, reported behind the filter
    assert "low-passed at 10 Hz" in fit.summary()
    base = VehicleFile(vehicle=vehicle, gains=None, source="<test>")
    assert fit.vehicle_file(base).prefilter == Prefilter(10.0)
    own = fit_tyres(Log(columns=noisy, source="sim"), vehicle, until=6.0, prefilter=Prefilter(5.0))  # the file's own is kept
    assert own.prefilter is None and own.vehicle_file(replace(base, prefilter=Prefilter(5.0))).prefilter == Prefilter(5.0)
    assert own.sensors.ay == pytest.approx(0.8 * Prefilter(5.0).noise_gain(100.0), rel=0.1)
    stated = replace(base, sensors=fit.sensors.replace(ay=0.9))  # a file's own [sensors], in front of the filter fit-tyre adds
    assert fit.vehicle_file(stated).sensors.ay == pytest.approx(0.9 * gain) and fit.vehicle_file(stated).prefilter == Prefilter(10.0)


def test_needs_a_reference(vehicle, known):
    _, log = known
    without = Log(columns={k: v for k, v in log.columns.items() if k != "vy"}, source="no-vy")
    with pytest.raises(Exception, match="reference 'vx' and 'vy'"):
        fit_tyres(without, vehicle)


def test_a_base_vehicle_with_combined_slip_is_refused(vehicle, known):
    # the fit's axle forces are pure slip: the weighting would be applied twice
    from vestim.physics.combined_slip import CombinedSlip

    _, log = known
    combined = vehicle.replace(combined_slip=CombinedSlip(13.3, -13.8, 1.26, 0.65, 7.14, 9.19, 1.07, -0.28))
    with pytest.raises(Exception, match=r"fits pure-slip lateral curves, and the base vehicle has \[tyre.combined\]"):
        fit_tyres(log, combined)


def test_the_rolling_radius_comes_from_the_wheel_speeds():
    """The paper drive with tyres rolling on 0.30 m (not the file's 0.31 m): the fit finds it; on 0.31 m it keeps the file's value."""
    from vestim.analysis.identify import fit_rolling_radius, fit_tyres
    from vestim.io.logs import Log
    from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED, WHEELS
    from vestim.physics.params import default_vehicle
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    vehicle = default_vehicle()
    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    log = Log(columns={name: columns[name] for name in LOG_REQUIRED + LOG_OPTIONAL}, source="paper")
    radius, samples = fit_rolling_radius(log, vehicle, until=20.0)
    assert samples > 1000 and radius == pytest.approx(vehicle.wheel_radius, rel=2e-3)
    smaller = Log(columns={**log.columns, **{f"omega_{w}": log.columns[f"omega_{w}"] * vehicle.wheel_radius / 0.30 for w in WHEELS}}, source="small")
    assert fit_rolling_radius(smaller, vehicle, until=20.0)[0] == pytest.approx(0.30, rel=2e-3)
    fitted = fit_tyres(smaller, vehicle)
    assert fitted.vehicle.wheel_radius == pytest.approx(0.30, rel=2e-3) and "replaces the file's 0.31 m" in fitted.summary()
    kept = fit_tyres(log, vehicle)
    assert kept.vehicle.wheel_radius == vehicle.wheel_radius and "kept" in kept.summary()


def test_a_drive_that_does_not_excite_the_tyres_keeps_the_files_curves(vehicle):
    """Straight on at 100 km/h with a slow 0.05 deg steering wobble (|ay| below 0.3 m/s^2) and ESP noise: nothing to fit; the file's curves stay, and the report says why."""
    from vestim.simulation.scenarios import Scenario, _table
    from vestim.simulation.sensors import esp

    wobble = Scenario(
        name="wobble", summary="straight on", duration=12.0, truth_initial=(27.78, 0.0, 0.0),
        inputs=lambda t: _table(t, steer=np.radians(0.05) * np.sin(0.5 * t)),
    )  # fmt: skip
    columns = run_scenario(wobble, vehicle, dt=1e-3).columns
    kept = ("t", "ax", "ay", "yaw_rate", "steer", "vx", "vy", "omega_fl", "omega_fr", "omega_rl", "omega_rr")
    log = Log(columns=esp(seed=2).apply({name: columns[name] for name in kept}), source="wobble")
    fit = fit_tyres(log, vehicle)
    for axle in ("front", "rear"):
        assert fit.identified[axle].fitted == () and fit.identified[axle].slip_range < 0.01, fit.summary()
        assert getattr(fit.vehicle, f"tyre_{axle}").lateral == getattr(vehicle, f"tyre_{axle}").lateral
    assert "the vehicle file's curve kept (the drive does not excite it" in fit.summary()
