"""The generalization benchmark (docs/generalization.md): every default on cars, roads and drives it was not chosen on.

Run:

    python benchmarks/generalization.py [--set tune|report|all] [--csv rows.csv] [--cache DIR]
    python benchmarks/generalization.py --uncertainty [--stanford]   # the 95% intervals' coverage (docs/uncertainty.md)

The family: CommonRoad's three cars (its multi-body model is the truth: suspension, roll,
PAC2002 combined-slip tyres; ``tests/commonroad_drives.py``), each on a dry road and on a wet
one (the tyres' peak scaled by 0.5-0.7, the cornering stiffness kept; the observer is told
1.0), through seven drives from a town lane change to near the limit (on the wet road the same
steering slower, at sqrt(peak) of the speed, and the braking and driving scaled by the peak: the
same share of the road's grip).  Each drive's sensors are
ESP-grade (seeded noise) with the offsets a real car has: an ay bias of 0.1-0.2 m/s^2 (a
degree of bank or mounting roll), an ax bias of 0.05-0.2 m/s^2 (grade) and a yaw-rate bias of
2-5 mrad/s, signs drawn.  The observer reads the car through a vehicle file converted from
CommonRoad's parameters (``commonroad_drives.vehicle_table``), as it is and perturbed (mass and
yaw inertia +-20%, CG +-10% of the wheelbase, tyre stiffness and peak +-20%, drawn).

Every estimator runs as ``vestim estimate`` runs it on such a log: its defaults (``default``),
with the friction told (``known``) and without the safety net (``no-net``, ``--safety-net off``); beside it the trivial answers, vy = 0 and the mean wheel
speed times the file's radius for vx.  Errors are RMSE over t >= 2 s.  ``ratio`` is the
estimate's vy RMSE over vy = 0's: above 1 the estimate is worse than saying nothing.

``--stanford`` adds the real drive of ../shared (skipped, saying so, where it is absent):
sideslip RMSE [deg] of each estimator at its defaults with ``stanford_base.toml`` over the
whole drive, and with the file ``vestim fit-tyre`` fits on t < 300 s scored on t >= 300 s
(``vestim validate --trials 0``, the estimators alone, and the same file through ``vestim
estimate``, the safety net after each), beside beta = 0.

The cases are split in two halves that share no (car, drive) pair: ``tune`` (to choose defaults
on) and ``report`` (to report); ``--set`` picks one (default ``report``).  The truth drives take
about 7 s each to simulate and are kept in ``--cache`` (default ``.cache/generalization``).
Needs the test dependency commonroad-vehicle-models (``pip install '.[test]'``).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from vestim.analysis.calibration import conformal_scale, interval_coverage, interval_width
from vestim.estimators import estimators
from vestim.layout import STD_BETA, STD_VX, STD_VY, per_wheel
from vestim.metrics import rmse
from vestim.physics.params import vehicle_from_dict
from vestim.pipeline.log_estimate import estimate
from vestim.simulation.sensors import ESP_NOISE, SensorModel

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import commonroad_drives  # noqa: E402

#: Errors are measured from this time on [s] (the start-up of every estimator left out).
T_FROM = 2.0
#: The cars (CommonRoad's vehicle numbers).
CARS = (1, 2, 3)
#: The wet roads' peak friction, one per car (the observer is told 1.0).
WET_PEAK = {1: 0.6, 2: 0.5, 3: 0.7}
#: Sensor offsets drawn per drive: magnitude range [SI], sign drawn.
BIAS_RANGES = {"ay": (0.1, 0.2), "ax": (0.05, 0.2), "yaw_rate": (0.002, 0.005)}
#: Perturbations of the observer's vehicle file: relative ranges (CG: of the wheelbase).
PERTURBATION = {"mass": 0.2, "yaw_inertia": 0.2, "cg": 0.1, "stiffness": 0.2, "peak": 0.2}
#: The vehicle files each drive is estimated with: the conversion as it is, and perturbed ones.
FILES = ("nominal", "perturbed-a", "perturbed-b")
#: What each estimator runs with: its defaults for a log without mu_* columns, the friction told, and the defaults without the safety net.
MODES = {"default": {}, "known": {"friction": "known"}, "no-net": {"safety_net": "off"}}


def split_of(car: int, drive: str) -> str:
    """``tune`` or ``report``: the (car, drive) pairs alternate, so each car and each drive is in both halves."""
    index = list(commonroad_drives.ALL_DRIVES).index(drive)
    return "tune" if (car + index) % 2 == 0 else "report"


def cases(which: str):
    for car in CARS:
        for drive in commonroad_drives.ALL_DRIVES:
            if which in ("all", split_of(car, drive)):
                for road, peak in (("dry", 1.0), ("wet", WET_PEAK[car])):
                    yield car, road, peak, drive


def _source_digest() -> str:
    return hashlib.sha256(Path(commonroad_drives.__file__).read_bytes()).hexdigest()[:12]


def _simulate(case) -> pd.DataFrame:
    car, _, peak, drive = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the model divides by zero in its own clamps
        frame = commonroad_drives.ALL_DRIVES[drive](commonroad_drives.car_parameters(car, peak), grip=peak)
    if not np.all(np.isfinite(frame.to_numpy())):
        raise RuntimeError(f"CommonRoad vehicle {car}, {drive} at peak friction {peak}: the multi-body model diverged")
    return frame


def truth_drives(selected, cache: Path) -> dict:
    """Each case's truth (a DataFrame in vestim's schema with vx, vy), simulated once and cached."""
    cache.mkdir(parents=True, exist_ok=True)
    digest = _source_digest()
    path = {case: cache / f"car{case[0]}-{case[1]}-{case[3]}-{digest}.parquet" for case in selected}
    missing = [case for case in selected if not path[case].exists()]
    if missing:
        print(f"simulating {len(missing)} drives (about 7 s each) into {cache}", file=sys.stderr, flush=True)
        with ProcessPoolExecutor(max_workers=2) as pool:
            for case, frame in zip(missing, pool.map(_simulate, missing)):
                temporary = path[case].with_suffix(".tmp")
                frame.to_parquet(temporary)
                temporary.replace(path[case])
    return {case: pd.read_parquet(path[case]) for case in selected}


def _seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256("/".join(map(str, parts)).encode()).digest()[:4], "little")


def sensors_for(case) -> SensorModel:
    """ESP noise and drawn offsets, seeded by the case."""
    rng = np.random.default_rng(_seed("sensors", *case))
    bias = {channel: float(rng.choice((-1.0, 1.0)) * rng.uniform(*span)) for channel, span in BIAS_RANGES.items()}
    return SensorModel(noise=dict(ESP_NOISE), seed=_seed("noise", *case), name="esp+offsets", bias=bias)


def vehicle_file(car: int, which: str):
    """The observer's vehicle file of ``car``: the conversion (``nominal``) or a seeded perturbation of it."""
    table = commonroad_drives.vehicle_table(commonroad_drives.car_parameters(car))
    if which != "nominal":
        rng = np.random.default_rng(_seed("file", car, which))

        def factor(key):
            return 1.0 + rng.uniform(-PERTURBATION[key], PERTURBATION[key])

        body, tyre = table["vehicle"], table["tyre"]
        body["mass"] *= factor("mass")
        body["yaw_inertia"] *= factor("yaw_inertia")
        shift = rng.uniform(-PERTURBATION["cg"], PERTURBATION["cg"]) * (body["lf"] + body["lr"])
        body["lf"], body["lr"] = body["lf"] + shift, body["lr"] - shift
        for curve in (tyre, tyre["lateral"]):  # stiffness B C D and peak D scaled independently
            stiffness, peak = factor("stiffness"), factor("peak")
            curve["D"] *= peak
            curve["B"] *= stiffness / peak
    return vehicle_from_dict(table, f"CommonRoad vehicle {car} ({which})")


@dataclasses.dataclass(frozen=True)
class Row:
    car: int
    road: str
    drive: str
    file: str
    estimator: str
    mode: str
    vy: float  # RMSE [m/s], t >= T_FROM
    vx: float
    vy_zero: float  # vy = 0's RMSE
    vx_wheels: float  # the mean wheel speed times the file's radius
    mu_end: float  # the friction used at the end (max over wheels)

    @property
    def ratio(self) -> float:
        return self.vy / self.vy_zero


def run(selected, truth: dict, names=None) -> list[Row]:
    rows = []
    chosen = [estimator for estimator in estimators("estimator") if names is None or estimator.name in names]
    for case in selected:
        car, road, _, drive = case
        frame = truth[case]
        sensed = pd.DataFrame(sensors_for(case).apply({name: frame[name].to_numpy() for name in frame.columns}))
        late = frame["t"].to_numpy() >= T_FROM
        vy_true, vx_true = frame["vy"].to_numpy()[late], frame["vx"].to_numpy()[late]
        for which in FILES:
            loaded = vehicle_file(car, which)
            wheels = sensed[list(per_wheel("omega"))].to_numpy().mean(axis=1) * loaded.vehicle.wheel_radius
            for estimator in chosen:
                for mode, settings in MODES.items():
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        result = estimate(sensed, loaded.vehicle, loaded.gains, observer=estimator.name, checks="off", **settings).result
                    rows.append(Row(
                        car, road, drive, which, estimator.name, mode,
                        vy=rmse(result.vy[late] - vy_true), vx=rmse(result.vx[late] - vx_true),
                        vy_zero=rmse(vy_true), vx_wheels=rmse(wheels[late] - vx_true),
                        mu_end=float(np.max(result.mu[-1])) if result.mu is not None else float("nan"),
                    ))  # fmt: skip
        print(f"  {car} {road} {drive}", file=sys.stderr, flush=True)
    return rows


def summary(rows: list[Row]) -> str:
    """Per estimator and mode, the worst and median vy ratio to vy = 0 on dry and wet roads, and how often it loses."""
    frame = pd.DataFrame([{**dataclasses.asdict(row), "ratio": row.ratio, "vx_ratio": row.vx / row.vx_wheels} for row in rows])
    lines = [
        "| estimator | friction | road | vy / (vy = 0): median | worst | worse than vy = 0 | vx / wheels: median | worst | default / known: worst |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    known = frame[frame["mode"] == "known"].set_index(["car", "road", "drive", "file", "estimator"])["vy"]
    for (estimator, mode, road), group in frame.groupby(["estimator", "mode", "road"], sort=False):
        losses = int((group["ratio"] > 1.0).sum())
        against_known = (group.set_index(["car", "road", "drive", "file", "estimator"])["vy"] / known.reindex(group.set_index(["car", "road", "drive", "file", "estimator"]).index)).max()
        against_known = f"{against_known:.2f}" if mode == "default" else "-"  # the default against the friction told, both with the safety net
        lines.append(
            f"| {estimator} | {mode} | {road} | {group['ratio'].median():.2f} | {group['ratio'].max():.2f} | {losses}/{len(group)} | "
            f"{group['vx_ratio'].median():.2f} | {group['vx_ratio'].max():.2f} | {against_known} |"
        )
    return "\n".join(lines)


def per_drive(rows: list[Row], mode: str) -> str:
    """vy RMSE per drive (the nominal file), each estimator in ``mode``, beside vy = 0."""
    frame = pd.DataFrame([dataclasses.asdict(row) for row in rows if row.file == "nominal" and row.mode == mode])
    names = list(dict.fromkeys(frame["estimator"]))
    lines = ["| car | road | drive | " + " | ".join(names) + " | vy = 0 |", "|---|---|---|" + "---|" * (len(names) + 1)]
    for (car, road, drive), group in frame.groupby(["car", "road", "drive"], sort=False):
        by_name = group.set_index("estimator")["vy"]
        lines.append(f"| {car} | {road} | {drive} | " + " | ".join(f"{by_name[name]:.3f}" for name in names) + f" | {group['vy_zero'].iloc[0]:.3f} |")
    return "\n".join(lines)


DATASET = ROOT.parent / "shared" / "datasets" / "stanford-20140222"
#: The Stanford protocol's split [s]: fit on t < SPLIT, score on t >= SPLIT.
SPLIT = 300.0


def stanford(dataset: Path) -> str:
    """The Stanford rows (module docstring): a Markdown table."""
    if not dataset.is_dir():
        return f"Stanford: {dataset} not present, skipped"
    from vestim.analysis.validation import validate
    from vestim.io.columns import load_column_map
    from vestim.physics.params import load_vehicle_file
    from vestim.pipeline.sources import load_log, prefiltered_log

    base = load_vehicle_file(ROOT / "examples" / "vehicles" / "stanford_base.toml")
    log = load_log(dataset, load_column_map(ROOT / "examples" / "columns" / "stanford.toml"), base.vehicle, base.imu)
    reference = np.degrees(np.arctan2(log.columns["vy"], log.columns["vx"]))
    finite = np.isfinite(reference)
    held_out = finite & (log.columns["t"] >= SPLIT)
    whole = {}
    for estimator in estimators("estimator"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = estimate(log, base.vehicle, base.gains, observer=estimator.name).result
        whole[estimator.name] = rmse((np.degrees(np.arctan2(result.vy, result.vx)) - reference)[finite])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        validation = validate(log, base, SPLIT, trials=0)
    fitted = {row["estimator"]: row["rmse_beta_deg"] for row in validation.rows if row["settings"] == "fitted file"}
    netted = {}  # the fitted file through `vestim estimate` (its prefilter, then the estimator and the safety net), scored on the same part
    fitted_file = validation.vehicle_file
    filtered = prefiltered_log(log, fitted_file.prefilter)
    for estimator in estimators("estimator"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = estimate(filtered, fitted_file.vehicle, fitted_file.gains, observer=estimator.name).result
        netted[estimator.name] = rmse((np.degrees(np.arctan2(result.vy, result.vx)) - reference)[held_out])
    names = list(whole)
    lines = ["| Stanford drive, defaults | " + " | ".join(names) + " | beta = 0 |", "|---|" + "---|" * (len(names) + 1)]
    lines.append("| `stanford_base.toml`, whole drive [deg] | " + " | ".join(f"{whole[name]:.2f}" for name in names) + f" | {rmse(reference[finite]):.2f} |")
    lines.append(f"| fitted on t < {SPLIT:g} s, scored on t >= {SPLIT:g} s (`vestim validate`: the estimators alone) [deg] | "
                 + " | ".join(f"{fitted[name]:.4f}" for name in names) + f" | {rmse(reference[held_out]):.2f} |")  # fmt: skip
    lines.append("| the same file through `vestim estimate` (the safety net after each) [deg] | " + " | ".join(f"{netted[name]:.4f}" for name in names)
                 + f" | {rmse(reference[held_out]):.2f} |")  # fmt: skip
    return "\n".join(lines)


def _scored_drive(result, frame, late) -> dict:
    """A drive's errors and standard deviations on ``late`` (vx, vy, beta)."""
    beta = np.arctan2(result.vy, result.vx) - np.arctan2(frame["vy"].to_numpy(), frame["vx"].to_numpy())
    return {"t": frame["t"].to_numpy()[late], "vx": (result.vx - frame["vx"].to_numpy())[late], "vy": (result.vy - frame["vy"].to_numpy())[late], "beta": beta[late],
            "vx_std": result.std[late, STD_VX], "vy_std": result.std[late, STD_VY], "beta_std": result.std[late, STD_BETA]}  # fmt: skip


def uncertainty_table(truth: dict) -> str:
    """Coverage of the 95% intervals (docs/uncertainty.md): the defaults on the report half, and calibrated per car and file on its tune half.

    Per car, road, vehicle file and estimator: the drives of the tune half, one after the other, calibrate the
    scales (``vestim calibrate-uncertainty``'s conformal quantile); the report half's drives are scored with the
    defaults and with the calibrated scales.  Every estimator at its defaults (the safety net after it).
    """
    from vestim.physics.uncertainty import DEFAULT_UNCERTAINTY

    sensed = {case: pd.DataFrame(sensors_for(case).apply({name: frame[name].to_numpy() for name in frame.columns})) for case, frame in truth.items()}

    def scored(case, loaded, name, model) -> dict:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = estimate(sensed[case], loaded.vehicle, loaded.gains, observer=name, checks="off", uncertainty=model).result
        return _scored_drive(result, truth[case], truth[case]["t"].to_numpy() >= T_FROM)

    pooled: dict = {}
    for car in CARS:
        for road, _ in (("dry", 1.0), ("wet", WET_PEAK[car])):
            mine = [case for case in truth if case[0] == car and case[1] == road]
            tune_half, report_half = [case for case in mine if split_of(car, case[3]) == "tune"], [case for case in mine if split_of(car, case[3]) == "report"]
            for which in FILES:
                loaded = vehicle_file(car, which)
                for estimator in estimators("estimator"):
                    fit = [scored(case, loaded, estimator.name, DEFAULT_UNCERTAINTY) for case in tune_half]
                    offset, times = 0.0, []
                    for drive in fit:  # the tune half's drives one after the other
                        times.append(drive["t"] - drive["t"][0] + offset)
                        offset = times[-1][-1] + 1.0
                    times = np.concatenate(times)
                    scale_vx, _ = conformal_scale(times, np.concatenate([d["vx"] for d in fit]), np.concatenate([d["vx_std"] for d in fit]), block_time=1.0)
                    scale_vy, _ = conformal_scale(times, np.concatenate([d["vy"] for d in fit]), np.concatenate([d["vy_std"] for d in fit]), block_time=1.0)
                    calibrated = DEFAULT_UNCERTAINTY.replace(scale_vx=scale_vx, scale_vy=scale_vy)
                    for label, model in (("defaults", DEFAULT_UNCERTAINTY), ("calibrated on the tune half", calibrated)):
                        entry = pooled.setdefault((estimator.name, road, label), {key: [] for key in ("vx", "vy", "beta", "vx_std", "vy_std", "beta_std")})
                        for case in report_half:
                            for key, values in scored(case, loaded, estimator.name, model).items():
                                if key in entry:
                                    entry[key].append(values)
        print(f"  uncertainty: car {car}", file=sys.stderr, flush=True)
    lines = ["| estimator | road | intervals | vx | vy | beta | mean beta width [deg] |", "|---|---|---|---|---|---|---|"]
    for (name, road, label), entry in pooled.items():
        cells = [f"{100 * interval_coverage(np.concatenate(entry[key]), np.concatenate(entry[key + '_std'])):.1f}%" for key in ("vx", "vy", "beta")]
        width = np.degrees(interval_width(np.concatenate(entry["beta_std"])))
        lines.append(f"| {name} | {road} | {label} | " + " | ".join(cells) + f" | {width:.2f} |")
    return "\n".join(lines)


def stanford_uncertainty(dataset: Path) -> str:
    """The Stanford drive's intervals on t >= SPLIT: the base file's defaults, calibrated on t < SPLIT, and the fitted file calibrated the same way."""
    if not dataset.is_dir():
        return f"Stanford: {dataset} not present, skipped"
    from vestim.analysis.calibration import calibrate_uncertainty
    from vestim.analysis.identify import fit_tyres
    from vestim.io.columns import load_column_map
    from vestim.physics.params import load_vehicle_file
    from vestim.pipeline.sources import load_log, prefiltered_log

    base = load_vehicle_file(ROOT / "examples" / "vehicles" / "stanford_base.toml")
    log = load_log(dataset, load_column_map(ROOT / "examples" / "columns" / "stanford.toml"), base.vehicle, base.imu)
    fitted = fit_tyres(log, base.vehicle, until=SPLIT, prefilter=base.prefilter).vehicle_file(base)
    filtered = prefiltered_log(log, fitted.prefilter)
    columns = log.columns
    held = (columns["t"] >= SPLIT) & np.isfinite(columns["vx"]) & np.isfinite(columns["vy"])
    frame = pd.DataFrame({name: columns[name] for name in ("t", "vx", "vy")})
    lines = ["| Stanford, t >= 300 s | estimator | vx | vy | beta | mean beta width [deg] | beta RMSE [deg] |", "|---|---|---|---|---|---|---|"]
    # (label, the log the estimator reads, its vehicle file, calibrated on t < SPLIT)
    cases = (("`stanford_base.toml`, defaults", log, base, False), ("the same, calibrated on t < 300 s", log, base, True),
             ("fitted on t < 300 s (fit-tyre), calibrated there", filtered, fitted, True))  # fmt: skip
    for label, source, file, calibrated in cases:
        for estimator in estimators("estimator"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                chosen = dataclasses.replace(file, uncertainty=calibrate_uncertainty(source, file, estimator.name, SPLIT).after) if calibrated else file
                result = estimate(source, chosen.vehicle, chosen.observer_gains, observer=estimator.name, options=chosen.filter_tuning, uncertainty=chosen.uncertainty).result
            scored = _scored_drive(result, frame, held)
            cells = [f"{100 * interval_coverage(scored[key], scored[key + '_std']):.1f}%" for key in ("vx", "vy", "beta")]
            width = np.degrees(interval_width(scored["beta_std"]))
            lines.append(f"| {label} | {estimator.name} | " + " | ".join(cells) + f" | {width:.2f} | {np.degrees(np.sqrt(np.mean(scored['beta'] ** 2))):.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=("tune", "report", "all"), default="report")
    parser.add_argument("--csv", type=Path, help="write every row to this CSV")
    parser.add_argument("--cache", type=Path, default=ROOT / ".cache" / "generalization")
    parser.add_argument("--estimators", help="comma-separated names (default: every estimator)")
    parser.add_argument("--stanford", action="store_true", help="add the Stanford drive of ../shared (base and fitted file)")
    parser.add_argument("--uncertainty", action="store_true", help="only the coverage of the 95%% intervals (docs/uncertainty.md): defaults and calibrated")
    args = parser.parse_args()
    if args.uncertainty:
        if args.stanford:
            print(stanford_uncertainty(DATASET) + "\n")
        print(uncertainty_table(truth_drives(list(cases("all")), args.cache)))
        return
    if args.stanford:
        print(stanford(DATASET) + "\n")
    selected = list(cases(args.set))
    truth = truth_drives(selected, args.cache)
    rows = run(selected, truth, None if args.estimators is None else args.estimators.split(","))
    if args.csv is not None:
        pd.DataFrame([{**dataclasses.asdict(row), "ratio": row.ratio} for row in rows]).to_csv(args.csv, index=False)
    print(f"## {args.set}: {len(selected)} drives x {len(FILES)} vehicle files\n")
    print(summary(rows))
    for mode in MODES:
        print(f"\n### vy RMSE [m/s], nominal file, friction {mode}\n")
        print(per_drive(rows, mode))


if __name__ == "__main__":
    main()
