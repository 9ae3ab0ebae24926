"""CAN logs with a DBC: the decoding against cantools', every log format, the column map's names, and the errors."""

import math

import numpy as np
import pytest
from can_drives import COLUMN_MAP, DBC, MOUNTING, STEER_PHASE, STEER_RATE, WHEEL_PHASE, WHEEL_RATE, encode, samples, write
from conftest import run_cli

from vestim.errors import InputError
from vestim.io.can import decode, load_database, read_frames, wanted_signals
from vestim.io.columns import load_column_map
from vestim.io.logs import read_log
from vestim.physics.params import ImuMounting
from vestim.pipeline.sources import load_log

VEHICLE = DBC.parents[1] / "vehicles" / "commonroad_vehicle2.toml"
#: A database of awkward signals: both byte orders, odd lengths and offsets, signed, scaled and offset, a float.
MIXED_DBC = """VERSION ""
NS_ :
BS_:
BU_: A
BO_ 291 Mixed: 8 A
 SG_ LittleUnsigned : 3|12@1+ (0.5,-3) [0|0] "" A
 SG_ LittleSigned : 17|13@1- (0.01,0) [0|0] "" A
 SG_ BigSigned : 14|11@0- (0.2,1) [0|0] "" A
 SG_ BigUnsigned : 39|20@0+ (0.001,0) [0|0] "" A
BO_ 2147484706 Floats: 8 A
 SG_ Single : 0|32@1- (1,0) [0|0] "" A
 SG_ Wide : 32|32@1+ (1,0) [0|0] "" A
"""


def test_the_decoding_equals_cantools_frame_by_frame(tmp_path):
    path = tmp_path / "mixed.dbc"
    path.write_text(MIXED_DBC)
    database = load_database(path, tmp_path / "x.log")
    rng = np.random.default_rng(11)
    payloads = rng.integers(0, 256, size=(400, 8), dtype=np.uint8)
    payloads[:, 0:4] = np.frombuffer(rng.normal(size=400).astype("<f4").tobytes(), dtype=np.uint8).reshape(400, 4)
    from vestim.io.can import CanFrames

    frames = CanFrames(times=np.arange(400.0), payloads=payloads, lengths=np.full(400, 8))
    for message in database.messages:
        for signal in message.signals:
            ours = decode(frames, signal)
            theirs = np.array([database.decode_message(message.name, bytes(row), decode_choices=False)[signal.name] for row in payloads], dtype=float)
            assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-12), signal.name
    short = CanFrames(times=np.arange(2.0), payloads=payloads[:2], lengths=np.array([8, 3]))
    assert np.isnan(decode(short, database.get_message_by_name("Mixed").get_signal_by_name("BigUnsigned"))[1])


@pytest.fixture(scope="module")
def bus_drive(paper_log):
    return paper_log.iloc[:6001].reset_index(drop=True)


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc"])
def test_every_can_log_format_reads_the_drive(bus_drive, tmp_path, vehicle, suffix):
    radius = vehicle.wheel_radius
    path = write(encode(bus_drive, radius, jitter=0.0), tmp_path / f"drive{suffix}")
    log = load_log(path, load_column_map(COLUMN_MAP), vehicle, ImuMounting(**MOUNTING))
    t = log.columns["t"] - (log.columns["t"][0] - 0.01)  # every format's clock starts elsewhere; the base's first sample is 0.01 s
    clean = samples(bus_drive, 100.0)
    assert np.allclose(np.diff(t), 0.01, atol=1e-6)  # the IMU's own samples
    # each within the DBC's resolution (turned by the mounting): 0.001 m/s^2, 0.005 deg/s, 0.1 deg / 15, 0.01 km/h / radius
    for name, tolerance in (("ax", 1.5e-3), ("ay", 1.5e-3), ("yaw_rate", 1e-4)):
        assert np.allclose(log.columns[name], np.interp(t, clean["t"], clean[name]), rtol=0, atol=tolerance), name
    steering, wheels = samples(bus_drive, STEER_RATE, STEER_PHASE), samples(bus_drive, WHEEL_RATE, WHEEL_PHASE)  # their delay taken back
    assert np.allclose(log.columns["steer"], np.interp(t, steering["t"], steering["steer"]), rtol=0, atol=1.2e-4)
    for wheel in ("fl", "fr", "rl", "rr"):
        assert np.allclose(log.columns[f"omega_{wheel}"], np.interp(t, wheels["t"], wheels[f"omega_{wheel}"]), rtol=0, atol=0.01 / 3.6 / radius), wheel


def test_the_four_formats_give_the_same_log(bus_drive, tmp_path, vehicle):
    messages = encode(bus_drive, vehicle.wheel_radius, jitter=0.0)  # the same frames: their times to the microsecond in every format
    logs = [read_log(write(messages, tmp_path / f"drive{suffix}"), load_column_map(COLUMN_MAP), vehicle.wheel_radius) for suffix in (".log", ".asc", ".blf", ".trc")]
    for log in logs[1:]:
        assert len(log) == len(logs[0])
        for name, values in log.columns.items():
            reference = logs[0].columns[name]
            assert np.allclose(values - (values[0] if name == "t" else 0), reference - (reference[0] if name == "t" else 0), rtol=0, atol=1e-5), name


def test_names_from_the_database_and_by_frame_id(tmp_path):
    database = load_database(DBC, tmp_path / "x.log")
    found = wanted_signals(database, {"0x1A0.WhlSpd_FL", "IMU_Rate.YawRate"}, DBC)
    assert found["0x1A0.WhlSpd_FL"][0].name == "WheelSpeeds"
    for names, message in (
        ({"Wheels.WhlSpd_FL"}, "no message 'Wheels'"), ({"WheelSpeeds.FL"}, "has no signal 'FL'"), ({"0x7FF.X"}, "no message with frame id 0x7FF"),
        ({"WhlSpd_FL"}, "Message.Signal"),
    ):  # fmt: skip
        with pytest.raises(InputError, match=message):
            wanted_signals(database, names, DBC)


def test_bad_can_inputs_are_one_line_errors_and_write_nothing(bus_drive, tmp_path, vehicle, capsys):
    log = write(encode(bus_drive.iloc[:1001], vehicle.wheel_radius), tmp_path / "drive.blf")
    text = COLUMN_MAP.read_text().replace('dbc = "../can/vestim_demo.dbc"', f'dbc = "{DBC.as_posix()}"')
    cases = {
        "unparsable": ("BO_ nonsense\n", None, "not a CAN database"),
        "unknown signal": (None, text.replace("IMU_Rate.YawRate", "IMU_Rate.Yaw"), "has no signal 'Yaw'"),
        "no dbc": (None, text.replace(f'dbc = "{DBC.as_posix()}"', ""), "needs its database"),
        "by frame id": (None, text.replace("IMU_Rate.YawRate", "IMU_Rate.RollRate").replace("WheelSpeeds.WhlSpd_FL", "0x1A0.WhlSpd_FL"), None),
        "time column": (None, text + '\n[columns.t]\nname = "t"\n', "time is its messages'"),
    }
    for case, (dbc_text, map_text, message) in cases.items():
        folder = tmp_path / case.replace(" ", "_")
        folder.mkdir()
        dbc = folder / "car.dbc"
        dbc.write_text(DBC.read_text() if dbc_text is None else dbc_text)
        column_map = folder / "map.toml"
        column_map.write_text((map_text or text).replace(DBC.as_posix(), dbc.as_posix()))
        out = folder / "estimate.csv"
        code, stdout, stderr = run_cli(capsys, "estimate", log, "--vehicle", VEHICLE, "--columns", column_map, "--out", out)
        if message is None:  # a message named by its frame id, and a signal that is all zero (RollRate): accepted
            assert code == 0, stderr
            continue
        assert code == 2, (case, stderr)
        assert message in stderr and len(stderr.strip().splitlines()) == 1, (case, stderr)
        assert not out.exists() and not list(folder.glob("estimate*")), case
    broken = tmp_path / "broken.blf"
    broken.write_bytes(b"LOGG" + bytes(200))
    code, _, stderr = run_cli(capsys, "estimate", broken, "--vehicle", VEHICLE, "--columns", tmp_path / "unknown_signal" / "map.toml", "--out", tmp_path / "b.csv")
    assert code == 2 and len(stderr.strip().splitlines()) == 1


def test_a_required_signal_without_frames_is_named(bus_drive, tmp_path, vehicle):
    messages = [message for message in encode(bus_drive.iloc[:1001], vehicle.wheel_radius) if message.arbitration_id != 0x1A0]
    path = write(messages, tmp_path / "drive.log")
    with pytest.raises(InputError, match=r"no samples of 'WheelSpeeds.WhlSpd_FL' \(omega_fl"):
        read_log(path, load_column_map(COLUMN_MAP), vehicle.wheel_radius)
    assert read_frames(path, {0x1A0})[0x1A0].times.size == 0
    assert math.isclose(MOUNTING["pitch"], math.radians(3.0))
