"""Truth plant and observer together: the paper's simulation study.

The time loop runs compiled, in chunks: :func:`_plant_chunk` advances the plant (each step
evaluates the derivative at the step's start, which also gives the sensor signals at that
time, records a row when one is due, stores the observer's sample when one is due - at
every plant step by default, as in the paper, or at ``observer_rate`` with the samples
held in between - and advances the plant by RK4); :func:`_observer_chunk` then runs the
observer over that chunk's samples, in a second thread while the plant runs the next
chunk (the two use two cores; the results are those of running them one after the
other).  Recording is decimated into a preallocated array, so logging does not slow
the loop.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from vestim.checks import is_number
from vestim.constants import PAPER_STEP, RECORD_INTERVAL, SCORE_FROM
from vestim.errors import InputError
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.estimators.smo_equations import gains_array, guarded_smo_step
from vestim.layout import (
    E_VX,
    E_VY,
    E_YAW_RATE,
    IN_BRAKE,
    IN_MU,
    IN_STEER,
    IN_TORQUE,
    INPUT_COLUMNS,
    INPUT_SIZE,
    M_AX,
    M_AY,
    M_MU,
    M_OMEGA,
    M_STEER,
    M_YAW_RATE,
    MEASUREMENT_SIZE,
    REC_AX,
    REC_AY,
    REC_BRAKE,
    REC_MU,
    REC_OMEGA,
    REC_STEER,
    REC_T,
    REC_TORQUE,
    REC_VX,
    REC_VX_HAT,
    REC_VY,
    REC_VY_HAT,
    REC_YAW_RATE,
    REC_YAW_RATE_HAT,
    RECORD_COLUMNS,
    RECORD_SIZE,
    S_OMEGA,
    S_VX,
    S_VY,
    S_YAW_RATE,
    STATE_SIZE,
)  # fmt: skip
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import ObserverGains, Vehicle, default_vehicle
from vestim.physics.plant import WORK_ROWS, input_derivative, interpolate_inputs, rk4_step
from vestim.plots import plot_simulation
from vestim.simulation.scenarios import INPUT_TABLE_STEP, MAX_PLANT_STEP, Scenario, check_finite_truth

#: The estimator the time loop runs beside the plant (the paper's observer, at every plant step).
LOOP_ESTIMATOR = SMO_NAME
#: The time loop runs in about this many compiled chunks: the progress bar moves between them,
#: and the observer runs one chunk behind the plant (so the last chunk's observer work is not
#: overlapped).  Few chunks: each boundary needs the GIL, which a thread importing the writers
#: (:func:`vestim.jobs.run.run_and_write`) may hold for up to the interpreter's switch interval.
CHUNK_COUNT = 64
#: Bounds of a chunk [plant steps]: a chunk of at least ~2 ms of computation (the Python
#: between chunks is ~50 us), and of at most ~0.1 s (the progress bar still moves).
MIN_CHUNK_STEPS = 2_000
MAX_CHUNK_STEPS = 100_000



@njit(cache=True, inline="always")
def _steps_to_next(step, every):
    """Steps from ``step`` to the next multiple of ``every`` (0 if ``step`` is one)."""
    return (every - step % every) % every


@njit(cache=True, inline="always")
def _count_down(countdown, every):
    """The countdown of :func:`_steps_to_next` one step later (restarting at ``every - 1`` after 0)."""
    return every - 1 if countdown == 0 else countdown - 1


@njit(cache=True, inline="always")
def _record_inputs(row, t, inputs):
    """The input columns of a record row: time and the inputs at that time (:data:`INPUT_COLUMNS`)."""
    row[REC_T] = t
    row[REC_STEER] = inputs[IN_STEER]
    for wheel in range(4):
        row[REC_TORQUE + wheel] = inputs[IN_TORQUE + wheel]
        row[REC_MU + wheel] = inputs[IN_MU + wheel]
        row[REC_BRAKE + wheel] = inputs[IN_BRAKE + wheel]


@njit(cache=True, error_model="numpy")
def _input_records(table, table_dt, dt, record_every, records):
    """The input columns of every row of ``records`` (row k at plant step ``k * record_every``), as :func:`_plant_chunk` records them."""
    inputs = np.empty(INPUT_SIZE)
    for index in range(records.shape[0]):
        step = index * record_every
        t = step * dt
        interpolate_inputs(table, table_dt, t, inputs)
        _record_inputs(records[index], t, inputs)


def recorded_inputs(scenario: Scenario, dt: float = PAPER_STEP, record_interval: float = RECORD_INTERVAL) -> dict:
    """The columns :data:`INPUT_COLUMNS` that :func:`run_scenario` will record, known before the run.

    The same values, bit for bit: the inputs are interpolated by the same kernel at the same
    times.  `vestim run` draws the figures of the inputs from them while the simulation runs.
    """
    record_every = _steps_per(record_interval, dt, "record interval")
    records = np.empty((_record_rows(_step_total(scenario, dt), record_every), len(INPUT_COLUMNS)))
    _input_records(scenario.input_table(), INPUT_TABLE_STEP, dt, record_every, records)
    return {name: np.ascontiguousarray(records[:, index]) for index, name in enumerate(INPUT_COLUMNS)}


@njit(cache=True, error_model="numpy", nogil=True)
def _plant_chunk(
    truth, table, table_dt, observer_friction, observer_told, state, first_step, step_count, dt, observer_every, record_every,
    records, record_index, samples,
):  # fmt: skip
    """Run ``step_count`` plant steps from step ``first_step``; return the next record index.

    ``truth`` is the truth vehicle's (vehicle, tyre) kernel-array pair; ``state`` is
    advanced in place.  Each step evaluates the derivative at the step's start (which gives
    the sensor signals at that time), records the truth columns of a row when one is due,
    writes the observer's sample into the next row of ``samples`` when one is due, and
    advances the plant by RK4, the inputs interpolated twice per step (at the middle and
    the end; the end row is the next step's start row).  Every kernel of a step is inlined
    here (see :mod:`vestim.physics.plant`).  Record and sample steps are counted down rather than
    tested with a modulo.
    """
    truth_vehicle, truth_tyre = truth
    k1 = np.empty(STATE_SIZE)
    work = np.empty((WORK_ROWS, STATE_SIZE))
    inputs = np.empty(INPUT_SIZE)
    middle_inputs = np.empty(INPUT_SIZE)
    end_inputs = np.empty(INPUT_SIZE)
    unit = unit_scratch()
    interpolate_inputs(table, table_dt, first_step * dt, inputs)
    record_countdown = _steps_to_next(first_step, record_every)
    observer_countdown = _steps_to_next(first_step, observer_every)
    sample = 0
    for step in range(first_step, first_step + step_count):
        t = step * dt
        ax, ay = input_derivative(truth_vehicle, truth_tyre, state, inputs, unit, k1)
        if record_countdown == 0 and record_index < records.shape[0]:
            row = records[record_index]
            _record_inputs(row, t, inputs)
            for wheel in range(4):
                row[REC_OMEGA + wheel] = state[S_OMEGA + wheel]
            row[REC_AX] = ax
            row[REC_AY] = ay
            row[REC_YAW_RATE] = state[S_YAW_RATE]
            row[REC_VX] = state[S_VX]
            row[REC_VY] = state[S_VY]
            record_index += 1
        record_countdown = _count_down(record_countdown, record_every)
        if observer_countdown == 0:
            measurement = samples[sample]
            measurement[M_AX] = ax
            measurement[M_AY] = ay
            measurement[M_YAW_RATE] = state[S_YAW_RATE]
            for wheel in range(4):
                measurement[M_OMEGA + wheel] = state[S_OMEGA + wheel]
                road = inputs[IN_MU + wheel] if math.isnan(observer_told) else observer_told
                measurement[M_MU + wheel] = observer_friction * road
            measurement[M_STEER] = inputs[IN_STEER]
            sample += 1
        observer_countdown = _count_down(observer_countdown, observer_every)
        interpolate_inputs(table, table_dt, (step + 0.5) * dt, middle_inputs)
        interpolate_inputs(table, table_dt, (step + 1) * dt, end_inputs)
        rk4_step(truth_vehicle, truth_tyre, dt, state, k1, middle_inputs, end_inputs, work, unit)
        inputs, end_inputs = end_inputs, inputs  # the end row is the next step's start row
    return record_index


def _told(scenario: Scenario) -> float:
    """The friction the scenario's observer is told on every wheel, NaN for the road's (the compiled loop's form)."""
    return math.nan if scenario.observer_told_friction is None else scenario.observer_told_friction


@njit(cache=True, error_model="numpy", nogil=True)
def _observer_chunk(observer, gains, samples, estimate, first_step, step_count, dt, observer_every, record_every, records, record_index):
    """The observer over the plant steps of one :func:`_plant_chunk`; returns the next record index.

    Walks the same steps: where a row was recorded it writes the estimate columns (the
    estimate before that step's sample, as the sensors' time series are at the step's
    start), where a sample was taken it advances ``estimate`` in place by one guarded step
    of ``observer_every * dt`` with it (:func:`~vestim.estimators.smo_equations.guarded_smo_step`).
    """
    observer_vehicle, observer_tyre = observer
    unit = unit_scratch()
    observer_dt = observer_every * dt
    record_countdown = _steps_to_next(first_step, record_every)
    observer_countdown = _steps_to_next(first_step, observer_every)
    sample = 0
    vx_hat, vy_hat, yaw_rate_hat = estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE]  # in registers
    for _ in range(step_count):
        if record_countdown == 0 and record_index < records.shape[0]:
            row = records[record_index]
            row[REC_VX_HAT] = vx_hat
            row[REC_VY_HAT] = vy_hat
            row[REC_YAW_RATE_HAT] = yaw_rate_hat
            record_index += 1
        record_countdown = _count_down(record_countdown, record_every)
        if observer_countdown == 0:
            vx_hat, vy_hat, yaw_rate_hat, _ = guarded_smo_step(
                observer_vehicle, observer_tyre, gains, vx_hat, vy_hat, yaw_rate_hat, samples[sample], observer_dt, unit
            )
            sample += 1
        observer_countdown = _count_down(observer_countdown, observer_every)
    estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE] = vx_hat, vy_hat, yaw_rate_hat
    return record_index


@dataclass(frozen=True)
class SimulationResult:
    """Recorded time series of a scenario run (truth, sensors, estimates)."""

    scenario: str
    columns: dict  # column name -> float64 array, in the order of RECORD_COLUMNS
    dt: float  # plant step [s]
    observer_rate: float | None  # Hz, None: at every plant step
    wall_time: float  # s, simulation only
    estimator: str = LOOP_ESTIMATOR  # what made the *_hat columns (vestim.jobs.run.replace_estimates may remake them)

    def to_pandas(self):
        """The time series as a DataFrame (columns as in :data:`RECORD_COLUMNS`)."""
        import pandas as pd

        return pd.DataFrame(self.columns)

    def check_finite_truth(self) -> None:
        """:func:`~vestim.simulation.scenarios.check_finite_truth` of the run's columns."""
        check_finite_truth(self.columns, self.scenario)

    def metrics(self, t_from: float = SCORE_FROM) -> dict:
        """RMSE, max abs error and convergence time of the estimates (see :mod:`vestim.metrics`)."""
        from vestim.metrics import estimation_metrics

        return estimation_metrics(self.columns, t_from=t_from)

    def plot(self, directory):
        """Write the paper-style figures into ``directory``; returns their paths."""
        return plot_simulation(self, directory)


def _step_total(scenario: Scenario, dt: float) -> int:
    """Plant steps of a run of ``scenario`` (steps 0 .. this one)."""
    return int(round(scenario.duration / dt))


def _record_rows(step_total: int, record_every: int) -> int:
    """Rows a run records: plant steps 0, ``record_every``, ... up to ``step_total``."""
    return step_total // record_every + 1


def _steps_per(interval: float, dt: float, what: str) -> int:
    ratio = interval / dt
    count = int(round(ratio))
    if count < 1 or abs(ratio - count) > 1e-6 * max(1.0, ratio):
        raise InputError(f"{what} ({interval:g} s) must be a whole multiple of the plant step dt = {dt:g} s")
    return count


def _step_counts(dt: float, observer_rate: float | None, record_interval: float) -> tuple[int, int]:
    """Plant steps per recorded row and per observer sample; an :class:`InputError` for a step that does not fit."""
    if not (is_number(dt) and 0.0 < dt <= MAX_PLANT_STEP):
        raise InputError(f"plant step dt must be a number in (0, {MAX_PLANT_STEP:g}] s, got {dt!r}")
    if dt > INPUT_TABLE_STEP:
        raise InputError(f"plant step dt = {dt:g} s must not exceed the input table step {INPUT_TABLE_STEP:g} s")
    record_every = _steps_per(record_interval, dt, "record interval")
    if observer_rate is None:
        return record_every, 1
    if not (is_number(observer_rate) and observer_rate > 0):
        raise InputError(f"observer rate must be a positive number of Hz, got {observer_rate!r}")
    return record_every, _steps_per(1.0 / observer_rate, dt, "observer period 1/rate")


def _initial_state(scenario: Scenario, vehicle: Vehicle) -> np.ndarray:
    """The plant's initial state: the scenario's chassis state, the wheels free rolling."""
    state = np.zeros(STATE_SIZE)
    state[S_VX], state[S_VY], state[S_YAW_RATE] = scenario.truth_initial
    state[S_OMEGA : S_OMEGA + 4] = scenario.truth_initial[0] / vehicle.wheel_radius
    return state


def _observer_work(scenario: Scenario, vehicle: Vehicle, gains, dt: float, observer_every: int, record_every: int, records):
    """The in-loop observer's work on one plant chunk: ``work(samples, step, count, record_index)``, its estimate carried from chunk to chunk."""
    params = kernel_parameters(scenario.observer_vehicle(vehicle))
    gains_flat = gains_array(scenario.gains if gains is None else gains)
    estimate = np.array(scenario.observer_initial, dtype=float)

    def work(samples, step, count, record_index):
        return _observer_chunk((params.vehicle, params.tyre), gains_flat, samples, estimate, step, count, dt, observer_every, record_every, records, record_index)

    return work


def run_scenario(
    scenario: Scenario,
    vehicle: Vehicle | None = None,
    gains: ObserverGains | None = None,
    dt: float = PAPER_STEP,
    observer_rate: float | None = None,
    record_interval: float = RECORD_INTERVAL,
    progress: Callable[[float], None] | None = None,
    observer: bool = True,
) -> SimulationResult:
    """Simulate ``scenario`` with the truth plant and the sliding mode observer.

    Parameters
    ----------
    scenario : Scenario
        See :mod:`vestim.simulation.scenarios`.
    vehicle : Vehicle, optional
        The truth vehicle (default :func:`vestim.physics.params.default_vehicle`).  The observer's
        vehicle is ``scenario.observer_vehicle(vehicle)``.
    gains : ObserverGains, optional
        Observer gains (default: the scenario's).
    dt : float
        Plant step [s] (default the paper's 5 us), RK4.
    observer_rate : float, optional
        Sensor rate [Hz] at which the observer runs, measurements held in between.
        ``1 / observer_rate`` must be a whole number of plant steps.  Default: every step.
    record_interval : float
        Spacing of the recorded rows [s], a whole number of plant steps.
    progress : callable, optional
        Called with the fraction done (0..1) between compiled chunks.
    observer : bool
        False: the plant alone, its ``*_hat`` columns left NaN (for callers that estimate
        afterwards, on the recorded sensors: it saves the observer's thread a core).
    """
    record_every, observer_every = _step_counts(scenario.check_plant_step(dt), observer_rate, record_interval)
    vehicle = default_vehicle() if vehicle is None else vehicle
    truth = kernel_parameters(vehicle)
    table = scenario.input_table()
    step_total = _step_total(scenario, dt)
    records = np.full((_record_rows(step_total, record_every), RECORD_SIZE), np.nan)
    state = _initial_state(scenario, vehicle)
    observe = _observer_work(scenario, vehicle, gains, dt, observer_every, record_every, records) if observer else None
    # record and observer timing use the absolute step, whatever the chunks
    chunk_steps = min(step_total + 1, MAX_CHUNK_STEPS, max(MIN_CHUNK_STEPS, -(-(step_total + 1) // CHUNK_COUNT)))
    # the plant runs chunk i while a second thread runs the observer over chunk i - 1 (both
    # compiled without the GIL): the observer needs only the plant's samples, the plant
    # nothing of the observer's, so the two chains of work overlap on two cores.  Two
    # sample buffers alternate; the two write different columns of the records.
    sample_buffers = [np.empty((chunk_steps // observer_every + 1, MEASUREMENT_SIZE)) for _ in range(2)]
    started = time.perf_counter()
    record_index = 0
    step = 0
    pending = None  # the observer's work on the previous chunk
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="vestim-observer") as observer_thread:
        while step <= step_total:
            count = min(chunk_steps, step_total + 1 - step)
            samples = sample_buffers[(step // chunk_steps) % 2]
            next_record_index = _plant_chunk(
                (truth.vehicle, truth.tyre), table, INPUT_TABLE_STEP, scenario.observer_friction, _told(scenario), state, step, count, dt,
                observer_every, record_every, records, record_index, samples,
            )  # fmt: skip
            if pending is not None:
                pending.result()  # the buffer the next plant chunk will write is free again
            if observe is not None:
                pending = observer_thread.submit(observe, samples, step, count, record_index)
            record_index = next_record_index
            step += count
            if progress is not None:
                progress(min(step / (step_total + 1), 1.0))
        if pending is not None:
            pending.result()
    wall_time = time.perf_counter() - started
    records = records[:record_index]
    return SimulationResult(
        scenario=scenario.name,
        columns={name: np.ascontiguousarray(records[:, index]) for index, name in enumerate(RECORD_COLUMNS)},
        dt=dt,
        observer_rate=observer_rate,
        wall_time=wall_time,
    )
