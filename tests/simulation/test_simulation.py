"""The simulation loop: options, recording, and the whole loop compiled == interpreted."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.layout import RECORD_COLUMNS
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

PAPER = SCENARIOS["paper"]


def test_records_every_millisecond_with_all_columns():
    result = run_scenario(PAPER, dt=1e-4)
    c = result.columns
    assert tuple(c) == RECORD_COLUMNS
    assert c["t"].size == 15001
    assert np.allclose(np.diff(c["t"]), 1e-3)
    assert all(np.all(np.isfinite(c[name])) for name in RECORD_COLUMNS)
    frame = result.to_pandas()
    assert list(frame.columns) == list(RECORD_COLUMNS)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(dt=0.0), "plant step"),
        (dict(dt=float("nan")), "plant step"),
        (dict(dt=3e-5), "record interval"),
        (dict(dt=1e-4, observer_rate=3000.0), "observer period"),
        (dict(dt=1e-4, observer_rate=-5.0), "positive"),
        (dict(dt=5e-3), "input table step"),
    ],
)
def test_bad_options_are_input_errors(kwargs, message):
    with pytest.raises(InputError, match=message):
        run_scenario(PAPER, **kwargs)


def test_progress_is_reported_to_the_end():
    seen = []
    run_scenario(PAPER, dt=1e-3, progress=seen.append)
    assert seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:]))


SCRIPT = """
import json, dataclasses
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.loop import run_scenario
scenario = dataclasses.replace(SCENARIOS["paper-mu"], duration=0.3)
c = run_scenario(scenario, dt=1e-3, observer_rate=500.0).columns
print(json.dumps({k: list(map(float, v)) for k, v in c.items()}))
"""


def test_whole_loop_compiled_equals_interpreted():
    """The same run with NUMBA_DISABLE_JIT=1 (every kernel as plain Python) gives the same numbers."""
    compiled = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True)
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")
    interpreted = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True, env=environment)
    a, b = json.loads(compiled.stdout), json.loads(interpreted.stdout)
    assert a.keys() == b.keys()
    for name in a:
        assert np.allclose(a[name], b[name], rtol=1e-11, atol=1e-11), name


@pytest.mark.parametrize("observer_rate", [None, 2000.0])
def test_observer_thread_gives_the_results_of_one_thread(monkeypatch, observer_rate):
    """The observer runs over chunk i - 1 in a second thread while the plant runs chunk i: the
    records equal those of one chunk, where the observer starts only after the plant has ended."""
    import dataclasses

    from vestim.simulation import loop as simulation

    scenario = dataclasses.replace(PAPER, duration=2.0)
    for bound in ("MIN_CHUNK_STEPS", "MAX_CHUNK_STEPS"):
        monkeypatch.setattr(simulation, bound, 10**9)  # one chunk: plant, then observer
    one_after_the_other = run_scenario(scenario, dt=1e-4, observer_rate=observer_rate)
    for bound in ("MIN_CHUNK_STEPS", "MAX_CHUNK_STEPS"):
        monkeypatch.setattr(simulation, bound, 137)  # many chunks, their ends off the record grid
    threaded = run_scenario(scenario, dt=1e-4, observer_rate=observer_rate)
    assert threaded.columns["t"].size == one_after_the_other.columns["t"].size == 2001
    for name in RECORD_COLUMNS:
        assert np.array_equal(threaded.columns[name], one_after_the_other.columns[name]), name


@pytest.mark.parametrize("name, dt, record_interval", [("paper-mu", 1e-4, 1e-3), ("paper", 5e-5, 2e-3)])
def test_recorded_inputs_are_the_input_columns_of_the_run(name, dt, record_interval):
    """Known before the run, bit for bit what the run records (`vestim run` draws the input figures from them)."""
    from vestim.layout import INPUT_COLUMNS
    from vestim.simulation.loop import recorded_inputs

    scenario = SCENARIOS[name]
    before = recorded_inputs(scenario, dt, record_interval)
    run = run_scenario(scenario, dt=dt, record_interval=record_interval)
    assert tuple(before) == INPUT_COLUMNS == RECORD_COLUMNS[: len(INPUT_COLUMNS)]
    for column in INPUT_COLUMNS:
        assert np.array_equal(before[column], run.columns[column]), column
    assert np.ptp(before["steer"]) > 0 and np.ptp(before["torque_fl"]) > 0 and np.ptp(before["mu_fr"]) > 0  # the inputs move


def test_the_plant_alone_records_the_same_truth():
    from vestim.layout import ESTIMATE_FIELDS

    with_observer = run_scenario(SCENARIOS["paper-mu"], dt=1e-4).columns
    alone = run_scenario(SCENARIOS["paper-mu"], dt=1e-4, observer=False).columns
    for name, values in with_observer.items():
        if name.endswith("_hat"):
            assert np.isnan(alone[name]).all()
        else:
            assert np.array_equal(values, alone[name]), name
    assert all(np.isfinite(with_observer[f"{state}_hat"]).all() for state in ESTIMATE_FIELDS)
