"""Tuning on a reference drive: seeded, never worse than where it started, and blind to what comes after --until."""

import dataclasses

import numpy as np
import pytest

from vestim.analysis.tune import tune
from vestim.errors import InputError
from vestim.estimators import get
from vestim.io.logs import Log
from vestim.physics.params import default_vehicle_file
from vestim.pipeline.log_estimate import measurements_from_log
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import SensorModel

UNTIL = 9.0
KEPT = ("t", "ax", "ay", "yaw_rate", "steer", "vx", "vy", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "mu_fl", "mu_fr", "mu_rl", "mu_rr")


@pytest.fixture(scope="module")
def noisy_log(vehicle):
    """The paper drive at 1 kHz with noisier-than-ESP accelerometers (0.5 m/s^2)."""
    columns = run_scenario(SCENARIOS["paper"], vehicle, dt=1e-4).columns
    decimated = {name: np.ascontiguousarray(columns[name][::10]) for name in KEPT}
    sensed = SensorModel(noise={"ax": 0.5, "ay": 0.5, "yaw_rate": 0.005}, seed=4).apply(decimated)
    return Log(columns=sensed, source="paper-noisy")


@pytest.fixture(scope="module")
def tuned(noisy_log):
    return tune(noisy_log, default_vehicle_file(), until=UNTIL, trials=12, seed=1)


def _scores(name, vehicle_file, log):
    """The scores tune reports, recomputed from a plain batch run over the tuning part: (worst search block, held-out block)."""
    from vestim.analysis.tune import HELD_OUT_SHARE, SEARCH_BLOCKS

    part = log.columns["t"] < UNTIL
    rows, _ = measurements_from_log(log, vehicle_file.vehicle)
    estimator = get(name)
    result = estimator.run(vehicle_file.vehicle, log.columns["t"][part], rows[part], estimator.pick_options(*vehicle_file.options()))
    vx, vy = log.columns["vx"][part], log.columns["vy"][part]
    held_out = int(round(vx.size * (1 - HELD_OUT_SHARE)))
    bounds = [*np.linspace(0, held_out, SEARCH_BLOCKS + 1).astype(int), vx.size]

    def score(block):
        beta_error = np.degrees(np.arctan2(result.vy[block], result.vx[block]) - np.arctan2(vy[block], vx[block]))
        return np.sqrt(np.mean(beta_error**2)) + 0.1 * np.sqrt(np.mean((result.vx[block] - vx[block]) ** 2))

    blocks = [score(slice(start, stop)) for start, stop in zip(bounds[:-1], bounds[1:])]
    return max(blocks[:-1]), blocks[-1]


def test_tunes_the_smo_and_the_kalman_filters_into_their_tables(tuned, noisy_log):
    assert {item.table: item.estimator for item in tuned.tuned} == {"observer": "smo", "filter": "ekf"}
    assert tuned.vehicle_file.gains is not None and tuned.vehicle_file.filter is not None
    for item in tuned.tuned:
        assert item.after <= item.before and item.trials == 12
    assert tuned.until == UNTIL and tuned.samples == int(np.count_nonzero(noisy_log.columns["t"] < UNTIL))
    assert any(item.after < item.before for item in tuned.tuned)  # the noisy accelerometers: the shipped settings are not the best


def test_the_reported_scores_are_what_the_estimators_give(tuned, noisy_log):
    by_table = {item.table: item for item in tuned.tuned}
    for name, table in (("smo", "observer"), ("ekf", "filter")):
        item = by_table[table]
        assert _scores(name, tuned.vehicle_file, noisy_log)[0] == pytest.approx(item.after, rel=1e-9)
        assert _scores(name, default_vehicle_file(), noisy_log) == pytest.approx((item.before, item.held_out_before), rel=1e-9)
        if not item.kept:
            assert _scores(name, tuned.vehicle_file, noisy_log)[1] == pytest.approx(item.held_out_after, rel=1e-9)


def test_what_it_writes_never_scores_worse_on_the_held_out_block(tuned):
    for item in tuned.tuned:
        if item.kept:
            assert item.after == item.before and item.held_out_after >= item.held_out_before
        else:
            assert item.held_out_after < item.held_out_before
    assert "held out" in tuned.summary()


def test_settings_the_held_out_block_refutes_are_not_written(noisy_log):
    """Clean accelerometers where it searches, 1 m/s^2 of noise where it is held out: narrow layers win the search and lose there."""
    from vestim.analysis.tune import HELD_OUT_SHARE

    columns = dict(noisy_log.columns)
    t = columns["t"]
    clean = SensorModel(noise={"ax": 0.02, "ay": 0.02}, seed=4).apply(_clean(noisy_log))
    noisy = SensorModel(noise={"ax": 1.5, "ay": 1.5, "yaw_rate": 0.02}, seed=5).apply(_clean(noisy_log))
    held_out_from = t[t < UNTIL][int(round(np.count_nonzero(t < UNTIL) * (1 - HELD_OUT_SHARE)))]
    for name in ("ax", "ay", "yaw_rate"):
        columns[name] = np.where(t < held_out_from, clean[name], noisy[name])
    result = tune(Log(columns=columns, source="changing"), default_vehicle_file(), until=UNTIL, trials=12, seed=1)
    kept = [item for item in result.tuned if item.kept]
    assert kept, result.summary()
    for item in kept:
        assert item.options == (default_vehicle_file().observer_gains if item.table == "observer" else default_vehicle_file().filter_tuning)
        assert "the file's settings kept" in result.summary()


def _clean(log):
    columns = run_scenario(SCENARIOS["paper"], default_vehicle_file().vehicle, dt=1e-4).columns
    return {name: np.ascontiguousarray(columns[name][::10]) for name in KEPT}


def test_the_same_seed_gives_the_same_settings_and_nothing_after_until_enters(tuned, noisy_log):
    columns = dict(noisy_log.columns)
    after = columns["t"] >= UNTIL
    for name in ("vx", "vy", "ax", "ay", "yaw_rate"):
        columns[name] = np.where(after, columns[name] * 3.0 + 7.0, columns[name])  # the scored part changed beyond recognition
    columns["steer"] = np.where(after, np.nan, columns["steer"])  # and missing: more than the held samples' limit over the whole log
    again = tune(Log(columns=columns, source="changed"), default_vehicle_file(), until=UNTIL, trials=12, seed=1)
    assert again.vehicle_file.gains == tuned.vehicle_file.gains
    assert again.vehicle_file.filter == tuned.vehicle_file.filter


def test_bad_input_is_one_line(noisy_log):
    vehicle_file = default_vehicle_file()
    without = Log(columns={k: v for k, v in noisy_log.columns.items() if k != "vy"}, source="no-vy")
    with pytest.raises(InputError, match="reference 'vx' and 'vy'"):
        tune(without, vehicle_file, trials=1)
    with pytest.raises(InputError, match="--until 99 s must lie inside the log"):
        tune(noisy_log, vehicle_file, until=99.0, trials=1)
    with pytest.raises(InputError, match="trials must be an integer >= 1"):
        tune(noisy_log, vehicle_file, trials=0)
    with pytest.raises(InputError, match="at least 500 samples"):
        tune(noisy_log, vehicle_file, until=0.2, trials=1)
    gap = dict(noisy_log.columns)
    gap["vx"] = gap["vx"].copy()
    gap["vx"][100] = np.nan
    with pytest.raises(InputError, match="1 without"):
        tune(Log(columns=gap, source="gap"), dataclasses.replace(vehicle_file), until=UNTIL, trials=1)


def test_a_log_estimate_refuses_is_refused(noisy_log):
    flipped = dict(noisy_log.columns)
    flipped["ay"] = -flipped["ay"]  # another axis convention: a sign mistake
    with pytest.raises(InputError, match="opposite sign"):
        tune(Log(columns=flipped, source="flipped"), default_vehicle_file(), until=UNTIL, trials=1)


def test_what_is_not_searched_stays_the_files(noisy_log):
    from vestim.physics.kalman_tuning import DEFAULT_TUNING

    own = DEFAULT_TUNING.replace(alpha=0.5, kappa=1.0, initial=(3.0, 0.5, 0.2))
    result = tune(noisy_log, dataclasses.replace(default_vehicle_file(), filter=own), until=UNTIL, trials=4, seed=2)
    chosen = result.vehicle_file.filter
    assert (chosen.alpha, chosen.kappa, chosen.initial) == (0.5, 1.0, (3.0, 0.5, 0.2))


def test_with_offsets_it_tunes_on_the_corrected_signals(vehicle):
    from vestim.physics.offsets import DEFAULT_OFFSETS

    columns = run_scenario(SCENARIOS["paper"], vehicle, dt=1e-4).columns
    decimated = {name: np.ascontiguousarray(columns[name][::10]) for name in KEPT}
    log = Log(columns=SensorModel(bias={"ay": 0.3, "steer": 0.02}).apply(decimated), source="biased")
    plain = tune(log, default_vehicle_file(), until=UNTIL, trials=2, seed=1)
    corrected = tune(log, default_vehicle_file(), until=UNTIL, trials=2, seed=1, offsets=DEFAULT_OFFSETS)
    before = {item.table: item.before for item in plain.tuned}, {item.table: item.before for item in corrected.tuned}
    for table in ("observer", "filter"):
        assert before[1][table] < 0.5 * before[0][table]  # the file's own settings score far better once the offsets are removed
