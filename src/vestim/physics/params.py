"""Vehicle, tyre and observer parameters: frozen dataclasses, loaded from TOML.

Values are validated once, here, at the boundary.  The kernels never see these
objects: :func:`vestim.physics.model.kernel_parameters` converts a :class:`Vehicle` once into
the flat arrays the compiled functions take.

The vehicle file (TOML, SI units)::

    [vehicle]
    mass = 1500.0          # kg
    yaw_inertia = 2500.0   # kg m^2
    lf = 1.1               # m, CG to front axle
    lr = 1.6               # m, CG to rear axle
    track_front = 1.5      # m
    track_rear = 1.5       # m
    cg_height = 0.55       # m
    wheel_radius = 0.31    # m
    wheel_inertia = 1.2    # kg m^2
    [tyre]                 # longitudinal curve; also lateral unless [tyre.lateral] is given
    mu = 1.0               # either mu, mu_slide, slip_peak ...
    mu_slide = 0.8
    slip_peak = 0.17
    # ... or B, C, D, E
    [tyre.lateral]         # optional, same two forms
    # optional per-axle overrides: [tyre.front], [tyre.front.lateral], [tyre.rear], [tyre.rear.lateral]
    [tyre.combined]        # optional: combined slip, PAC2002 r_bx1, r_bx2, r_cx1, r_ex1, r_by1, r_by2, r_cy1, r_ey1
                           # (and optionally r_vy1, r_vy4, r_vy5, r_vy6); without it pure slip (vestim.physics.combined_slip)
    [observer]             # optional: k_vx, k_vy, k_r, eta_force, eta_yaw
    [friction]             # optional: the online friction estimate (vestim.physics.adaptation), e.g. lower, upper
    [sensors]              # optional: noise standard deviations ax, ay, yaw_rate, wheel_speed, steer (vestim.physics.sensor_noise)
    [filter]               # optional: the EKF's and UKF's noise settings (vestim.physics.kalman_tuning), e.g. measurement_ay
    [offsets]              # optional: the online sensor-offset estimate (vestim.physics.offsets), e.g. ay_bound
    [prefilter]            # optional: cutoff [Hz] of a causal low-pass on ax, ay, yaw rate (vestim.physics.prefilter)
    [uncertainty]          # optional: how well the file knows the car, and calibrated scales (vestim.physics.uncertainty)

Which curve an axle uses, most specific first:

- longitudinal: ``[tyre.<axle>]``, then ``[tyre]``;
- lateral: ``[tyre.<axle>.lateral]``, then ``[tyre.lateral]``, then ``[tyre.<axle>]``, then ``[tyre]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path

from vestim.checks import first_unknown, is_number, parse_toml, read_toml
from vestim.constants import GRAVITY
from vestim.errors import ParameterError
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.offsets import OffsetTracking
from vestim.physics.kalman_tuning import DEFAULT_TUNING, FILTER_KEYS, SIGMA_POINT_KEYS, KalmanTuning
from vestim.physics.prefilter import Prefilter
from vestim.physics.uncertainty import UNCERTAINTY_KEYS, UncertaintyModel
from vestim.physics.sensor_noise import SensorNoise
from vestim.physics.combined_slip import COMBINED_INDUCED_KEYS, COMBINED_WEIGHTING_KEYS, CombinedSlip, combined_slip_from_table
from vestim.physics.tyre import TyreCurve, curve_from_table

#: The ``[vehicle]`` table's keys, in the order a file lists them (the vehicle writer's order too).
VEHICLE_KEYS = ("mass", "yaw_inertia", "lf", "lr", "track_front", "track_rear", "cg_height", "wheel_radius", "wheel_inertia")
_AXLES = ("front", "rear")
_DEFAULT_VEHICLE_RESOURCE = "default_vehicle.toml"


@dataclass(frozen=True)
class AxleTyres:
    """The two curves of the tyres on one axle."""

    longitudinal: TyreCurve  # force/load against slip ratio (paper: f(lambda_x), eq 13)
    lateral: TyreCurve  # force/load against sin(slip angle) (paper: f(lambda_y), eq 14)


@dataclass(frozen=True)
class Vehicle:
    """A four-wheel, front-steered car (paper section 2, Table 1).

    All fields are SI.  Construct directly or with :func:`load_vehicle`; invalid values
    raise :class:`~vestim.errors.ParameterError`.
    """

    mass: float  # kg, total mass (paper: m)
    yaw_inertia: float  # kg m^2, yaw moment of inertia (paper: I_z)
    lf: float  # m, CG to front axle (paper: l_f)
    lr: float  # m, CG to rear axle (paper: l_r)
    track_front: float  # m, front track width (paper: b_f)
    track_rear: float  # m, rear track width (paper: b_r)
    cg_height: float  # m, CG height above ground (paper: h)
    wheel_radius: float  # m, effective rolling radius (paper: R_w)
    wheel_inertia: float  # kg m^2, spin inertia of one wheel (paper: I_z in eq 35, erratum 4: I_w)
    tyre_front: AxleTyres  # curves of the front tyres
    tyre_rear: AxleTyres  # curves of the rear tyres
    nominal_mu: float = 1.0  # -, road friction the curves describe; wheel i uses curves * mu_i / nominal_mu
    combined_slip: CombinedSlip | None = None  # combined-slip weighting of all four tyres; None: pure slip (the paper's)

    def __post_init__(self):
        for name in VEHICLE_KEYS + ("nominal_mu",):
            value = getattr(self, name)
            if not is_number(value):
                raise ParameterError(f"vehicle.{name} must be a finite number, got {value!r}")
            if value <= 0.0:
                raise ParameterError(f"vehicle.{name} must be > 0, got {value}")
            object.__setattr__(self, name, float(value))
        for name in ("tyre_front", "tyre_rear"):
            if not isinstance(getattr(self, name), AxleTyres):
                raise ParameterError(f"vehicle.{name} must be an AxleTyres")
        if self.combined_slip is not None and not isinstance(self.combined_slip, CombinedSlip):
            raise ParameterError("vehicle.combined_slip must be a CombinedSlip or None")
        static_front = self.mass * GRAVITY * self.lr / self.wheelbase
        if self.cg_height >= self.wheelbase or self.cg_height >= min(self.track_front, self.track_rear):
            raise ParameterError(
                f"vehicle.cg_height = {self.cg_height} m is not below the wheelbase and the tracks"
            )
        if self.wheel_radius > 1.5 or static_front <= 0.0:
            raise ParameterError(f"vehicle.wheel_radius = {self.wheel_radius} m is not a car's wheel")

    @property
    def wheelbase(self) -> float:
        """``lf + lr`` [m]."""
        return self.lf + self.lr

    def replace(self, **changes) -> "Vehicle":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class ObserverGains:
    """Gains of the sliding mode observer (paper eqs 42-44, 50).

    The switching functions use the approximate sign of eq (50),
    ``x / (|x| + eta)``, with a boundary layer per channel.
    """

    k_vx: float  # m/s^2, gain of the longitudinal correction (paper: k_vx, eq 42)
    k_vy: float  # m/s^2, gain of the lateral correction (paper: k_vy, eq 43)
    k_r: float  # rad/s^2, gain of the yaw correction (paper: k_r, eq 44)
    eta_force: float  # N, boundary layer of the force channels (paper: eta, eq 50)
    eta_yaw: float  # rad/s, boundary layer of the yaw channel (paper: eta, eq 50)

    def __post_init__(self):
        for item in fields(self):
            value = getattr(self, item.name)
            if not is_number(value):
                raise ParameterError(f"observer.{item.name} must be a finite number, got {value!r}")
            if value <= 0.0:
                raise ParameterError(f"observer.{item.name} must be > 0, got {value}")
            object.__setattr__(self, item.name, float(value))

    def replace(self, **changes) -> "ObserverGains":
        """A copy with some gains changed (validated again)."""
        return replace(self, **changes)


#: Gains tuned for the default vehicle on the `paper` scenario (see docs/scenarios.md).
DEFAULT_GAINS = ObserverGains(k_vx=10.0, k_vy=5.0, k_r=5.0, eta_force=400.0, eta_yaw=0.01)


#: Largest distance of the accelerometers from the CG in either axis [m] an [imu] table may give.
IMU_OFFSET_LIMIT = 5.0
#: Largest roll or pitch [rad] of an IMU's mounting (45 deg): beyond it its x, y axes barely see the road plane.
IMU_TILT_LIMIT = math.pi / 4
#: The keys of a vehicle file's ``[imu]`` table.
IMU_KEYS = ("x", "y", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class ImuMounting:
    """Where the IMU sits relative to the CG, and how it is turned (ISO 8855 body axes; the vehicle file's ``[imu]``).

    A log's ax, ay and yaw rate measured in the IMU's axes are turned into the body's, gravity
    taken out through the mounting (:func:`vestim.physics.mounting.imu_to_body`), then moved to
    the CG (:func:`vestim.physics.mounting.acceleration_at_cg`).
    """

    x: float = 0.0  # m, forward of the CG
    y: float = 0.0  # m, left of the CG
    roll: float = 0.0  # rad, about the body's x (Tait-Bryan z-y'-x'', as ISO 8855's vehicle angles)
    pitch: float = 0.0  # rad, about y (positive: the IMU's x points down)
    yaw: float = 0.0  # rad, about z (positive: the IMU's x points left of the body's)

    def __post_init__(self):
        for name in ("x", "y"):
            value = getattr(self, name)
            if not is_number(value) or abs(value) > IMU_OFFSET_LIMIT:
                raise ParameterError(f"imu.{name} must be a number of metres within +-{IMU_OFFSET_LIMIT:g} of the CG, got {value!r}")
        for name, limit in (("roll", IMU_TILT_LIMIT), ("pitch", IMU_TILT_LIMIT), ("yaw", math.pi)):
            value = getattr(self, name)
            if not is_number(value) or abs(value) > limit:
                raise ParameterError(f"imu.{name} must be an angle in radians within +-{limit:.4g}, got {value!r}")

    @property
    def turned(self) -> bool:
        """Whether the IMU's axes are not the body's."""
        return self.roll != 0.0 or self.pitch != 0.0 or self.yaw != 0.0


#: The radii [m] a ``[wheel_speeds]`` table may give.
SPEED_RADIUS_LIMITS = (0.1, 1.5)


@dataclass(frozen=True)
class WheelSpeedSensor:
    """How the log's wheel speeds were made (the vehicle file's ``[wheel_speeds]``).

    A log whose wheel speeds are circumferential speeds (m/s, km/h, mph in its column map)
    has them from the car's ESP, which multiplied each wheel's spin by a radius of its own;
    vestim divides by the same radius to get the spin back, then the model multiplies by its
    ``wheel_radius``.  So a fitted rolling radius (`vestim fit-tyre`) scales such wheel speeds
    as it scales wheel speeds in rad/s, and estimate and validate read a log alike.
    """

    radius: float  # m, the radius the circumferential wheel speeds were computed with

    def __post_init__(self):
        if not is_number(self.radius) or not SPEED_RADIUS_LIMITS[0] <= self.radius <= SPEED_RADIUS_LIMITS[1]:
            raise ParameterError(f"wheel_speeds.radius must be a radius of {SPEED_RADIUS_LIMITS[0]:g} to {SPEED_RADIUS_LIMITS[1]:g} m, got {self.radius!r}")


@dataclass(frozen=True)
class VehicleFile:
    """What a vehicle file holds: the vehicle and, if given, observer gains, noise levels, filter settings and the accelerometers' mounting."""

    vehicle: Vehicle
    gains: ObserverGains | None  # the [observer] table as given (None: none)
    source: str  # where it was read from (a path, or "<default>")
    imu: ImuMounting | None = None  # None: the accelerometers measure at the CG
    friction: FrictionAdaptation | None = None  # the [friction] table: how the friction is estimated online (None: the defaults)
    sensors: SensorNoise | None = None  # the [sensors] table: the sensors' noise levels (None: ESP-typical)
    filter: KalmanTuning | None = None  # the [filter] table: the EKF's and UKF's noise settings (None: from the noise levels)
    offsets: OffsetTracking | None = None  # the [offsets] table: how the sensor offsets are estimated (None: the defaults)
    prefilter: Prefilter | None = None  # the [prefilter] table: the low-pass on ax, ay, yaw rate (None: none)
    uncertainty: UncertaintyModel | None = None  # the [uncertainty] table: the error model of the *_std columns (None: its defaults)
    wheel_speeds: WheelSpeedSensor | None = None  # the [wheel_speeds] table: the radius circumferential wheel speeds were made with (None: wheel_radius)

    @property
    def speed_radius(self) -> float:
        """[m] What a log's circumferential wheel speeds are divided by to give the wheels' spin: ``[wheel_speeds] radius``, else ``wheel_radius``."""
        return self.vehicle.wheel_radius if self.wheel_speeds is None else self.wheel_speeds.radius

    @property
    def observer_gains(self) -> ObserverGains:
        """The SMO's gains: the ``[observer]`` table, else :func:`noise_aware_gains` of ``[sensors]``, else :data:`DEFAULT_GAINS`."""
        if self.gains is not None:
            return self.gains
        return DEFAULT_GAINS if self.sensors is None else noise_aware_gains(self.vehicle, self.sensors)

    @property
    def filter_tuning(self) -> KalmanTuning:
        """The Kalman filters' settings: the ``[filter]`` table, else the defaults widened by ``[sensors]`` (:meth:`KalmanTuning.for_noise`)."""
        if self.filter is not None:
            return self.filter
        return DEFAULT_TUNING if self.sensors is None else DEFAULT_TUNING.for_noise(self.sensors, self.vehicle.wheel_radius)

    def options(self) -> tuple:
        """Every estimator's options this file gives, for :meth:`Estimator.pick_options <vestim.estimators.registry.Estimator.pick_options>`."""
        return (self.observer_gains, self.filter_tuning)


#: Boundary layers of the noise-aware SMO, in standard deviations of the noise they must absorb.
BOUNDARY_LAYER_SIGMAS = 3.0


def noise_aware_gains(vehicle: Vehicle, noise: SensorNoise, base: ObserverGains | None = None) -> ObserverGains:
    """The SMO's gains for sensors of noise ``noise``: boundary layers (eq 50) wide enough for the noise, never narrower than ``base``'s.

    ``eta_force = max(base, 3 m max(sigma_ax, sigma_ay))`` [N]: the force channels compare
    ``m a`` with the model's forces, so accelerometer noise enters them as ``m sigma``;
    ``eta_yaw = max(base, 3 sigma_yaw_rate)`` [rad/s].  Inside the layer the correction is
    linear with the gain ``k / eta``, which then falls as the noise grows, as a Kalman gain
    does; the switching gains ``k`` (the largest correction, set by the model uncertainty in
    the paper's Lyapunov condition) stay ``base``'s.  ``base`` defaults to
    :data:`DEFAULT_GAINS`, which this rule gives for ESP-typical noise on a car up to 1,333 kg.
    """
    base = DEFAULT_GAINS if base is None else base
    return base.replace(
        eta_force=max(base.eta_force, BOUNDARY_LAYER_SIGMAS * vehicle.mass * max(noise.ax, noise.ay)),
        eta_yaw=max(base.eta_yaw, BOUNDARY_LAYER_SIGMAS * noise.yaw_rate),
    )


def _check_subtables(table: dict, allowed: tuple[str, ...], where: str, name: str):
    for key, value in table.items():
        if isinstance(value, dict) and key not in allowed:
            raise ParameterError(f"{where}: unknown table '{name}.{key}'")


def vehicle_from_dict(data: dict, source: str = "<dict>") -> VehicleFile:
    """Validate a parsed vehicle file and build the :class:`VehicleFile`.

    Raises :class:`~vestim.errors.ParameterError` with a one-line message naming
    ``source`` and the offending key.
    """
    unknown = first_unknown(data, {"vehicle", "tyre", "observer", "imu", "friction", "sensors", "filter", "offsets", "prefilter", "uncertainty", "wheel_speeds"})
    if unknown is not None:
        raise ParameterError(f"{source}: unknown table or key '{unknown}'")
    for table_name in ("vehicle", "tyre"):
        if table_name not in data:
            raise ParameterError(f"{source}: missing table [{table_name}]")
        if not isinstance(data[table_name], dict):
            raise ParameterError(f"{source}: '{table_name}' must be a table")

    body = data["vehicle"]
    unknown = first_unknown(body, VEHICLE_KEYS)
    if unknown is not None:
        raise ParameterError(f"{source}: unknown key 'vehicle.{unknown}'")
    missing = [k for k in VEHICLE_KEYS if k not in body]
    if missing:
        raise ParameterError(f"{source}: missing key 'vehicle.{missing[0]}'")
    for key in VEHICLE_KEYS:
        value = body[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{source}: key 'vehicle.{key}' must be a number, got {value!r}")

    tyre = data["tyre"]
    combined = _number_table(tyre, "combined", COMBINED_WEIGHTING_KEYS + COMBINED_INDUCED_KEYS, source, combined_slip_from_table, "", "tyre.")
    _check_subtables(tyre, ("lateral", "combined") + _AXLES, source, "tyre")
    base = curve_from_table(tyre, source, "tyre")
    if base is None:
        raise ParameterError(f"{source}: [tyre] must give a curve (mu, mu_slide, slip_peak or B, C, D, E)")
    base_lateral = None
    if "lateral" in tyre:
        _check_subtables(tyre["lateral"], (), source, "tyre.lateral")
        base_lateral = curve_from_table(tyre["lateral"], source, "tyre.lateral")
    axles = {}
    for axle in _AXLES:
        table = tyre.get(axle, {})
        _check_subtables(table, ("lateral",), source, f"tyre.{axle}")
        axle_curve = curve_from_table(table, source, f"tyre.{axle}") if table else None
        axle_lateral = None
        if "lateral" in table:
            _check_subtables(table["lateral"], (), source, f"tyre.{axle}.lateral")
            axle_lateral = curve_from_table(table["lateral"], source, f"tyre.{axle}.lateral")
        longitudinal = axle_curve or base
        lateral = axle_lateral or base_lateral or axle_curve or base
        axles[axle] = AxleTyres(longitudinal=longitudinal, lateral=lateral)

    try:
        vehicle = Vehicle(
            **{k: float(body[k]) for k in VEHICLE_KEYS},
            tyre_front=axles["front"],
            tyre_rear=axles["rear"],
            nominal_mu=base.D,
            combined_slip=combined,
        )
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None

    names = [item.name for item in fields(ObserverGains)]
    gains = _number_table(data, "observer", names, source, lambda values: DEFAULT_GAINS.replace(**values))
    imu = _number_table(data, "imu", IMU_KEYS, source, lambda values: ImuMounting(**values), " (the IMU's position x, y [m] from the CG and its roll, pitch, yaw [rad])")
    friction = _number_table(data, "friction", [item.name for item in fields(FrictionAdaptation)], source, lambda values: FrictionAdaptation(**values))
    sensors = _number_table(data, "sensors", [item.name for item in fields(SensorNoise)], source, lambda values: SensorNoise(**values), " (noise standard deviations: ax, ay, yaw_rate, wheel_speed, steer)")
    tuning = _number_table(data, "filter", (*FILTER_KEYS, *SIGMA_POINT_KEYS), source, KalmanTuning.from_table)
    offsets = _number_table(data, "offsets", [item.name for item in fields(OffsetTracking)], source, lambda values: OffsetTracking(**values))
    prefilter = _number_table(data, "prefilter", ("cutoff",), source, lambda values: Prefilter(**values), " (the low-pass cutoff [Hz])")
    uncertainty = _number_table(data, "uncertainty", UNCERTAINTY_KEYS, source, lambda values: UncertaintyModel(**values), " (the file's one-sigma uncertainty and calibrated scales)")
    wheel_speeds = _number_table(data, "wheel_speeds", ("radius",), source, lambda values: WheelSpeedSensor(**values), " (the radius [m] circumferential wheel speeds were made with)")
    return VehicleFile(vehicle=vehicle, gains=gains, source=source, imu=imu, friction=friction, sensors=sensors, filter=tuning, offsets=offsets, prefilter=prefilter,
                       uncertainty=uncertainty, wheel_speeds=wheel_speeds)  # fmt: skip


def _number_table(data: dict, name: str, keys, source: str, build, hint: str = "", prefix: str = ""):
    """``build(values)`` of the optional table ``[name]`` of numbers with keys among ``keys``; None without one.

    A table that is not one, an unknown key, a value that is not a number, or what ``build``
    refuses is a one-line :class:`ParameterError` naming ``source`` and the key (``prefix`` +
    ``name`` for a subtable: ``tyre.`` for ``[tyre.combined]``).
    """
    if name not in data:
        return None
    table = data[name]
    name = prefix + name
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: '{name}' must be a table")
    unknown = first_unknown(table, keys)
    if unknown is not None:
        raise ParameterError(f"{source}: unknown key '{name}.{unknown}'{hint}")
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{source}: key '{name}.{key}' must be a number, got {value!r}")
    try:
        return build({key: float(value) for key, value in table.items()})
    except ParameterError as error:
        raise ParameterError(f"{source}: {error}") from None


def load_vehicle_file(path: str | Path) -> VehicleFile:
    """Read and validate a vehicle file (TOML).

    Raises :class:`~vestim.errors.ParameterError` naming the file and the key.
    """
    data = read_toml(path, "vehicle file", ParameterError)
    return vehicle_from_dict(data, source=str(path))


def load_vehicle(path: str | Path) -> Vehicle:
    """The :class:`Vehicle` of a vehicle file (TOML); see :func:`load_vehicle_file`."""
    return load_vehicle_file(path).vehicle


def default_vehicle_text() -> str:
    """The default vehicle file, as shipped (a valid file to copy and edit)."""
    return resources.files("vestim.data").joinpath(_DEFAULT_VEHICLE_RESOURCE).read_text(encoding="utf-8")


def default_vehicle_file() -> VehicleFile:
    """The default vehicle file, parsed."""
    return vehicle_from_dict(parse_toml(default_vehicle_text(), "<default vehicle>", ParameterError), source="<default vehicle>")


def default_vehicle() -> Vehicle:
    """The default vehicle: a mid-size passenger car (sources in the shipped file)."""
    return default_vehicle_file().vehicle
