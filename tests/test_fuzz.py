"""Hostile input: random bytes, truncated and mangled files never end in anything but a result or a VestimError.

The default run tries a few hundred inputs per reader; `pytest -m fuzz` tries 10,000 and more
(reproducible: derandomized hypothesis).  A VestimError is what the CLI prints as one line
with exit code 2; any other exception would be a traceback.  The readers: logs (CSV bytes,
Parquet values and Parquet schemas), vehicle files, column maps, scenario, sensor and spread
files, and the manifests `vestim report` reads (mangled JSON text, and valid manifests with
hostile values).
"""

import json
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vestim.analysis.spread import load_spread
from vestim.analysis.stability.envelope import load_envelope
from vestim.errors import VestimError
from vestim.io.columns import load_column_map
from vestim.io.manifest import Manifest, read_manifest, write_manifest
from vestim.io.logs import read_log
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle, default_vehicle_text, load_vehicle_file
from vestim.pipeline.sources import load_log
from vestim.report import write_report
from vestim.simulation.scenario_files import load_scenario_file
from vestim.simulation.sensors import load_sensors

ROOT = Path(__file__).resolve().parents[1]
FUZZ_EXAMPLES = 3000  # per reader with -m fuzz (7 readers: about 20,000 inputs)
QUICK_EXAMPLES = 150
#: With -m fuzz, per reader of the second set (spread files, manifests, Parquet schemas); each report is a page.
FUZZ_REPORT_EXAMPLES = 1500
QUICK_REPORT_EXAMPLES = 60

GOOD_CSV = ",".join(LOG_REQUIRED) + "\n" + "\n".join(
    ",".join(f"{v:.6g}" for v in (k * 0.01, 0.1, 0.2, 0.01, 80, 80, 80, 80, 0.001)) for k in range(60)
) + "\n"  # fmt: skip


TRIED = {"inputs": 0}


def _accepts(call):
    TRIED["inputs"] += 1
    try:
        call()
    except VestimError as error:
        assert "\n" not in str(error).strip(), str(error)


def _mangle(data: bytes, cuts, inserts) -> bytes:
    for position, payload in zip(cuts, inserts):
        position = position % (len(data) + 1)
        data = data[:position] + payload + data[position:]
    return data


mangled_text = st.tuples(
    st.lists(st.integers(0, 10_000), max_size=4),
    st.lists(st.sampled_from([b",", b"\n", b"nan", b"1e309", b"-", b"\xff\xfe", b'"', b"abc", b"\x00", b"\xc3\xa9", b"omega_fl", b"[", b"]", b"=", b"-1e300", b""]), max_size=4),
    st.integers(0, 5000),
)


def _fuzz(examples):
    return settings(max_examples=examples, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


def _csv_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    data = _mangle(GOOD_CSV.encode(), cuts, inserts)[: max(truncate, 0) or None]
    path = tmp_path_factory.mktemp("csv") / "log.csv"
    path.write_bytes(data)
    _accepts(lambda: load_log(path, vehicle=default_vehicle()))


def _vehicle_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    data = _mangle(default_vehicle_text().encode(), cuts, inserts)[: max(truncate, 0) or None]
    path = tmp_path_factory.mktemp("toml") / "car.toml"
    path.write_bytes(data)
    _accepts(lambda: load_vehicle_file(path))


def _map_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    text = b'[columns.ax]\nname = "a"\nunit = "g"\nsign = -1\n[columns.steer]\nname = "d"\nunit = "deg"\nsteering_ratio = 15.0\n'
    path = tmp_path_factory.mktemp("map") / "map.toml"
    path.write_bytes(_mangle(text, cuts, inserts)[: max(truncate, 0) or None])
    _accepts(lambda: load_column_map(path))


SCENARIO_TEXT = (ROOT / "examples" / "scenarios" / "split_brake_turn.toml").read_bytes()
SENSOR_TEXT = b"""seed = 7
[noise]
ax = 0.1
omega_fl = 0.1
[bias]
ay = 0.05
[quantization]
steer = 0.001
[delay]
yaw_rate = 0.02
[[dropout]]
start = 5.0
end = 5.2
channels = ["ax", "ay"]
[stuck]
omega_rl = 3.0
[dead]
omega_fl = 6.0
"""


def _scenario_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    path = tmp_path_factory.mktemp("scenario") / "drive.toml"
    path.write_bytes(_mangle(SCENARIO_TEXT, cuts, inserts)[: max(truncate, 0) or None])
    _accepts(lambda: load_scenario_file(path).input_table())


def _sensor_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    path = tmp_path_factory.mktemp("sensors") / "sensors.toml"
    path.write_bytes(_mangle(SENSOR_TEXT, cuts, inserts)[: max(truncate, 0) or None])
    _accepts(lambda: load_sensors(path))


def _bytes_case(tmp_path_factory, data, suffix):
    path = tmp_path_factory.mktemp("bytes") / f"log{suffix}"
    path.write_bytes(data)
    _accepts(lambda: load_log(path, vehicle=default_vehicle()))


numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30), st.text(max_size=5), st.booleans())


def _values_case(tmp_path_factory, values):
    import pandas as pd

    frame = pd.DataFrame({name: [values[i % len(values)] for i in range(3)] for name in LOG_REQUIRED})
    path = tmp_path_factory.mktemp("values") / "log.parquet"
    try:
        frame.to_parquet(path)
    except Exception:  # mixed types pyarrow cannot store: nothing to read
        return
    _accepts(lambda: read_log(path))


@pytest.mark.parametrize("examples", [pytest.param(QUICK_EXAMPLES, id="quick"), pytest.param(FUZZ_EXAMPLES, id="fuzz", marks=pytest.mark.fuzz)])
def test_fuzz_readers(tmp_path_factory, examples, capsys):
    TRIED["inputs"] = 0
    given(mangled_text)(_fuzz(examples)(lambda case: _csv_case(tmp_path_factory, case)))()
    given(mangled_text)(_fuzz(examples)(lambda case: _vehicle_case(tmp_path_factory, case)))()
    given(mangled_text)(_fuzz(examples)(lambda case: _map_case(tmp_path_factory, case)))()
    given(mangled_text)(_fuzz(examples)(lambda case: _scenario_case(tmp_path_factory, case)))()
    given(mangled_text)(_fuzz(examples)(lambda case: _sensor_case(tmp_path_factory, case)))()
    given(st.binary(max_size=400), st.sampled_from([".csv", ".parquet", ".mf4", ".txt"]))(_fuzz(examples)(lambda data, suffix: _bytes_case(tmp_path_factory, data, suffix)))()
    given(st.lists(numbers, min_size=1, max_size=4))(_fuzz(examples)(lambda values: _values_case(tmp_path_factory, values)))()
    tried = TRIED["inputs"]
    with capsys.disabled():
        print(f"\nfuzz: {tried} hostile inputs tried, none ended in anything but a result or a one-line VestimError")
    assert tried >= (10_000 if examples == FUZZ_EXAMPLES else 300)


def test_the_cli_on_mangled_files_exits_0_or_2_with_one_line(tmp_path):
    """End to end: mangled logs and scenario files through `vestim estimate` / `vestim run`."""
    import random
    import subprocess
    import sys

    from vestim.physics.params import default_vehicle_text

    rng = random.Random(5)
    car = tmp_path / "car.toml"
    car.write_text(default_vehicle_text())
    payloads = [b",", b"\n", b"nan", b"1e309", b"\xff\xfe", b'"', b"omega_fl", b"[", b"=", b"-1e300"]
    for case in range(6):
        data = _mangle(GOOD_CSV.encode(), [rng.randrange(10_000) for _ in range(3)], [rng.choice(payloads) for _ in range(3)])
        log = tmp_path / f"log{case}.csv"
        log.write_bytes(data[: rng.randrange(len(data) // 2, len(data) + 1)])
        scenario = tmp_path / f"scenario{case}.toml"
        scenario.write_bytes(_mangle(SCENARIO_TEXT, [rng.randrange(2_000) for _ in range(2)], [rng.choice(payloads) for _ in range(2)]))
        for command in (
            ["estimate", str(log), "--vehicle", str(car), "--out", str(tmp_path / f"est{case}.csv")],
            ["run", str(scenario), "--dt", "1e-3", "--no-plots", "--out", str(tmp_path / f"run{case}")],
        ):
            result = subprocess.run([sys.executable, "-m", "vestim", *command], capture_output=True, text=True, timeout=120)
            assert result.returncode in (0, 2), result.stderr
            if result.returncode == 2:
                assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr


SPREAD_TEXT = b"""[spread.mass]
distribution = "uniform"
low = -0.15
high = 0.15
[spread.friction]
distribution = "normal"
relative = true
mean = 0.0
std = 0.05
[spread.initial_vy]
distribution = "normal"
relative = false
mean = 0.0
std = 0.2
"""


def _spread_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    path = tmp_path_factory.mktemp("spread") / "spread.toml"
    path.write_bytes(_mangle(SPREAD_TEXT, cuts, inserts)[: max(truncate, 0) or None])
    _accepts(lambda: load_spread(path))


#: Arrays nested within each other, and inline tables: far beyond what the TOML parser recurses into.
NESTING = 100_000
DEEP_TOML = {"arrays": "a = " + "[" * NESTING + "]" * NESTING + "\n", "inline tables": "a = " + "{b = " * NESTING + "1" + "}" * NESTING + "\n"}
TOML_READERS = {
    "vehicle": load_vehicle_file, "column map": load_column_map, "scenario": load_scenario_file,
    "spread": load_spread, "sensors": load_sensors, "envelope": load_envelope,
}  # fmt: skip


@pytest.mark.parametrize("shape", DEEP_TOML)
@pytest.mark.parametrize("reader", TOML_READERS)
def test_deeply_nested_toml_is_one_line_naming_the_file(tmp_path, reader, shape):
    path = tmp_path / "deep.toml"
    path.write_text(DEEP_TOML[shape])
    with pytest.raises(VestimError) as raised:
        TOML_READERS[reader](path)
    message = str(raised.value)
    assert message.startswith(f"{path}: nested too deeply") and "\n" not in message


#: The output the manifest fuzz starts from: a log, its estimate beside it, and the estimate's manifest.
ESTIMATE_NAME = "drive_estimate.csv"
ESTIMATE_MANIFEST = "drive_estimate.manifest.json"
#: The base output of the current fuzz run: "folder" -> its path (made once per run, copied for each input).
BASE_OUTPUT = {}


def _base_output(folder: Path) -> Path:
    """A finished estimate (as `vestim estimate` writes it) in ``folder``: its log, the estimate and its manifest."""
    folder.mkdir(parents=True)
    (folder / "drive.csv").write_text(GOOD_CSV)
    rows = GOOD_CSV.count("\n") - 1
    (folder / ESTIMATE_NAME).write_text("t,vx_hat,vy_hat,yaw_rate_hat,status\n" + "".join(f"{k * 0.01:.2f},20.0,0.1,0.01,ok\n" for k in range(rows)))
    manifest = Manifest(job="estimate", files={"estimate": ESTIMATE_NAME}, command="vestim estimate drive.csv", vehicle_source="car.toml",
                        vehicle_toml=default_vehicle_text(), settings={"log": str((folder / "drive.csv").resolve()), "columns": None, "observer": "smo"},
                        metrics={"rmse": {"vx": 0.1, "vy": 0.01}, "max_abs_error": {"vx": 0.2, "vy": 0.02}})  # fmt: skip
    write_manifest(folder / ESTIMATE_NAME, manifest)
    return folder


def _report_accepts(tmp_path_factory, manifest_bytes: bytes):
    folder = tmp_path_factory.mktemp("report") / "out"
    shutil.copytree(BASE_OUTPUT["folder"], folder)
    (folder / ESTIMATE_MANIFEST).write_bytes(manifest_bytes)
    _accepts(lambda: read_manifest(folder / ESTIMATE_NAME))
    _accepts(lambda: write_report(folder / ESTIMATE_NAME, folder / "report.html"))
    assert not [path for path in folder.iterdir() if path.name.startswith(".")]  # no temporary file left


def _manifest_text_case(tmp_path_factory, case):
    cuts, inserts, truncate = case
    text = (BASE_OUTPUT["folder"] / ESTIMATE_MANIFEST).read_bytes()
    _report_accepts(tmp_path_factory, _mangle(text, [cut * 7 for cut in cuts], inserts)[: max(truncate * 3, 0) or None])


json_values = st.recursive(
    st.one_of(
        st.none(), st.booleans(), st.floats(), st.integers(-(10**20), 10**20), st.text(max_size=12),
        st.sampled_from(["{x}", "{seed}", "/etc/passwd", "..", "drive.csv", "mass =", "[" * 2000]),
    ),  # fmt: skip
    lambda children: st.one_of(st.lists(children, max_size=3), st.dictionaries(st.text(max_size=6), children, max_size=3)),
    max_leaves=6,
)
#: Where a hostile value goes in a manifest: a key path.
MANIFEST_KEYS = (
    ("job",), ("files",), ("files", "estimate"), ("files", "metrics"), ("command",), ("vehicle_source",), ("vehicle_toml",), ("settings",),
    ("settings", "log"), ("settings", "columns"), ("settings", "observer"), ("settings", "sensors"), ("settings", "replay"), ("settings", "t_from"),
    ("metrics",), ("metrics", "rmse"), ("metrics", "rmse", "vx"), ("metrics", "max_abs_error"), ("metrics", "t_from"), ("version",), ("format",), ("created",),
)  # fmt: skip


def _manifest_values_case(tmp_path_factory, changes):
    data = json.loads((BASE_OUTPUT["folder"] / ESTIMATE_MANIFEST).read_text())
    for keys, value in changes:
        target = data
        for key in keys[:-1]:
            target = target.setdefault(key, {}) if isinstance(target, dict) else {}
        if isinstance(target, dict):
            target[keys[-1]] = value
    _report_accepts(tmp_path_factory, json.dumps(data).encode())


#: The Parquet column types a log's columns are given in the schema fuzz.
ARROW_KINDS = ("float64", "list", "struct", "string", "bool", "int64", "timestamp", "dictionary", "null", "map", "float32", "large_string")


def _arrow_column(kind: str, rows: int):
    import pyarrow as pa

    values = [0.1 * (k + 1) for k in range(rows)]
    made = {
        "float64": lambda: pa.array(values, pa.float64()),
        "float32": lambda: pa.array(values, pa.float32()),
        "list": lambda: pa.array([[value, value] for value in values], pa.list_(pa.float64())),
        "struct": lambda: pa.array([{"a": value} for value in values], pa.struct([("a", pa.float64())])),
        "string": lambda: pa.array([f"{value:g}" for value in values], pa.string()),
        "large_string": lambda: pa.array(["x"] * rows, pa.large_string()),
        "bool": lambda: pa.array([k % 2 == 0 for k in range(rows)], pa.bool_()),
        "int64": lambda: pa.array(list(range(rows)), pa.int64()),
        "timestamp": lambda: pa.array(list(range(rows)), pa.timestamp("ns")),
        "dictionary": lambda: pa.array(["a", "b"] * (rows // 2) + ["a"] * (rows % 2)).dictionary_encode(),
        "null": lambda: pa.nulls(rows),
        "map": lambda: pa.array([[("k", value)] for value in values], pa.map_(pa.string(), pa.float64())),
    }
    return made[kind]()


def _schema_case(tmp_path_factory, kinds, extras, rows):
    import pyarrow as pa
    import pyarrow.parquet

    columns = {name: _arrow_column(kind, rows) for name, kind in zip(LOG_REQUIRED, kinds)}
    columns.update({name: _arrow_column(kind, rows) for name, kind in extras})
    path = tmp_path_factory.mktemp("schema") / "log.parquet"
    pyarrow.parquet.write_table(pa.table(columns), path)
    _accepts(lambda: read_log(path))
    _accepts(lambda: load_log(path, vehicle=default_vehicle()))


schema_cases = (
    st.lists(st.sampled_from(ARROW_KINDS), min_size=len(LOG_REQUIRED), max_size=len(LOG_REQUIRED)),
    st.lists(
        st.tuples(st.sampled_from(["vx", "vy", "mu_fl", "torque_fl", "extra", "yaw_rate_measured", "t.x"]), st.sampled_from(ARROW_KINDS)),
        max_size=3, unique_by=lambda item: item[0],
    ),  # fmt: skip
    st.integers(0, 12),
)


@pytest.mark.parametrize("examples", [pytest.param(QUICK_REPORT_EXAMPLES, id="quick"), pytest.param(FUZZ_REPORT_EXAMPLES, id="fuzz", marks=pytest.mark.fuzz)])
def test_fuzz_spread_files_manifests_and_parquet_schemas(tmp_path_factory, examples, capsys):
    TRIED["inputs"] = 0
    BASE_OUTPUT["folder"] = _base_output(tmp_path_factory.mktemp("base") / "out")
    given(mangled_text)(_fuzz(examples)(lambda case: _spread_case(tmp_path_factory, case)))()
    given(mangled_text)(_fuzz(examples)(lambda case: _manifest_text_case(tmp_path_factory, case)))()
    changes = st.lists(st.tuples(st.sampled_from(MANIFEST_KEYS), json_values), min_size=1, max_size=3)
    given(changes)(_fuzz(examples)(lambda change: _manifest_values_case(tmp_path_factory, change)))()
    given(*schema_cases)(_fuzz(examples)(lambda kinds, extras, rows: _schema_case(tmp_path_factory, kinds, extras, rows)))()
    tried = TRIED["inputs"]
    with capsys.disabled():
        print(f"\nfuzz: {tried} hostile spread files, manifests and Parquet schemas tried, none ended in anything but a result or a one-line VestimError")
    assert tried >= (6 * FUZZ_REPORT_EXAMPLES if examples == FUZZ_REPORT_EXAMPLES else 4 * QUICK_REPORT_EXAMPLES)
