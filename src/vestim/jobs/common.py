"""What every job shares: where outputs go, the vehicle file and the observer gains it gives."""

from __future__ import annotations

from pathlib import Path

from vestim.physics.params import VehicleFile, default_vehicle_file, load_vehicle_file

#: Default parent folder of the jobs' output folders.
RUNS_DIR = Path("runs")


def vehicle_file_or_default(vehicle_path: Path | None) -> VehicleFile:
    """The vehicle file at ``vehicle_path``, or the default vehicle's."""
    return default_vehicle_file() if vehicle_path is None else load_vehicle_file(vehicle_path)


def vehicle_and_gains(scenario, vehicle_path: Path | None):
    """The truth's vehicle file and the observer gains: the file's ``[observer]`` if it has one, else the scenario's."""
    vehicle_file = vehicle_file_or_default(vehicle_path)
    gains = vehicle_file.gains if vehicle_path is not None and vehicle_file.gains is not None else scenario.gains
    return vehicle_file, gains
