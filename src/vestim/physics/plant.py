"""Truth plant: scenario inputs and the fixed-step RK4 integrator, compiled.

The plant state is ``vx, vy, yaw_rate, omega_fl..rr`` (layout in :mod:`vestim.physics.model`),
its derivative is :func:`vestim.physics.model.plant_derivative`.  Inputs (steer, drive torques,
road friction and brake torques per wheel) come from a table sampled on a uniform time grid and are
interpolated linearly.

Every kernel here is inlined into its caller (``inline="always"``), and so are the model
kernels they call: the plant's side of the time loop of :mod:`vestim.simulation.loop` has no
calls (no reference counting of the arrays it passes), keeps the wheel loop of
:func:`vestim.physics.model.unit_forces` in SIMD registers and lets the CPU overlap independent
work (the next inputs, the observer) with the plant's chain of RK4 stages.
"""

from __future__ import annotations

from numba import njit

from vestim.layout import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE, STATE_SIZE
from vestim.physics.model import plant_derivative

# rows of the RK4 work array
_K2, _K3, _K4, _STAGE = 0, 1, 2, 3
WORK_ROWS = 4


@njit(cache=True, error_model="numpy", inline="always")
def interpolate_inputs(table, table_dt, t, out):
    """Inputs at time ``t`` [s], linear between the rows of ``table`` (row k at ``k * table_dt``)."""
    last = table.shape[0] - 1
    position = t / table_dt
    if position <= 0.0:
        index, fraction = 0, 0.0
    elif position >= last:
        index, fraction = last - 1, 1.0
    else:
        index = int(position)
        fraction = position - index
    for column in range(INPUT_SIZE):
        low = table[index, column]
        out[column] = low + fraction * (table[index + 1, column] - low)


@njit(cache=True, error_model="numpy", inline="always")
def input_derivative(vehicle, tyre, state, inputs, unit, out):
    """:func:`vestim.physics.model.plant_derivative` with the inputs of one input row; returns ``(ax, ay)``."""
    return plant_derivative(
        vehicle, tyre, state, inputs[IN_STEER], inputs[IN_TORQUE : IN_TORQUE + 4], inputs[IN_BRAKE : IN_BRAKE + 4],
        inputs[IN_MU : IN_MU + 4], unit, out,
    )


@njit(cache=True, error_model="numpy", inline="always")
def rk4_step(vehicle, tyre, dt, state, k1, middle_inputs, end_inputs, work, unit):
    """Advance ``state`` in place by one classical Runge-Kutta step of ``dt`` [s].

    Parameters
    ----------
    vehicle, tyre : the truth vehicle's kernel arrays
    dt : float
        Step [s].
    state : float64[STATE_SIZE]
        The state at the step's start ``t``, advanced in place to ``t + dt``.
    k1 : float64[STATE_SIZE]
        The derivative at ``(t, state)``, already computed by the caller (it also gives
        the sensor outputs at ``t``).
    middle_inputs, end_inputs : float64[INPUT_SIZE]
        The inputs at ``t + dt/2`` (stages 2 and 3) and at ``t + dt`` (stage 4), from
        :func:`interpolate_inputs`: the caller interpolates each once (and the end row is
        the next step's start row).
    work : float64[WORK_ROWS, STATE_SIZE]
        Scratch.
    unit : float64[UNIT_SIZE]
        Scratch (:func:`vestim.physics.model.unit_scratch`).
    """
    k2 = work[_K2]
    k3 = work[_K3]
    k4 = work[_K4]
    stage = work[_STAGE]
    half = 0.5 * dt
    for i in range(STATE_SIZE):
        stage[i] = state[i] + half * k1[i]
    input_derivative(vehicle, tyre, stage, middle_inputs, unit, k2)
    for i in range(STATE_SIZE):
        stage[i] = state[i] + half * k2[i]
    input_derivative(vehicle, tyre, stage, middle_inputs, unit, k3)
    for i in range(STATE_SIZE):
        stage[i] = state[i] + dt * k3[i]
    input_derivative(vehicle, tyre, stage, end_inputs, unit, k4)
    sixth = dt / 6.0
    for i in range(STATE_SIZE):
        state[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


__all__ = ["WORK_ROWS", "input_derivative", "interpolate_inputs", "rk4_step"]
