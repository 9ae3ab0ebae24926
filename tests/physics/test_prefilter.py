"""The prefilter on ax, ay and yaw rate: scipy's filter, one sample at a time; in parts as whole; its noise gain; who chooses it."""

import math

import numpy as np
import pytest
from scipy.signal import freqz, lfilter, lfilter_zi

from vestim.errors import InputError, ParameterError
from vestim.physics.prefilter import GAP_STEPS, Prefilter, chosen_prefilter, filter_signal, filtered_noise, sample_rate
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE

RATE = 100.0  # Hz, the Stanford drive's


def _run(values, t=None, rate=RATE, cutoff=10.0, state=None, kernel=filter_signal):
    b, a = Prefilter(cutoff).coefficients(rate)
    t = np.arange(values.size) / rate if t is None else t
    out = np.empty(values.size)
    kernel(b, a, t, values, 1.0 / rate, np.array([0.0, 0.0, math.nan]) if state is None else state, out)
    return out


def test_the_filter_is_scipys_butterworth_started_at_rest_at_the_first_sample():
    values = np.random.default_rng(1).normal(3.0, 1.0, 4000)
    b, a = Prefilter(10.0).coefficients(RATE)
    expected = lfilter(b, a, values, zi=lfilter_zi(b, a) * values[0])[0]
    assert np.max(np.abs(_run(values) - expected)) < 1e-13
    _, response = freqz(b, a, worN=[1.0, 10.0, 30.0], fs=RATE)
    assert abs(abs(response[0]) - 1.0) < 0.002 and abs(abs(response[1]) - 1 / math.sqrt(2)) < 1e-9 and abs(response[2]) < 0.2  # passes 1 Hz, -3 dB at 10


def test_compiled_equals_its_python_function():
    values = np.random.default_rng(2).normal(0.0, 1.0, 500)
    values[[10, 11, 200]] = np.nan
    assert np.array_equal(_run(values), _run(values, kernel=filter_signal.py_func), equal_nan=True)


def test_a_signal_filtered_in_parts_is_the_whole_signal_filtered():
    rng = np.random.default_rng(3)
    values = rng.normal(0.0, 1.0, 3000)
    values[[5, 999, 1000, 2000]] = np.nan
    t = np.arange(values.size) / RATE
    whole = _run(values, t)
    state, pieces = np.array([0.0, 0.0, math.nan]), []
    for piece in np.split(np.arange(values.size), np.sort(rng.choice(np.arange(1, values.size), 7, replace=False))):
        pieces.append(_run(values[piece], t[piece], state=state))
    assert np.array_equal(np.concatenate(pieces), whole, equal_nan=True)


def test_a_missing_sample_passes_as_nan_and_the_filter_goes_on_as_without_it():
    values = np.random.default_rng(4).normal(0.0, 1.0, 300)
    holed = values.copy()
    holed[100] = np.nan
    out = _run(holed)
    assert np.isnan(out[100]) and np.isfinite(np.delete(out, 100)).all()
    assert np.array_equal(np.delete(out, 100), _run(np.delete(values, 100)))  # the state skips the sample


def test_after_a_gap_the_filter_restarts_at_rest():
    t = np.arange(400) / RATE
    t[200:] += (GAP_STEPS + 1) / RATE  # a gap longer than GAP_STEPS steps
    values = np.where(np.arange(400) < 200, 0.0, 5.0)
    out = _run(values, t)
    assert out[199] == 0.0 and out[200] == pytest.approx(5.0, abs=1e-12) and np.allclose(out[200:], 5.0)
    t[200:] -= 3.0 / RATE  # a step of 4 sample steps is no gap: the step response overshoots
    assert _run(values, t)[200] < 1.0


def test_the_noise_gain_is_what_white_noise_loses():
    noise = np.random.default_rng(5).normal(0.0, 1.0, 400_000)
    gain = Prefilter(10.0).noise_gain(RATE)
    assert np.std(_run(noise)[1000:]) == pytest.approx(gain, rel=0.01)
    assert 0.4 < gain < 0.5  # about sqrt(1.1 x 10 Hz / 50 Hz)
    assert Prefilter(10.0).noise_gain(1000.0) < gain  # the same cutoff at a higher rate keeps less of the white noise


def test_settings_out_of_range_are_refused_in_one_line():
    for cutoff in (0.0, -1.0, 2000.0, float("nan"), "10"):
        with pytest.raises(ParameterError, match="prefilter.cutoff"):
            Prefilter(cutoff)
    with pytest.raises(InputError, match=r"drive.csv: \[prefilter\] cutoff 10 Hz must be below 0.4 x the sample rate \(20 Hz\)"):
        Prefilter(10.0).coefficients(20.0, "drive.csv")


def test_fit_tyre_chooses_the_prefilter_for_noisy_inertial_signals_only():
    assert chosen_prefilter(ESP_SENSOR_NOISE, RATE) is None
    assert chosen_prefilter(ESP_SENSOR_NOISE.replace(wheel_speed=5.0, steer=0.05), RATE) is None  # not what it filters
    noisy = ESP_SENSOR_NOISE.replace(ay=0.87)
    assert chosen_prefilter(noisy, RATE) == Prefilter(10.0)
    assert chosen_prefilter(noisy, 20.0) is None  # too slow a log for a 10 Hz filter
    behind = filtered_noise(noisy, Prefilter(10.0), RATE)
    gain = Prefilter(10.0).noise_gain(RATE)
    assert behind.ay == pytest.approx(0.87 * gain) and behind.ax == pytest.approx(0.1 * gain) and behind.steer == noisy.steer


def test_the_sample_rate_is_the_median_of_the_first_steps():
    t = np.arange(1000) / 50.0
    t[3] += 0.004  # jitter
    assert sample_rate(t) == pytest.approx(50.0)
    assert math.isnan(sample_rate(np.array([1.0]))) and math.isnan(sample_rate(np.array([1.0, np.nan])))


def test_a_run_over_chunks_of_one_sample_streams_the_whole_log():
    from vestim.physics.prefilter import PrefilterRun

    rng = np.random.default_rng(6)
    t = np.arange(600) / RATE
    columns = {"ax": rng.normal(0.0, 1.0, 600), "ay": rng.normal(0.0, 1.0, 600), "yaw_rate": rng.normal(0.0, 0.1, 600), "steer": np.zeros(600)}
    whole = PrefilterRun(Prefilter(10.0), RATE).apply(t, columns)
    assert set(whole) == {"ax", "ay", "yaw_rate"} and np.array_equal(whole["ay"], _run(columns["ay"]))
    run = PrefilterRun(Prefilter(10.0), RATE)
    streamed = [run.apply(t[k : k + 1], {name: values[k : k + 1] for name, values in columns.items()}) for k in range(600)]
    for name in whole:
        assert np.array_equal(np.concatenate([sample[name] for sample in streamed]), whole[name]), name
    with pytest.raises(TypeError, match="Prefilter"):
        PrefilterRun(10.0, RATE)
