"""A drive as a car's bus records it: CAN frames from a DBC, at the rates and delays of a real car, and as ROS 2 messages in MCAP.

``encode`` turns a drive in vestim's schema (truth inputs at 1 kHz, e.g. a CommonRoad drive of
tests/commonroad_drives.py) into what a test drive produces: an IMU at 100 Hz mounted turned
(roll, pitch, yaw) so gravity leaks into its accelerometers, the steering-wheel angle at 100 Hz
and the wheel speeds at 50 Hz on CAN, quantised by the DBC's scales, each frame stamped
``CAN_DELAY`` after the IMU's sample of the same moment, with a little jitter.  The frames are
encoded by cantools from examples/can/vestim_demo.dbc and written by python-can (candump ``.log``,
Vector ``.asc`` and ``.blf``); ``write_mcap`` writes the same drive as ROS 2 messages
(``sensor_msgs/msg/Imu`` and two messages of the file's own types) in MCAP.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vestim.physics.mounting import body_to_imu

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: The demonstration car's CAN database.
DBC = EXAMPLES / "can" / "vestim_demo.dbc"
#: The column map of a log of that database.
COLUMN_MAP = EXAMPLES / "columns" / "can_dbc.toml"
#: The IMU's mounting in the acceptance drive [rad]: 1 deg roll, 3 deg pitch, 1 deg yaw.
MOUNTING = {"roll": math.radians(1.0), "pitch": math.radians(3.0), "yaw": math.radians(1.0)}
#: How late the CAN frames of the wheel speeds and the steering are stamped against the IMU [s].
CAN_DELAY = 0.04
#: Rates [Hz]: the IMU, the steering and the wheel speeds.
IMU_RATE, STEER_RATE, WHEEL_RATE = 100.0, 100.0, 50.0
#: The demonstration car's steering ratio and dynamic wheel radius [m] (as examples/columns/can_dbc.toml has them).
STEERING_RATIO = 15.0


def samples(frame, rate: float, start: float = 0.0):
    """The rows of a 1 kHz drive at ``rate`` (every ``1000 / rate``-th row from ``start`` s)."""
    t = frame["t"].to_numpy()
    stride = int(round(1.0 / (rate * float(np.median(np.diff(t))))))
    first = int(round(start / float(np.median(np.diff(t)))))
    return frame.iloc[first::stride]


#: The first sample of the steering and of the wheel speeds after the IMU's first [s] (the bus's messages are not in step).
STEER_PHASE, WHEEL_PHASE = 0.003, 0.007
#: The largest random lateness of a CAN frame beyond its delay [s] (bus arbitration, the logger).
JITTER = 0.002


def encode(frame, wheel_radius: float, mounting: dict = MOUNTING, delay: float = CAN_DELAY, seed: int = 7, start: float = 1.0, jitter: float = JITTER):
    """The frames (python-can messages, in time order) of a drive in vestim's schema (module docstring).

    The log's time starts at ``start`` s (a bus log's clock is not the drive's).
    """
    import can
    import cantools

    database = cantools.database.load_file(str(DBC))
    rng = np.random.default_rng(seed)
    messages = []

    def add(name: str, time: float, values: dict):
        message = database.get_message_by_name(name)
        data = message.encode(values, scaling=True, strict=False)
        messages.append(can.Message(timestamp=time, arbitration_id=message.frame_id, data=data, is_extended_id=False, channel="can0"))

    imu = samples(frame, IMU_RATE)
    ax, ay, az, yaw_rate = body_to_imu(imu["ax"].to_numpy(), imu["ay"].to_numpy(), imu["yaw_rate"].to_numpy(), **mounting)
    for k, time in enumerate(imu["t"].to_numpy()):
        add("IMU_Accel", start + time, {"AccelX": ax[k], "AccelY": ay[k], "AccelZ": az[k]})
        add("IMU_Rate", start + time, {"YawRate": math.degrees(yaw_rate[k]), "RollRate": 0.0})
    steering = samples(frame, STEER_RATE, STEER_PHASE)
    for time, steer in zip(steering["t"].to_numpy(), steering["steer"].to_numpy()):
        add("Steering", start + time + delay + rng.uniform(0.0, jitter), {"SteeringWheelAngle": math.degrees(steer) * STEERING_RATIO, "SteeringSpeed": 0.0})
    wheels = samples(frame, WHEEL_RATE, WHEEL_PHASE)
    for _, row in wheels.iterrows():
        speeds = {f"WhlSpd_{w.upper()}": row[f"omega_{w}"] * wheel_radius * 3.6 for w in ("fl", "fr", "rl", "rr")}
        add("WheelSpeeds", start + row["t"] + delay + rng.uniform(0.0, jitter), speeds)
    messages.sort(key=lambda message: message.timestamp)
    return messages


def write(messages, path: Path) -> Path:
    """The frames as a CAN log of ``path``'s format (``.log`` candump, ``.asc``, ``.blf``, ``.trc``: python-can's writer of the suffix)."""
    import can

    with can.Logger(str(path)) as logger:
        for message in messages:
            logger.on_message_received(message)
    return path


#: The MCAP file's own message types (their definitions are stored in the file).
WHEEL_SPEEDS_MSG = "float64 fl\nfloat64 fr\nfloat64 rl\nfloat64 rr\n"
STEERING_MSG = "builtin_interfaces/Time stamp\nfloat64 steering_wheel_angle\n"


def write_mcap(frame, path: Path, wheel_radius: float, mounting: dict = MOUNTING, delay: float = CAN_DELAY, start: float = 1.0) -> Path:
    """The drive as ROS 2 messages in MCAP: ``/imu/data`` (sensor_msgs/msg/Imu, header stamped), ``/vehicle/wheel_speeds`` and ``/vehicle/steering`` (the file's own types, logged late by ``delay``)."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register({**get_types_from_msg(WHEEL_SPEEDS_MSG, "vestim_demo/msg/WheelSpeeds"), **get_types_from_msg(STEERING_MSG, "vestim_demo/msg/Steering")})
    imu_type = store.types["sensor_msgs/msg/Imu"]
    header_type, time_type = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    quaternion, vector = store.types["geometry_msgs/msg/Quaternion"], store.types["geometry_msgs/msg/Vector3"]
    wheels_type, steering_type = store.types["vestim_demo/msg/WheelSpeeds"], store.types["vestim_demo/msg/Steering"]
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="ros2", library="vestim tests")
        channels = {}
        for topic, name in (("/imu/data", "sensor_msgs/msg/Imu"), ("/vehicle/wheel_speeds", "vestim_demo/msg/WheelSpeeds"), ("/vehicle/steering", "vestim_demo/msg/Steering")):
            schema = writer.register_schema(name=name, encoding="ros2msg", data=store.generate_msgdef(name)[0].encode())
            channels[topic] = (writer.register_channel(topic=topic, message_encoding="cdr", schema_id=schema), name)
        records = []

        def stamp(time):
            return time_type(sec=int(time // 1), nanosec=int(round((time % 1) * 1e9)) % 1_000_000_000)

        imu = samples(frame, IMU_RATE)
        ax, ay, az, yaw_rate = body_to_imu(imu["ax"].to_numpy(), imu["ay"].to_numpy(), imu["yaw_rate"].to_numpy(), **mounting)
        zero = np.zeros(9)
        for k, time in enumerate(imu["t"].to_numpy()):
            message = imu_type(
                header=header_type(stamp=stamp(start + time), frame_id="imu"), orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=zero,
                angular_velocity=vector(x=0.0, y=0.0, z=float(yaw_rate[k])), angular_velocity_covariance=zero,
                linear_acceleration=vector(x=float(ax[k]), y=float(ay[k]), z=float(az[k])), linear_acceleration_covariance=zero,
            )
            records.append((start + time + 0.001, "/imu/data", message))
        wheels = samples(frame, WHEEL_RATE, WHEEL_PHASE)
        for _, row in wheels.iterrows():
            records.append((start + row["t"] + delay, "/vehicle/wheel_speeds", wheels_type(**{w: float(row[f"omega_{w}"] * wheel_radius) for w in ("fl", "fr", "rl", "rr")})))
        steering = samples(frame, STEER_RATE, STEER_PHASE)
        for time, steer in zip(steering["t"].to_numpy(), steering["steer"].to_numpy()):
            records.append((start + time + delay, "/vehicle/steering", steering_type(stamp=stamp(0.0), steering_wheel_angle=float(steer) * STEERING_RATIO)))
        records.sort(key=lambda record: record[0])
        for sequence, (time, topic, message) in enumerate(records):
            channel, name = channels[topic]
            nanoseconds = int(round(time * 1e9))
            writer.add_message(channel_id=channel, log_time=nanoseconds, publish_time=nanoseconds, data=store.serialize_cdr(message, name), sequence=sequence)
        writer.finish()
    return path
