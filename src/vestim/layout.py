"""Every array layout and signal name of vestim, declared once.

The compiled kernels take flat float arrays; the offsets below say where each quantity
sits.  Each layout has its own prefix, and its offsets are derived from its tuple of
field names (so a column header and a kernel offset cannot disagree):

=========  ==========================================  ====================================
prefix     layout                                      names
=========  ==========================================  ====================================
``S_``     plant state                                 :data:`STATE_FIELDS`
``IN_``    one row of a scenario's input table         :data:`INPUT_FIELDS`
``M_``     one measurement row (what an estimator      :data:`MEASUREMENT_FIELDS`
           reads at a sample: ESP sensors, friction)
``E_``     an estimate                                 :data:`ESTIMATE_FIELDS`
``Z_``     the Kalman filters' measurement vector      :data:`FILTER_MEASUREMENT_FIELDS`
``REC_``   one row of a simulation's recording         :data:`RECORD_COLUMNS` (timeseries.csv)
=========  ==========================================  ====================================

Per-wheel quantities are blocks of four entries in the order :data:`WHEELS`; the offset
of a block is the offset of its ``fl`` entry (``M_OMEGA + i`` is wheel ``i``).  The
vehicle-parameter, tyre and scratch arrays of the model are private to
:mod:`vestim.physics.model`, and the observer gains to :mod:`vestim.estimators.smo`.

Conventions: ISO 8855 (x forward, y left, z up; yaw rate > 0 turning left; steer > 0
left), SI units, radians.
"""

from __future__ import annotations

#: Wheel names in kernel order.
WHEELS = ("fl", "fr", "rl", "rr")
#: Number of wheels: the lanes of every per-wheel block.
WHEEL_COUNT = len(WHEELS)


def layout_blocks(layout) -> tuple:
    """``(name, first entry, entries, unit)`` of each block of a layout of ``(name, entries, unit)``, the blocks one after the other.

    The kernels' flat parameter arrays are declared as such layouts (the vehicle's in
    :mod:`vestim.physics.model`, the tyres' in :mod:`vestim.physics.tyre`, the SMO's gains in
    :mod:`vestim.estimators.smo_equations`); their offsets, the C export's names and the vehicle
    file's keys all come from them.
    """
    blocks, first = [], 0
    for name, entries, unit in layout:
        blocks.append((name, first, entries, unit))
        first += entries
    return tuple(blocks)


def per_wheel(name: str) -> tuple[str, ...]:
    """``name_fl, name_fr, name_rl, name_rr``: the signal names of a per-wheel quantity."""
    return tuple(f"{name}_{wheel}" for wheel in WHEELS)


# --- plant state: vx, vy [m/s], yaw rate [rad/s], wheel spin rates [rad/s] ---
STATE_FIELDS = ("vx", "vy", "yaw_rate", *per_wheel("omega"))
S_VX = STATE_FIELDS.index("vx")
S_VY = STATE_FIELDS.index("vy")
S_YAW_RATE = STATE_FIELDS.index("yaw_rate")
S_OMEGA = STATE_FIELDS.index("omega_fl")  # 4 entries
STATE_SIZE = len(STATE_FIELDS)

# --- one row of a scenario's input table ---
# steer [rad, front road-wheel angle], drive torque [N m, > 0 drives], road friction [-],
# brake torque [N m, >= 0, opposes the wheel's rotation]
INPUT_FIELDS = ("steer", *per_wheel("torque"), *per_wheel("mu"), *per_wheel("brake"))
IN_STEER = INPUT_FIELDS.index("steer")
IN_TORQUE = INPUT_FIELDS.index("torque_fl")  # 4 entries
IN_MU = INPUT_FIELDS.index("mu_fl")  # 4 entries
IN_BRAKE = INPUT_FIELDS.index("brake_fl")  # 4 entries
INPUT_SIZE = len(INPUT_FIELDS)

# --- one measurement row: the ESP sensors and the road friction known to the estimator ---
# ax, ay [m/s^2, of the CG], yaw rate [rad/s], wheel spin rates [rad/s], steer [rad],
# friction [-] (paper: Assumption 2)
#: The sensor channels, in the order the sensor models draw their noise.
SENSOR_CHANNELS = ("ax", "ay", "yaw_rate", "steer", *per_wheel("omega"))
MEASUREMENT_FIELDS = ("ax", "ay", "yaw_rate", *per_wheel("omega"), "steer", *per_wheel("mu"))
M_AX = MEASUREMENT_FIELDS.index("ax")
M_AY = MEASUREMENT_FIELDS.index("ay")
M_YAW_RATE = MEASUREMENT_FIELDS.index("yaw_rate")
M_OMEGA = MEASUREMENT_FIELDS.index("omega_fl")  # 4 entries
M_STEER = MEASUREMENT_FIELDS.index("steer")
M_MU = MEASUREMENT_FIELDS.index("mu_fl")  # 4 entries
MEASUREMENT_SIZE = len(MEASUREMENT_FIELDS)

# --- an estimate: vx, vy [m/s], yaw rate [rad/s] ---
ESTIMATE_FIELDS = ("vx", "vy", "yaw_rate")
E_VX = ESTIMATE_FIELDS.index("vx")
E_VY = ESTIMATE_FIELDS.index("vy")
E_YAW_RATE = ESTIMATE_FIELDS.index("yaw_rate")
ESTIMATE_SIZE = len(ESTIMATE_FIELDS)
#: Columns of an estimate table (`vestim estimate`): time, the estimate, sideslip [rad], status.
ESTIMATE_COLUMNS = ("t", *(f"{name}_hat" for name in ESTIMATE_FIELDS), "beta_hat", "status")
#: The quantities an estimate's standard deviation is given for: its state and the sideslip (vestim.estimators.uncertainty).
STD_FIELDS = (*ESTIMATE_FIELDS, "beta")
STD_VX = STD_FIELDS.index("vx")
STD_VY = STD_FIELDS.index("vy")
STD_YAW_RATE = STD_FIELDS.index("yaw_rate")
STD_BETA = STD_FIELDS.index("beta")
STD_SIZE = len(STD_FIELDS)
#: Columns of an estimate table: one standard deviation of vx, vy [m/s], the yaw rate [rad/s] and the sideslip [rad].
STD_COLUMNS = tuple(f"{name}_std" for name in STD_FIELDS)
#: Columns of an estimate table on the friction: what the estimator used per wheel [-], known or estimated.
FRICTION_COLUMNS = (*per_wheel("mu_hat"), "friction_status")
#: Column of an estimate table (`vestim estimate`) that says which leads vx at each sample: ``estimator`` or ``wheels`` (vestim.estimators.safety_net).
VX_SOURCE_COLUMN = "vx_source"
#: Column of an estimate table: the share [-] of the estimator's vy the safety net keeps (vestim.estimators.safety_net).
VY_WEIGHT_COLUMN = "vy_weight"
#: Columns of an estimate table on the sensor offsets removed (``--offsets estimate``): ax, ay [m/s^2], yaw rate [rad/s], steer [rad].
OFFSET_COLUMNS = ("ax_bias_hat", "ay_bias_hat", "yaw_rate_bias_hat", "steer_offset_hat")

# --- several estimators side by side (estimates.parquet of `vestim compare` and `validate`) ---
#: Separates an estimator's name from its column: ``smo.vx_hat``, ``ekf.status``.
ESTIMATOR_SEPARATOR = "."


def estimate_column(estimator: str, column: str) -> str:
    """The side-by-side table's column of ``estimator``'s ``column`` (``vx_hat``, ``status`` ...)."""
    return f"{estimator}{ESTIMATOR_SEPARATOR}{column}"


# --- the Kalman filters' measurement vector z: ax, ay [m/s^2], yaw rate [rad/s], wheel speed [m/s] ---
FILTER_MEASUREMENT_FIELDS = ("ax", "ay", "yaw_rate", "wheel_speed")
Z_AX = FILTER_MEASUREMENT_FIELDS.index("ax")
Z_AY = FILTER_MEASUREMENT_FIELDS.index("ay")
Z_YAW_RATE = FILTER_MEASUREMENT_FIELDS.index("yaw_rate")
Z_WHEEL_SPEED = FILTER_MEASUREMENT_FIELDS.index("wheel_speed")  # R times the mean wheel spin rate
FILTER_MEASUREMENT_SIZE = len(FILTER_MEASUREMENT_FIELDS)

# --- one row of a simulation's recording (the columns of timeseries.csv) ---
#: The leading columns: time and the scenario's inputs at that time.
INPUT_COLUMNS = ("t", *INPUT_FIELDS)
RECORD_COLUMNS = (*INPUT_COLUMNS, "ax", "ay", "yaw_rate", *per_wheel("omega"), "vx", "vy", *(f"{name}_hat" for name in ESTIMATE_FIELDS))
REC_T = RECORD_COLUMNS.index("t")
REC_STEER = RECORD_COLUMNS.index("steer")
REC_TORQUE = RECORD_COLUMNS.index("torque_fl")  # 4 entries
REC_MU = RECORD_COLUMNS.index("mu_fl")  # 4 entries
REC_BRAKE = RECORD_COLUMNS.index("brake_fl")  # 4 entries
REC_AX = RECORD_COLUMNS.index("ax")
REC_AY = RECORD_COLUMNS.index("ay")
REC_YAW_RATE = RECORD_COLUMNS.index("yaw_rate")
REC_OMEGA = RECORD_COLUMNS.index("omega_fl")  # 4 entries
REC_VX = RECORD_COLUMNS.index("vx")
REC_VY = RECORD_COLUMNS.index("vy")
REC_VX_HAT = RECORD_COLUMNS.index("vx_hat")
REC_VY_HAT = RECORD_COLUMNS.index("vy_hat")
REC_YAW_RATE_HAT = RECORD_COLUMNS.index("yaw_rate_hat")
RECORD_SIZE = len(RECORD_COLUMNS)

# --- a recorded drive in vestim's schema (CSV, Parquet, MF4) ---
#: Columns every log needs: time [s] and the sensor channels.
LOG_REQUIRED = ("t", *MEASUREMENT_FIELDS[: MEASUREMENT_FIELDS.index("mu_fl")])
#: Optional columns: the friction under each wheel, a reference vx, vy [m/s].
LOG_OPTIONAL = (*per_wheel("mu"), "vx", "vy")


def _check_blocks() -> None:
    """The per-wheel blocks are contiguous in the order of WHEELS (the kernels index ``BLOCK + i``)."""
    for fields, block in ((STATE_FIELDS, "omega"), (INPUT_FIELDS, "torque"), (INPUT_FIELDS, "mu"), (INPUT_FIELDS, "brake"),
                          (MEASUREMENT_FIELDS, "omega"), (MEASUREMENT_FIELDS, "mu"), (RECORD_COLUMNS, "omega")):  # fmt: skip
        first = fields.index(f"{block}_fl")
        assert fields[first : first + WHEEL_COUNT] == per_wheel(block), block


_check_blocks()
