"""Write examples/can/drive.blf: 30 s of CommonRoad's multi-body vehicle 2 as its CAN bus would record it.

The drive is tests/commonroad_drives.calibration_drive (steady, accelerating, braking, lane
changes, a weave; |a| within 4 m/s^2); tests/can_drives.encode turns it into CAN frames of
examples/can/vestim_demo.dbc: an IMU at 100 Hz mounted 1 deg rolled, 3 deg pitched and 1 deg
yawed, the steering at 100 Hz and the wheel speeds at 50 Hz stamped 40 ms late.  Needs the
test dependencies (commonroad-vehicle-models, python-can, cantools)::

    python tools/make_can_example.py
"""

import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import can_drives  # noqa: E402
import commonroad_drives  # noqa: E402

from vestim.physics.params import load_vehicle_file  # noqa: E402

OUT = ROOT / "examples" / "can" / "drive.blf"


def main() -> None:
    radius = load_vehicle_file(ROOT / "examples" / "vehicles" / "commonroad_vehicle2.toml").vehicle.wheel_radius
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the model divides by zero in its own clamps
        frame = commonroad_drives.calibration_drive(commonroad_drives.car_parameters(2))
    temporary = OUT.with_suffix(".tmp.blf")
    can_drives.write(can_drives.encode(frame, radius), temporary)
    temporary.replace(OUT)
    print(f"{OUT}: {OUT.stat().st_size} bytes")


if __name__ == "__main__":
    main()
