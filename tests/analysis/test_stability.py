"""The paper's section 3 computed: constants, Q, minors, k_r_min, certified region, simulation check."""

import json
import subprocess
import sys

import numpy as np
import pytest

from vestim.analysis.stability import (
    Envelope,
    analyse_stability,
    is_negative_definite,
    k_y_interval,
    k_y_paper_bound,
    leading_minors,
    load_envelope,
    q_matrix,
    sample_operating_points,
)
from vestim.analysis.stability.operating_points import _fill_wheel_speeds
from vestim.errors import InputError
from vestim.layout import M_OMEGA, M_STEER
from vestim.physics.model import WHEEL_STEER, kernel_parameters, wheel_slips
from vestim.physics.params import DEFAULT_GAINS

SMALL = Envelope(points=800)


@pytest.fixture(scope="module")
def report(vehicle):
    return analyse_stability(vehicle, DEFAULT_GAINS, SMALL, trials=0)


def test_constants_hold_on_fresh_pairs(report):
    assert len(report.c) == 9
    assert report.c[0] > 0 and report.c[4] > 0  # the envelope is below the tyre peaks
    assert all(v >= 0 for v in report.c[:8])
    assert report.c[8] < 0  # yaw damping: dMz/dr < 0 everywhere here
    assert min(report.constants_check.holds) >= 0.999


def test_verdict_follows_sylvester_and_the_eigenvalues(report):
    q = np.array(report.q)
    assert np.allclose(q, q.T)
    assert report.minors == pytest.approx(leading_minors(q))
    assert report.negative_definite == is_negative_definite(report.minors)
    assert report.negative_definite == bool(np.all(np.linalg.eigvalsh(q) < 0))
    assert report.negative_definite  # the default gains satisfy the conditions on the default envelope


def test_k_r_min_is_the_threshold(vehicle, report):
    k_r_min = report.k_r_min
    assert k_r_min is not None and 0 < k_r_min < DEFAULT_GAINS.k_r
    below = analyse_stability(vehicle, DEFAULT_GAINS.replace(k_r=k_r_min * 0.999), SMALL, trials=0, region=False)
    above = analyse_stability(vehicle, DEFAULT_GAINS.replace(k_r=k_r_min * 1.001), SMALL, trials=0, region=False)
    far_below = analyse_stability(vehicle, DEFAULT_GAINS.replace(k_r=k_r_min / 10), SMALL, trials=0, region=False)
    assert above.negative_definite and not below.negative_definite and not far_below.negative_definite
    assert far_below.minors[2] > 0  # it is det(Q) that flips
    assert far_below.negative_definite == bool(np.all(np.linalg.eigvalsh(np.array(far_below.q)) < 0))


def test_corrected_eq_62_is_where_the_second_minor_is_positive(report):
    c = np.array(report.c)
    low, high = k_y_interval(c, report.k_x)
    for k_y, positive in ((0.5 * low, False), (1.01 * low, True), (np.sqrt(low * high), True), (0.99 * high, True), (1.5 * high, False)):
        assert (leading_minors(q_matrix(c, report.k_x, k_y, report.k_rr))[1] > 0) == positive
    # the paper's eq 62 as printed asks for M2 < 0: its bound lies above the interval
    paper = k_y_paper_bound(c, report.k_x)
    assert paper > high
    assert leading_minors(q_matrix(c, report.k_x, paper * 1.001, report.k_rr))[1] < 0


def test_certified_region_ends_at_the_tyre_peak(vehicle, report):
    region = report.certified_region
    step_slip = region["slip_ratio"][1] - region["slip_ratio"][0]
    step_angle = region["slip_angle"][1] - region["slip_angle"][0]
    peak = vehicle.tyre_front.longitudinal.slip_at_peak
    low, high = region["c1_positive_slip_ratio"]
    assert abs(high - peak) <= step_slip and abs(low + peak) <= step_slip
    angle_peak = np.arcsin(vehicle.tyre_front.lateral.slip_at_peak)
    low, high = region["c5_positive_slip_angle"]
    assert abs(high - angle_peak) <= step_angle and abs(low + angle_peak) <= step_angle


def test_lyapunov_decreases_in_simulation(vehicle):
    check = analyse_stability(vehicle, DEFAULT_GAINS, SMALL, trials=20, region=False).lyapunov_check
    assert check["trials"] == 20
    assert check["fraction_decreasing"] >= 0.9


def test_wheel_speed_kernel_equals_its_python_function_and_gives_back_the_slips(vehicle):
    rng = np.random.default_rng(3)
    envelope = Envelope(steer=(-0.7, 0.7), slip_ratio=(-0.5, 0.5), slip_angle=(-0.3, 0.3))
    states, rows = sample_operating_points(vehicle, envelope, 200, rng)
    slip = rng.uniform(*envelope.slip_ratio, (200, 4))
    params = kernel_parameters(vehicle)
    compiled, python = rows.copy(), rows.copy()
    _fill_wheel_speeds(params.vehicle, states, slip, compiled)
    _fill_wheel_speeds.py_func(params.vehicle, states, slip, python)
    assert np.array_equal(compiled, python)
    for k in range(0, 200, 7):
        for wheel in range(4):
            wheel_steer = params.vehicle[WHEEL_STEER + wheel] * compiled[k, M_STEER]
            omega = compiled[k, M_OMEGA + wheel]
            slip_ratio, _ = wheel_slips(params.vehicle, wheel, *states[k], omega, np.cos(wheel_steer), np.sin(wheel_steer))
            assert slip_ratio == pytest.approx(slip[k, wheel], rel=1e-12, abs=1e-12)


def test_envelope_file_errors(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("[envelope]\nspeed = [15.0, 30.0]\n[error]\nvx = 0.2\n[sampling]\npoints = 100\n")
    envelope = load_envelope(good)
    assert envelope.speed == (15.0, 30.0) and envelope.error_vx == 0.2 and envelope.points == 100
    for text, message in (
        ("[envelope]\nspeed = [30.0, 15.0]\n", "low <= high"),
        ("[envelope]\nspeeds = [1, 2]\n", "unknown key 'envelope.speeds'"),
        ("[error]\nvx = -1\n", "error.vx must be a positive number"),
        ("[error]\nvx = 20.0\n", "below the lowest speed"),
        ("[sampling]\npoints = 2.5\n", "sampling.points"),
        ("[other]\n", "unknown table or key 'other'"),
        ("[envelope]\nmu = 'dry'\n", "envelope.mu"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(InputError, match=message):
            load_envelope(bad)


def vestim(*args):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True)


def test_cli_default_vehicle_and_paper_gains(tmp_path):
    """Acceptance: report and JSON for the default vehicle and the paper gains, 200 simulated trials."""
    out = tmp_path / "stability.json"
    figure = tmp_path / "region.png"
    result = vestim("stability", "--json", str(out), "--plot", str(figure))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert len(data["c"]) == 9 and len(data["minors"]) == 3
    assert isinstance(data["negative_definite"], bool)
    assert data["negative_definite"] == (data["minors"][0] < 0 < data["minors"][1] and data["minors"][2] < 0)
    assert data["gains"] == {"k_vx": DEFAULT_GAINS.k_vx, "k_vy": DEFAULT_GAINS.k_vy, "k_r": DEFAULT_GAINS.k_r}
    assert data["lyapunov_check"]["trials"] == 200
    assert 0.0 <= data["lyapunov_check"]["fraction_decreasing"] <= 1.0
    assert "verdict" in result.stdout and "k_r_min" in result.stdout and "certified region" in result.stdout
    assert figure.stat().st_size > 10_000
    # well below k_r_min the verdict flips
    low = tmp_path / "low.json"
    k_r = data["k_r_min"] / 10
    result = vestim("stability", "--gains", f"{DEFAULT_GAINS.k_vx},{DEFAULT_GAINS.k_vy},{k_r}", "--trials", "0", "--json", str(low))
    assert result.returncode == 0, result.stderr
    flipped = json.loads(low.read_text())
    assert flipped["negative_definite"] is False and flipped["negative_definite"] != data["negative_definite"]
    assert flipped["gains"]["k_r"] == pytest.approx(k_r)


def test_cli_bad_input_is_one_line(tmp_path):
    for args, fragment in ((("--gains", "1,2"), "--gains must be three numbers"), (("--envelope", str(tmp_path / "none.toml")), "not found")):
        result = vestim("stability", "--trials", "0", *args, "--json", str(tmp_path / "out.json"))
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and fragment in result.stderr
        assert not (tmp_path / "out.json").exists()


def test_the_friction_estimate_is_observable_and_its_bias_grows_with_the_vy_error(vehicle):
    from vestim.analysis.stability import Envelope
    from vestim.analysis.stability.friction import friction_lines, friction_observability

    small, large = (friction_observability(vehicle, Envelope(error_vy=error), count=800) for error in (0.05, 0.5))
    assert 0.5 < small.observable_fraction <= 1.0 and small.median_moment > small.excitation
    assert 0.0 < small.bias_median < large.bias_median and small.bias_p90 < large.bias_p90
    assert friction_observability(vehicle, Envelope(error_vy=1e-9), count=200).bias_p90 < 1e-6  # no state error, no bias
    assert "never grows" in friction_lines(small)[0]
