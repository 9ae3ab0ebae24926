"""`vestim report` on damaged and hostile outputs: one line and exit 2, no format-string injection, nothing read outside the output folder."""

import json
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vestim.cli.main import main
from vestim.io.manifest import MANIFEST_NAME, Manifest, manifest_path, write_manifest
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.report import build_report

SAMPLES = 200
STEP = 0.01  # s
RNG_SEED = 11


def _figure_ids(html: str) -> list[str]:
    return re.findall(r'data-figure="([^"]+)"', html)


def _report(output, capsys):
    """`vestim report OUTPUT` in-process: (exit code, stderr lines)."""
    try:
        main(["report", str(output)])
        code = 0
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr().err.splitlines()


def _assert_refused(output, capsys, *fragments):
    code, lines = _report(output, capsys)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("vestim: error:"), lines
    assert all(fragment in lines[0] for fragment in fragments), lines
    folder = output if Path(output).is_dir() else Path(output).parent
    assert not [path for path in folder.iterdir() if path.name.endswith(".html") or path.name.startswith(".")]


def _log_frame() -> pd.DataFrame:
    rng = np.random.default_rng(RNG_SEED)
    t = np.arange(SAMPLES) * STEP
    frame = pd.DataFrame({name: 0.1 + 0.01 * rng.standard_normal(SAMPLES) for name in LOG_REQUIRED})
    frame["t"] = t
    for wheel in ("fl", "fr", "rl", "rr"):
        frame[f"omega_{wheel}"] = 60.0 + rng.standard_normal(SAMPLES)
    return frame


def _estimate_output(folder: Path, log: Path, **changes) -> Path:
    """A log's estimate beside it in ``folder`` (written as `vestim estimate` would, without running the estimator)."""
    folder.mkdir(parents=True, exist_ok=True)
    frame = _log_frame()
    if not log.exists():
        log.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(log, index=False)
    estimate = folder / "drive_estimate.csv"
    pd.DataFrame({"t": frame["t"], "vx_hat": 20.0, "vy_hat": 0.1, "yaw_rate_hat": 0.01, "status": "ok"}).to_csv(estimate, index=False)
    values = dict(job="estimate", files={"estimate": estimate.name}, vehicle_source="car.toml", vehicle_toml=default_vehicle_text(),
                  settings={"log": str(log.resolve()), "columns": None, "observer": "smo"}, metrics={"rmse": {"vx": 0.1}, "max_abs_error": {"vx": 0.2}})  # fmt: skip
    values.update(changes)
    write_manifest(estimate, Manifest(**values))
    return estimate


def _sweep_output(folder: Path, replay: str) -> Path:
    rng = np.random.default_rng(RNG_SEED)
    runs = pd.DataFrame({"run": range(6), "seed": range(100, 106), "status": "ok", "draw_mass": rng.uniform(1400, 1600, 6),
                         **{column: rng.uniform(0.0, 0.1, 6) for column in ("rmse_vx", "rmse_vy", "rmse_yaw_rate")}})  # fmt: skip
    folder.mkdir(parents=True)
    runs.to_parquet(folder / "runs.parquet")
    summary = {"percentiles": {"rmse_vy": {"p50": 0.05}}, "influence_on_rmse_vy": {"mass": 0.3}, "worst_runs": [{"run": 2, "seed": 102, "rmse_vy": 0.09}]}
    (folder / "summary.json").write_text(json.dumps(summary))
    write_manifest(folder, Manifest(job="sweep", files={"runs": "runs.parquet", "summary": "summary.json"}, settings={"scenario": "paper", "replay": replay}))
    return folder


def _run_output(folder: Path) -> Path:
    folder.mkdir(parents=True)
    frame = _log_frame()[["t"]].assign(vx=20.0, vy=0.1, yaw_rate=0.01, vx_hat=20.0, vy_hat=0.1, yaw_rate_hat=0.01)
    frame.to_csv(folder / "timeseries.csv", index=False)
    (folder / "metrics.json").write_text(json.dumps({"rmse": {"vx": 0.0}, "max_abs_error": {"vx": 0.0}, "t_from": 2.0}))
    write_manifest(folder, Manifest(job="run", files={"timeseries": "timeseries.csv", "metrics": "metrics.json"}, settings={"scenario": "paper", "observer": "smo"}))
    return folder


def _edit_manifest(output: Path, edit) -> None:
    path = manifest_path(output)
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def test_a_replay_command_is_text_never_a_format_string(tmp_path, capsys):
    hostile = "vestim run {x} {seed.__class__.__mro__[1].__subclasses__} --seed {seed}"
    out = _sweep_output(tmp_path / "sweep", hostile)
    code, lines = _report(out, capsys)
    assert code == 0, lines
    html = (out / "report.html").read_text()
    assert "vestim run {x} {seed.__class__.__mro__[1].__subclasses__} --seed 102" in html
    assert "built-in method" not in html and "subclasses of" not in html


def _set(section, key, value):
    return lambda data: data[section].__setitem__(key, value)


@pytest.mark.parametrize(
    "edit, fragment",
    [
        (_set("settings", "log", 5), "settings.log must be text"),
        (_set("settings", "observer", ["smo"]), "settings.observer must be text"),
        (_set("metrics", "rmse", 5), "metrics.rmse must be a table"),
        (_set("metrics", "rmse", {"vx": "fast"}), "metrics.rmse.vx must be a finite number"),
        (lambda data: data.__setitem__("vehicle_toml", "mass ="), "vehicle_toml: not valid TOML"),
        (lambda data: data.__setitem__("vehicle_toml", "a = " + "[" * 100_000 + "]" * 100_000), "vehicle_toml: nested too deeply"),
        (lambda data: data.__setitem__("vehicle_toml", "[vehicle]\nmass = -1\n"), "vehicle_toml"),
    ],
)
def test_a_damaged_estimate_manifest_is_one_line_naming_the_file_and_key(tmp_path, capsys, edit, fragment):
    estimate = _estimate_output(tmp_path, tmp_path / "drive.csv")
    _edit_manifest(estimate, edit)
    _assert_refused(estimate, capsys, "drive_estimate.manifest.json", fragment)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('{"format": "vestim-output", "version": 1, "x": ' + "9" * 5000 + "}", "damaged manifest"),
        ("[" * 100_000, "nested too deeply"),
        ('{"format": "vestim-output", "version": true}', "manifest version True"),
    ],
)
def test_a_manifest_the_json_reader_chokes_on_is_one_line(tmp_path, capsys, text, fragment):
    out = _run_output(tmp_path / "run")
    (out / MANIFEST_NAME).write_text(text)
    _assert_refused(out, capsys, MANIFEST_NAME, fragment)


def test_an_estimates_column_of_text_is_one_line(tmp_path, capsys):
    out = tmp_path / "cmp"
    out.mkdir()
    frame = _log_frame()[["t"]].assign(vx=20.0, **{"smo.vx_hat": 20.0, "a.b.status": "text"})
    frame.to_parquet(out / "estimates.parquet")
    pd.DataFrame({"estimator": ["smo"], "rmse_vx": [0.0]}).to_csv(out / "comparison.csv", index=False)
    write_manifest(out, Manifest(job="compare", files={"comparison": "comparison.csv", "estimates": "estimates.parquet"}, settings={"source": "paper"}))
    _assert_refused(out, capsys, "estimates.parquet", "column 'a.b.status' must hold numbers")


@pytest.mark.parametrize(
    "summary, fragment",
    [
        ({"percentiles": 3}, "percentiles must be a table"),
        ({"worst_runs": {"a": 1}}, "worst_runs must be a list"),
        ({"influence_on_rmse_vy": {"mass": "x"}}, "influence_on_rmse_vy.mass"),
    ],
)
def test_a_damaged_sweep_summary_is_one_line(tmp_path, capsys, summary, fragment):
    out = _sweep_output(tmp_path / "sweep", "vestim run paper --seed {seed}")
    (out / "summary.json").write_text(json.dumps(summary))
    _assert_refused(out, capsys, "summary.json", fragment)


def test_a_damaged_metrics_file_is_one_line(tmp_path, capsys):
    out = _run_output(tmp_path / "run")
    (out / "metrics.json").write_text(json.dumps({"rmse": {"vx": [1]}}))
    _assert_refused(out, capsys, "metrics.json", "rmse.vx must be a finite number")


def test_a_log_outside_the_output_folder_is_not_read(tmp_path, capsys):
    """settings.log = /etc/passwd (or any file outside): neither read, nor quoted, nor drawn; the page says why."""
    for log in (Path("/etc/passwd"), tmp_path / "elsewhere" / "secret.csv"):
        estimate = _estimate_output(tmp_path / "est" / log.stem, log)
        code, lines = _report(estimate, capsys)
        assert code == 0, lines
        html = estimate.with_name("drive_estimate.report.html").read_text()
        assert _figure_ids(html) == ["estimates", "status"]  # the estimate alone: no inputs, no reference from the log
        assert "is not inside the output folder" in html and "root:x:0:0" not in html


def test_a_log_inside_the_output_folder_is_drawn(tmp_path):
    estimate = _estimate_output(tmp_path, tmp_path / "logs" / "drive.csv")
    assert "inputs" in _figure_ids(build_report(estimate))


def _link_out(out: Path, secret: Path) -> None:
    (out / "timeseries.csv").unlink()
    os.symlink(secret, out / "timeseries.csv")


def _folder_out(out: Path, secret: Path) -> None:
    os.symlink(secret.parent, out / "data")
    _edit_manifest(out, lambda data: data["files"].__setitem__("timeseries", f"data/{secret.name}"))


def _manifest_out(out: Path, secret: Path) -> None:
    elsewhere = secret.parent / MANIFEST_NAME
    elsewhere.write_text((out / MANIFEST_NAME).read_text())
    (out / MANIFEST_NAME).unlink()
    os.symlink(elsewhere, out / MANIFEST_NAME)


@pytest.mark.parametrize(
    "link, fragment",
    [(_link_out, "link out of the output folder"), (_folder_out, "link out of the output folder"), (_manifest_out, "a link to a file outside its folder")],
)
def test_no_link_out_of_the_output_folder_is_followed(tmp_path, capsys, link, fragment):
    secret = tmp_path / "secret" / "timeseries.csv"
    secret.parent.mkdir()
    secret.write_text("t,vx,vy,yaw_rate\n0,1234.5,0,0\n1,1234.5,0,0\n")
    out = _run_output(tmp_path / "run")
    link(out, secret)
    _assert_refused(out, capsys, fragment)


def test_a_link_inside_the_output_folder_is_followed(tmp_path):
    out = _run_output(tmp_path / "run")
    (out / "data").mkdir()
    (out / "timeseries.csv").rename(out / "data" / "timeseries.csv")
    os.symlink(out / "data" / "timeseries.csv", out / "timeseries.csv")
    assert "estimates" in _figure_ids(build_report(out))


def test_a_path_with_a_newline_is_one_line(tmp_path, capsys):
    out = _run_output(tmp_path / "run\nx")
    (out / "timeseries.csv").unlink()
    _assert_refused(out, capsys, "run\\nx", "listed in the manifest, missing")


def test_a_null_error_table_is_no_table(tmp_path):
    estimate = _estimate_output(tmp_path, tmp_path / "drive.csv", metrics={"rmse": None, "max_abs_error": {"vx": 0.2}})
    assert "Errors against the log" in build_report(estimate)
