"""Atomic output: a killed run leaves every output file complete (the previous one or the new one) or absent."""

import json
import signal
import subprocess
import sys
import time

import pandas as pd

from vestim.io.files import atomic_path, write_text

PNG_END = b"IEND\xaeB`\x82"


def test_atomic_path_keeps_the_old_file_on_error(tmp_path):
    target = tmp_path / "out.txt"
    write_text(target, "old\n")
    try:
        with atomic_path(target) as temporary:
            temporary.write_text("half")
            raise RuntimeError("killed")
    except RuntimeError:
        pass
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def _complete(out):
    """Every output that exists is whole: the CSV has all its rows, the JSON parses, each PNG ends."""
    for path in out.iterdir():
        if path.name.startswith("."):
            continue  # a temporary file the killed process could not remove; never a target name
        if path.suffix == ".csv":
            assert len(pd.read_csv(path)) == 15001, path
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".png":
            assert path.read_bytes().endswith(PNG_END), path


def test_killing_vestim_run_never_leaves_a_partial_file(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "vestim", "run", "paper", "--dt", "1e-4", "--out", str(out)]
    assert subprocess.run(command, capture_output=True).returncode == 0
    durations = []  # the shorter of two timed runs: a slow one (a busy host) would put the kills after the end
    for _ in range(2):
        started = time.perf_counter()
        assert subprocess.run(command[:-4] + ["--dt", "5e-5", "--out", str(out)], capture_output=True).returncode == 0
        durations.append(time.perf_counter() - started)
    duration = min(durations)
    kills = 0
    for fraction in (0.3, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95):
        process = subprocess.Popen(command[:-4] + ["--dt", "5e-5", "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(fraction * duration)
        if process.poll() is None:
            process.send_signal(signal.SIGKILL)
            kills += 1
        process.wait()
        _complete(out)
    assert kills >= 4  # most attempts really killed it mid-run


def _estimate_complete(path, rows):
    """The estimate file, if it exists, has every row and the status column."""
    if path.exists():
        table = pd.read_csv(path)
        assert len(table) == rows and list(table.columns)[-1] == "friction_status", path


def test_killing_vestim_estimate_never_leaves_a_partial_file(tmp_path, vehicle):
    import numpy as np

    from vestim.physics.params import default_vehicle_text

    rows = 400_000  # 400 s at 1 kHz: writing the CSV takes a noticeable part of the run
    t = np.arange(rows) * 1e-3
    speed = 20.0 + np.sin(0.05 * t)
    frame = pd.DataFrame(
        {"t": t, "ax": 0.05 * np.cos(0.05 * t), "ay": 0.0, "yaw_rate": 0.0, "steer": 0.0, "vx": speed, "vy": 0.0,
         **{f"omega_{w}": speed / vehicle.wheel_radius for w in ("fl", "fr", "rl", "rr")}}
    )  # fmt: skip
    log = tmp_path / "drive.parquet"
    frame.to_parquet(log)
    car = tmp_path / "car.toml"
    car.write_text(default_vehicle_text())
    out = tmp_path / "estimate.csv"
    command = [sys.executable, "-m", "vestim", "estimate", str(log), "--vehicle", str(car), "--out", str(out), "--metrics", str(tmp_path / "m.json")]
    durations = []
    for _ in range(2):  # the shorter of two runs: a first run that loads (or compiles) the kernels is slower
        started = time.perf_counter()
        result = subprocess.run(command, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        durations.append(time.perf_counter() - started)
    duration = min(durations)
    _estimate_complete(out, rows)
    kills = 0
    for fraction in (0.4, 0.55, 0.7, 0.8, 0.88, 0.94):
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(fraction * duration)
        if process.poll() is None:
            process.send_signal(signal.SIGKILL)
            kills += 1
        process.wait()
        _estimate_complete(out, rows)
        json.loads((tmp_path / "m.json").read_text())
    out.unlink()  # a first run killed before its first write leaves nothing
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5 * duration)
    process.send_signal(signal.SIGKILL)
    process.wait()
    _estimate_complete(out, rows)
    assert kills >= 3
