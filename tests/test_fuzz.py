"""Hostile input: random bytes, truncated and mangled files never end in anything but a result or a VestimError.

The default run tries a few hundred inputs per reader; `pytest -m fuzz` tries 10,000 and more
(reproducible: derandomized hypothesis).  A VestimError is what the CLI prints as one line
with exit code 2; any other exception would be a traceback.
"""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vestim.errors import VestimError
from vestim.io.columns import load_column_map
from vestim.io.logs import read_log
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle, default_vehicle_text, load_vehicle_file
from vestim.pipeline.sources import load_log
from vestim.simulation.scenario_files import load_scenario_file
from vestim.simulation.sensors import load_sensors

ROOT = Path(__file__).resolve().parents[1]
FUZZ_EXAMPLES = 3000  # per reader with -m fuzz (7 readers: about 20,000 inputs)
QUICK_EXAMPLES = 150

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
