"""The simulation loop: options, recording, and the whole loop compiled == interpreted."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.scenarios import SCENARIOS
from vestim.simulation import COLUMNS, run_scenario

PAPER = SCENARIOS["paper"]


def test_records_every_millisecond_with_all_columns():
    result = run_scenario(PAPER, dt=1e-4)
    c = result.columns
    assert tuple(c) == COLUMNS
    assert c["t"].size == 15001
    assert np.allclose(np.diff(c["t"]), 1e-3)
    assert all(np.all(np.isfinite(c[name])) for name in COLUMNS)
    frame = result.to_pandas()
    assert list(frame.columns) == list(COLUMNS)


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
from vestim.scenarios import SCENARIOS
from vestim.simulation import run_scenario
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
    records equal those of the two kernels run one after the other over the whole run."""
    from vestim import simulation
    from vestim.estimators.smo import gains_array
    from vestim.model import OMEGA, STATE_SIZE, kernel_parameters
    from vestim.params import default_vehicle

    dt, duration = 1e-4, 2.0
    scenario = PAPER.__class__(**{**PAPER.__dict__, "duration": duration})
    monkeypatch.setattr(simulation, "CHUNK_DURATION", 0.0137)  # many chunks, their ends off the record grid
    threaded = run_scenario(scenario, dt=dt, observer_rate=observer_rate)

    vehicle = default_vehicle()
    truth, observer = kernel_parameters(vehicle), kernel_parameters(scenario.observer_vehicle(vehicle))
    observer_every = 1 if observer_rate is None else round(1.0 / observer_rate / dt)
    record_every = round(simulation.RECORD_INTERVAL / dt)
    steps = round(duration / dt) + 1
    records = np.full((steps // record_every + 1, simulation.RECORD_SIZE), np.nan)
    samples = np.empty((steps // observer_every + 1, simulation.MEASUREMENT_SIZE))
    state = np.zeros(STATE_SIZE)
    state[:3] = scenario.truth_initial
    state[OMEGA:] = scenario.truth_initial[0] / vehicle.wheel_radius
    estimate = np.array(scenario.observer_initial, dtype=float)
    table = scenario.input_table()
    kept = simulation._plant_chunk(
        (truth.vehicle, truth.tyre), table, simulation.INPUT_TABLE_STEP, scenario.observer_friction, state, 0, steps, dt,
        observer_every, record_every, records, 0, samples,
    )  # fmt: skip
    simulation._observer_chunk(
        (observer.vehicle, observer.tyre), gains_array(scenario.gains), samples, estimate, 0, steps, dt, observer_every, record_every, records, 0
    )
    assert threaded.columns["t"].size == kept
    assert np.array_equal(np.column_stack(list(threaded.columns.values())), records[:kept])
