"""ROS 2 bags and MCAP files: topic.field.path names, the file's own message types, header stamps, the errors."""

import numpy as np
import pytest
from can_drives import CAN_DELAY, MOUNTING, STEERING_RATIO, WHEEL_PHASE, WHEEL_RATE, samples, write_mcap
from conftest import run_cli

from vestim.errors import InputError
from vestim.io.columns import load_column_map
from vestim.io.logs import read_log
from vestim.physics.params import ImuMounting
from vestim.pipeline.sources import load_log

VEHICLE = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples" / "vehicles" / "commonroad_vehicle2.toml"


def column_map_text(delay: float = CAN_DELAY) -> str:
    text = [
        '[columns.ax]\nname = "/imu/data.linear_acceleration.x"', '[columns.ay]\nname = "/imu/data.linear_acceleration.y"',
        '[columns.yaw_rate]\nname = "/imu/data.angular_velocity.z"',
        f'[columns.steer]\nname = "/vehicle/steering.steering_wheel_angle"\nsteering_ratio = {STEERING_RATIO}\ndelay = {delay}',
    ]  # fmt: skip
    text += [f'[columns.omega_{w}]\nname = "/vehicle/wheel_speeds.{w}"\nunit = "m/s"\ndelay = {delay}' for w in ("fl", "fr", "rl", "rr")]
    return "\n".join(text) + "\n"


@pytest.fixture(scope="module")
def mcap_drive(paper_log, tmp_path_factory, vehicle):
    folder = tmp_path_factory.mktemp("mcap")
    drive = paper_log.iloc[:5001].reset_index(drop=True)
    (folder / "map.toml").write_text(column_map_text())
    return drive, write_mcap(drive, folder / "drive.mcap", vehicle.wheel_radius), folder / "map.toml"


def test_an_mcap_file_of_ros2_messages_reads_the_drive(mcap_drive, vehicle):
    drive, path, column_map = mcap_drive
    log = load_log(path, load_column_map(column_map), vehicle, ImuMounting(**MOUNTING))
    t = log.columns["t"] - 1.0  # the drive starts at 1 s of the file's clock; the IMU's header stamps are its times
    imu = samples(drive, 100.0)
    assert np.allclose(np.diff(t), 0.01, atol=1e-9) and t[0] == pytest.approx(0.01)  # from the first time every signal has
    for name in ("ax", "ay", "yaw_rate"):
        assert np.allclose(log.columns[name], np.interp(t, imu["t"], imu[name]), rtol=0, atol=1e-9), name
    wheels = samples(drive, WHEEL_RATE, WHEEL_PHASE)
    assert np.allclose(log.columns["omega_rl"], np.interp(t, wheels["t"], wheels["omega_rl"]), rtol=0, atol=1e-9)


def test_a_ros2_bag_reads_as_its_mcap(mcap_drive, tmp_path):
    """The same messages in a rosbag2 folder (sqlite3 storage), written with rosbags: the same log."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    _, path, column_map = mcap_drive
    bag = tmp_path / "bag"
    with open(path, "rb") as handle, Writer(bag, version=8) as writer:
        reader = make_reader(handle)
        connections = {}
        for schema, channel, message in reader.iter_messages():
            if channel.id not in connections:
                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(schema.data.decode(), schema.name))
                connections[channel.id] = writer.add_connection(channel.topic, schema.name, typestore=store)
            writer.write(connections[channel.id], message.log_time, message.data)
    a, b = read_log(path, load_column_map(column_map), wheel_radius=0.3), read_log(bag, load_column_map(column_map), wheel_radius=0.3)
    for name in a.columns:
        assert np.array_equal(a.columns[name], b.columns[name]), name


def test_bad_ros_inputs_are_one_line_errors(mcap_drive, tmp_path, capsys):
    _, path, column_map = mcap_drive
    for old, new, message in (
        ("/imu/data.linear_acceleration.x", "/imu/raw.linear_acceleration.x", "names no topic"),
        ("/imu/data.linear_acceleration.x", "/imu/data.linear_acceleration.w", "no field 'w'"),
        ("/imu/data.linear_acceleration.x", "/imu/data.header", "not a field|not a number"),
    ):  # fmt: skip
        bad = tmp_path / "bad.toml"
        bad.write_text(column_map.read_text().replace(old, new))
        with pytest.raises(InputError, match=message):
            read_log(path, load_column_map(bad), wheel_radius=0.3)
        out = tmp_path / "estimate.csv"
        code, _, stderr = run_cli(capsys, "estimate", path, "--vehicle", VEHICLE, "--columns", bad, "--out", out)
        assert code == 2 and len(stderr.strip().splitlines()) == 1 and not out.exists(), stderr
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    with pytest.raises(InputError, match="not a readable MCAP file"):
        read_log(broken, load_column_map(column_map), wheel_radius=0.3)
