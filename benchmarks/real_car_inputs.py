"""Real-car inputs: CommonRoad drives recorded as a car's bus would, through vestim, against the same drives given clean.

Each drive of CommonRoad's multi-body vehicle 2 (tests/commonroad_drives.py) is encoded with
examples/can/vestim_demo.dbc (tests/can_drives.py): the IMU at 100 Hz mounted 1 deg rolled,
3 deg pitched and 1 deg yawed with gravity, the steering at 100 Hz and the wheel speeds at 50 Hz
on CAN, stamped 40 ms after the IMU (plus up to 2 ms of jitter), quantised by the DBC; written as
candump, ASC, BLF and MCAP (ROS 2 messages).  Three tables:

1. each file through the estimator (SMO, vestim's defaults) with the DBC's column map (delay 0.04,
   ``linear`` or ``hold``) and the vehicle file with the mounting, against the same drive given
   clean, aligned, in the body's axes at 100 Hz: the RMS difference of vx and vy (t >= 2 s);
2. `vestim calibrate` on the 30-s calibration drive of each of CommonRoad's three cars (BLF, the
   delays left out of the map): the mounting's and the delay's errors (delay 40 ms);
3. ``--throughput``: 1 h of CAN at 1,000 frames/s (the drive's 350 frames/s of ours and 650 of
   other ids) through `vestim estimate`, per format: frames decoded per second (reading and
   decoding on one core) and the peak memory of the process.

    python benchmarks/real_car_inputs.py [--throughput] [--cache DIR]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import can_drives  # noqa: E402
from large_log import measured  # noqa: E402  (this folder's: the wall time and peak memory of a command)
import commonroad_drives  # noqa: E402

from vestim.analysis.mounting import calibrate_mounting  # noqa: E402
from vestim.io.columns import load_column_map  # noqa: E402
from vestim.physics.params import ImuMounting, load_vehicle_file, vehicle_from_dict  # noqa: E402
from vestim.pipeline.log_estimate import estimate  # noqa: E402
from vestim.pipeline.sources import load_log  # noqa: E402

VEHICLE = ROOT / "examples" / "vehicles" / "commonroad_vehicle2.toml"
DRIVES = {"calibration-drive": commonroad_drives.calibration_drive, **commonroad_drives.DRIVES}
FORMATS = (".log", ".asc", ".blf", ".mcap")
#: The MCAP file's column map (its topics and fields; the wheel speeds in m/s).
MCAP_MAP = "\n".join(
    ['[columns.ax]\nname = "/imu/data.linear_acceleration.x"', '[columns.ay]\nname = "/imu/data.linear_acceleration.y"',
     '[columns.yaw_rate]\nname = "/imu/data.angular_velocity.z"',
     f'[columns.steer]\nname = "/vehicle/steering.steering_wheel_angle"\nsteering_ratio = {can_drives.STEERING_RATIO}\ndelay = {can_drives.CAN_DELAY}']
    + [f'[columns.omega_{w}]\nname = "/vehicle/wheel_speeds.{w}"\nunit = "m/s"\ndelay = {can_drives.CAN_DELAY}' for w in ("fl", "fr", "rl", "rr")]
) + "\n"  # fmt: skip


def truth(name: str, cache: Path, car: int = 2) -> pd.DataFrame:
    path = cache / f"car{car}-{name}.parquet"
    if not path.exists():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            frame = DRIVES[name](commonroad_drives.car_parameters(car))
        frame.to_parquet(path)
    return pd.read_parquet(path)


def _with_method(column_map, method: str):
    return replace(column_map, specs={name: replace(spec, method=method) for name, spec in column_map.specs.items()})


def _rms_against(estimated, clean, offset: float) -> tuple[float, float]:
    """The RMS differences of vx, vy between two estimates (``LogEstimate``) on t >= 2 s, ``estimated``'s clock ``offset`` s ahead."""
    ours, theirs = estimated.to_pandas(), clean.to_pandas()
    t = ours["t"].to_numpy() - offset
    keep = t >= 2.0
    return tuple(float(np.sqrt(np.mean((ours[q].to_numpy() - np.interp(t, theirs["t"], theirs[q]))[keep] ** 2))) for q in ("vx_hat", "vy_hat"))


def accuracy(cache: Path, folder: Path) -> str:
    vehicle_file = load_vehicle_file(VEHICLE)
    vehicle, radius = vehicle_file.vehicle, vehicle_file.vehicle.wheel_radius
    mounting = ImuMounting(**can_drives.MOUNTING)
    (folder / "mcap.toml").write_text(MCAP_MAP)
    maps = {".mcap": load_column_map(folder / "mcap.toml")}
    can_map = load_column_map(can_drives.COLUMN_MAP)
    lines = ["| drive | file | vx RMS diff, linear [m/s] | vy RMS diff, linear [m/s] | vx, hold | vy, hold |", "|---|---|---|---|---|---|"]
    calibration = ["| drive | roll error [deg] | pitch error [deg] | yaw error [deg] | delay found [ms] (true 40) |", "|---|---|---|---|---|"]
    for name in DRIVES:
        frame = truth(name, cache)
        clean = can_drives.samples(frame, 100.0)
        clean_result = estimate(clean[["t", "ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer"]].reset_index(drop=True), vehicle)
        messages = can_drives.encode(frame, radius)
        for suffix in FORMATS:
            path = folder / f"{name}{suffix}"
            if suffix == ".mcap":
                can_drives.write_mcap(frame, path, radius)
            else:
                can_drives.write(messages, path)
            column_map = maps.get(suffix, can_map)
            row = []
            for method in ("linear", "hold"):
                log = load_log(path, _with_method(column_map, method), vehicle, mounting)
                offset = 1.0 if suffix in (".log", ".mcap") else 0.0  # candump and MCAP keep the bus's clock (the drive at 1 s); ASC and BLF start at the first frame
                row += _rms_against(estimate(log, vehicle), clean_result, offset)
            lines.append(f"| {name} | {suffix} | {row[0]:.4f} | {row[1]:.4f} | {row[2]:.4f} | {row[3]:.4f} |")
    undelayed = replace(can_map, specs={signal: replace(spec, delay=0.0) for signal, spec in can_map.specs.items()})
    for car in (1, 2, 3):  # the calibration drive (30 s) of each of CommonRoad's cars: the others were never looked at while the method was made
        car_vehicle = vehicle_from_dict(commonroad_drives.vehicle_table(commonroad_drives.car_parameters(car)), f"CommonRoad vehicle {car}").vehicle
        path = can_drives.write(can_drives.encode(truth("calibration-drive", cache, car), car_vehicle.wheel_radius), folder / f"car{car}-calibration.blf")
        found = calibrate_mounting(load_log(path, undelayed, car_vehicle), car_vehicle)
        errors = [math.degrees(getattr(found, axis) - can_drives.MOUNTING[axis]) if getattr(found, axis) is not None else float("nan") for axis in ("roll", "pitch", "yaw")]
        stds = [math.degrees(getattr(found, f"{axis}_std") or float("nan")) for axis in ("roll", "pitch", "yaw")]
        delay = "n/a" if found.wheel_delay is None else f"{1e3 * found.wheel_delay:.1f} +- {1e3 * found.wheel_delay_std:.1f}"
        calibration.append(f"| vehicle {car} ({commonroad_drives.CARS[car]}), calibration drive | " + " | ".join(f"{error:+.3f} +- {std:.3f}" for error, std in zip(errors, stds)) + f" | {delay} |")
    return "\n".join(lines) + "\n\n" + "\n".join(calibration)


def throughput(cache: Path, folder: Path, hours: float = 1.0) -> str:
    """1 h of CAN at 1 kHz through `vestim estimate` per format: frames decoded per second and peak memory."""
    import can

    vehicle_file = load_vehicle_file(VEHICLE)
    frame = truth("calibration-drive", cache)
    messages = can_drives.encode(frame, vehicle_file.vehicle.wheel_radius, jitter=0.0)
    span = 30.0
    repeats = int(round(hours * 3600.0 / span))
    ours = len(messages) / span
    other_rate = 1000.0 - ours
    other_times = np.arange(0.0, span, 1.0 / other_rate)
    filler = [can.Message(timestamp=1.0 + time, arbitration_id=0x300 + k % 40, data=bytes(8), is_extended_id=False, channel="can0") for k, time in enumerate(other_times)]
    block = sorted(messages + filler, key=lambda message: message.timestamp)
    lines = ["| format | frames | file size [MB] | decoded frames/s (one core) | `vestim estimate` wall [s] | peak memory [MiB] |", "|---|---|---|---|---|---|"]
    (folder / "car.toml").write_text(VEHICLE.read_text() + "\n[imu]\n" + "".join(f"{key} = {value!r}\n" for key, value in can_drives.MOUNTING.items()))
    for suffix in (".blf", ".log", ".asc"):
        path = folder / f"hour{suffix}"
        if not path.exists():
            with can.Logger(str(path)) as logger:
                for repeat in range(repeats):
                    for message in block:
                        logger.on_message_received(can.Message(timestamp=message.timestamp + repeat * span, arbitration_id=message.arbitration_id, data=message.data,
                                                               is_extended_id=False, channel="can0"))  # fmt: skip
        started = time.perf_counter()
        log = load_log(path, load_column_map(can_drives.COLUMN_MAP), vehicle_file.vehicle)
        decoded = time.perf_counter() - started
        frames = len(block) * repeats
        out = folder / f"hour{suffix}.csv"
        out.unlink(missing_ok=True)
        out.with_name(out.stem + ".manifest.json").unlink(missing_ok=True)
        wall, peak = measured([sys.executable, "-m", "vestim", "estimate", str(path), "--vehicle", str(folder / "car.toml"), "--columns", str(can_drives.COLUMN_MAP), "--out", str(out)])
        lines.append(f"| {suffix} | {frames:,} | {path.stat().st_size / 1e6:.1f} | {frames / decoded:,.0f} | {wall:.1f} | {peak:.0f} |")
        del log
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throughput", action="store_true", help="also 1 h of CAN at 1 kHz through vestim estimate")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "vestim-real-car-inputs", help="where the drives and files are kept")
    args = parser.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    print(accuracy(args.cache, args.cache))
    if args.throughput:
        print()
        print(throughput(args.cache, args.cache))


if __name__ == "__main__":
    main()
