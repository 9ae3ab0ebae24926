"""A vehicle file written back: the TOML that :func:`vestim.physics.params.load_vehicle_file` reads to the same :class:`VehicleFile`."""

from __future__ import annotations

from dataclasses import fields

from vestim.physics.params import VEHICLE_KEYS, VehicleFile


def _table(name: str, values: dict) -> str:
    return f"\n[{name}]\n" + "".join(f"{key} = {float(value)!r}\n" for key, value in values.items())  # float: numpy scalars print as np.float64(...)


def _fields(settings) -> dict:
    return {item.name: getattr(settings, item.name) for item in fields(settings)}


def _curve(name: str, curve) -> str:
    return _table(name, {"B": curve.B, "C": curve.C, "D": curve.D, "E": curve.E})


def vehicle_file_to_toml(vehicle_file: VehicleFile, header: str = "") -> str:
    """The vehicle file's text: ``header`` (comment lines), the vehicle, the tyres, and every optional table it has.

    The tyres are written as B, C, D, E per axle (exactly, with ``repr``), and ``[tyre.combined]`` where the
    vehicle has combined slip; the optional tables
    (``[observer]``, ``[sensors]``, ``[filter]``, ``[imu]``, ``[friction]``, ``[offsets]``, ``[prefilter]``, ``[uncertainty]``, ``[wheel_speeds]``) only where the file has them.
    """
    vehicle = vehicle_file.vehicle
    parts = [header.rstrip() + "\n" if header else ""]
    parts.append(_table("vehicle", {name: getattr(vehicle, name) for name in VEHICLE_KEYS}).lstrip("\n"))
    front, rear = vehicle.tyre_front, vehicle.tyre_rear
    base = front.longitudinal.scaled(vehicle.nominal_mu / front.longitudinal.D)
    parts.append(_curve("tyre", base))
    if front.longitudinal != base:
        parts.append(_curve("tyre.front", front.longitudinal))
    parts.append(_curve("tyre.front.lateral", front.lateral))
    if rear.longitudinal != base:
        parts.append(_curve("tyre.rear", rear.longitudinal))
    parts.append(_curve("tyre.rear.lateral", rear.lateral))
    if vehicle.combined_slip is not None:
        parts.append(_table("tyre.combined", _fields(vehicle.combined_slip)))
    optional = {
        "observer": None if vehicle_file.gains is None else _fields(vehicle_file.gains),
        "sensors": None if vehicle_file.sensors is None else _fields(vehicle_file.sensors),
        "filter": None if vehicle_file.filter is None else vehicle_file.filter.to_table(),
        "imu": None if vehicle_file.imu is None else _fields(vehicle_file.imu),
        "friction": None if vehicle_file.friction is None else _fields(vehicle_file.friction),
        "offsets": None if vehicle_file.offsets is None else _fields(vehicle_file.offsets),
        "prefilter": None if vehicle_file.prefilter is None else _fields(vehicle_file.prefilter),
        "uncertainty": None if vehicle_file.uncertainty is None else vehicle_file.uncertainty.to_table(),
        "wheel_speeds": None if vehicle_file.wheel_speeds is None else _fields(vehicle_file.wheel_speeds),
    }
    parts.extend(_table(name, values) for name, values in optional.items() if values is not None)
    return "".join(parts)
