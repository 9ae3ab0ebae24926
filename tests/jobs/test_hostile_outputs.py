"""Outputs that would replace an input, outputs of a glob outside --out, and an estimate killed before its manifest."""

import json
import os
from pathlib import Path

import pytest
from conftest import run_cli as run

from vestim.errors import InputError
from vestim.physics.params import default_vehicle_text
from vestim.pipeline.outputs import place_inside, refuse_overwriting_inputs


@pytest.fixture()
def drive(paper_log):
    """The paper scenario's drive at 1 kHz: our schema, the road's friction and a reference."""
    return paper_log.copy()


@pytest.fixture()
def inputs(tmp_path, drive):
    """A log and a vehicle file in ``tmp_path``, and their bytes (to check they are left as they were)."""
    log, vehicle = tmp_path / "X.csv", tmp_path / "car.toml"
    drive.to_csv(log, index=False)
    vehicle.write_text(default_vehicle_text())
    return log, vehicle, {log: log.read_bytes(), vehicle: vehicle.read_bytes()}




def test_no_output_may_replace_an_input(inputs, tmp_path, capsys):
    log, vehicle, original = inputs
    (tmp_path / "link.csv").symlink_to(log)
    os.link(log, tmp_path / "hard.csv")
    cases = [
        ("estimate", log, "--vehicle", vehicle, "--out", log),
        ("estimate", log, "--vehicle", vehicle, "--out", tmp_path / "sub" / ".." / "X.csv"),
        ("estimate", log, "--vehicle", vehicle, "--out", tmp_path / "link.csv"),
        ("estimate", log, "--vehicle", vehicle, "--out", tmp_path / "hard.csv"),
        ("estimate", log, "--vehicle", vehicle, "--metrics", log),
        ("estimate", log, "--vehicle", vehicle, "--metrics", vehicle),
        ("fit-tyre", log, "--vehicle", vehicle, "--out", log),
        ("fit-tyre", log, "--vehicle", vehicle, "--out", vehicle),
        ("fit-tyre", log, "--vehicle", vehicle, "--plot", log),
        ("validate", tmp_path / "validation.csv", "--vehicle", vehicle, "--split", 8, "--out", tmp_path),
        ("tune", log, "--vehicle", vehicle, "--out", vehicle),
    ]
    (tmp_path / "validation.csv").write_bytes(original[log])
    for case in cases:
        code, _, err = run(capsys, *case)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("vestim: error: ") and "would replace the input" in lines[0], (case, err)
        for path, content in original.items():
            assert path.read_bytes() == content, case
        assert not (tmp_path / "X_estimate.csv").exists() and not (tmp_path / "X.manifest.json").exists()
    assert (tmp_path / "validation.csv").read_bytes() == original[log] and not (tmp_path / "manifest.json").exists()


def test_two_outputs_may_not_share_a_path(inputs, tmp_path, capsys):
    log, vehicle, _ = inputs
    code, _, err = run(capsys, "estimate", log, "--vehicle", vehicle, "--out", tmp_path / "e.csv", "--metrics", tmp_path / "e.csv")
    assert code == 2 and err.strip().splitlines() == [f"vestim: error: {tmp_path / 'e.csv'}: given for two outputs ({tmp_path / 'e.csv'} too): choose different paths"]
    assert not (tmp_path / "e.csv").exists()


def test_refuse_overwriting_inputs_in_an_input_folder(tmp_path):
    folder = tmp_path / "signals"
    folder.mkdir()
    (folder / "ax.txt").write_text("0\n")
    with pytest.raises(InputError, match="is inside the input"):
        refuse_overwriting_inputs([folder / "ax.txt"], [folder])
    refuse_overwriting_inputs([tmp_path / "signals_estimate.csv", None], [folder, None])


def test_a_killed_estimate_leaves_no_manifest_that_labels_it_wrong(inputs, tmp_path, capsys, monkeypatch):
    """Killed between the estimate's rename and its manifest: the old manifest is gone, so `vestim report` refuses instead of labelling the new estimate with the old settings."""
    log, vehicle, _ = inputs
    out = tmp_path / "est.csv"
    assert run(capsys, "estimate", log, "--vehicle", vehicle, "--out", out, "--friction", "known")[0] == 0
    assert json.loads((tmp_path / "est.manifest.json").read_text())["settings"]["friction"] == "known"
    import vestim.jobs.logs

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(vestim.jobs.logs, "record_output", killed)
    before = out.read_bytes()
    assert run(capsys, "estimate", log, "--vehicle", vehicle, "--out", out, "--friction", "estimate")[0] == 130
    assert out.read_bytes() != before and not (tmp_path / "est.manifest.json").exists()
    code, _, err = run(capsys, "report", out)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "not a vestim output" in err, err


def test_a_refused_estimate_keeps_the_previous_output_set(inputs, tmp_path, capsys, drive):
    log, vehicle, _ = inputs
    out = tmp_path / "est.csv"
    assert run(capsys, "estimate", log, "--vehicle", vehicle, "--out", out)[0] == 0
    files = {path: path.read_bytes() for path in (out, tmp_path / "est.manifest.json")}
    drive.assign(vx=drive["vx"].where(drive.index != 10, 1e308)).to_csv(log, index=False)
    assert run(capsys, "estimate", log, "--vehicle", vehicle, "--out", out)[0] == 2
    assert all(path.read_bytes() == content for path, content in files.items())


def test_place_inside_keeps_a_globs_matches_inside():
    assert place_inside(Path("a/../../elsewhere/x.csv")).as_posix() == "elsewhere/x.csv"
    assert place_inside(Path("a/./b/../x.csv")).as_posix() == "a/x.csv"
    assert place_inside(Path("/abs/x.csv")).as_posix() == "abs/x.csv"
    with pytest.raises(InputError):
        place_inside(Path("a/.."))


def test_a_glob_with_dot_dots_writes_inside_out(drive, tmp_path, capsys):
    (tmp_path / "logs" / "a").mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    vehicle = tmp_path / "car.toml"
    vehicle.write_text(default_vehicle_text())
    for name in ("one", "two"):
        drive.iloc[:3000].to_csv(tmp_path / "elsewhere" / f"{name}.csv", index=False)
    out = tmp_path / "out"
    pattern = f"{tmp_path}/logs/*/../../elsewhere/*.csv"
    code, _, err = run(capsys, "estimate", pattern, "--vehicle", vehicle, "--out", out, "--workers", 1)
    assert code == 0, err
    assert sorted(path.name for path in (tmp_path / "elsewhere").iterdir()) == ["one.csv", "two.csv"]
    assert sorted(path.relative_to(out).as_posix() for path in out.rglob("*_estimate.parquet")) == ["elsewhere/one_estimate.parquet", "elsewhere/two_estimate.parquet"]


def test_a_log_path_with_a_newline_stays_a_comment_in_the_fitted_vehicle_file(drive, tmp_path, capsys):
    """The fitted file's header names the log: a newline in its path would start a TOML line of the path's text."""
    from vestim.physics.params import load_vehicle_file

    folder = tmp_path / "x\nmass = 1.0\n"
    folder.mkdir()
    log, vehicle, fitted = folder / "drive.csv", tmp_path / "car.toml", tmp_path / "fitted.toml"
    drive.to_csv(log, index=False)
    vehicle.write_text(default_vehicle_text())
    code, _, err = run(capsys, "fit-tyre", log, "--vehicle", vehicle, "--out", fitted)
    assert code == 0, err
    assert load_vehicle_file(fitted).vehicle.mass == load_vehicle_file(vehicle).vehicle.mass
    assert fitted.read_text().splitlines()[0].startswith("# vestim fit-tyre ") and "x\\nmass = 1.0\\n/drive.csv" in fitted.read_text().splitlines()[0]
