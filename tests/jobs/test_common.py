"""What every job shares: the vehicle file a scenario runs with."""

import warnings

import pytest

from vestim.errors import VestimWarning
from vestim.jobs.common import vehicle_and_gains
from vestim.physics.params import default_vehicle_text
from vestim.simulation.scenarios import SCENARIOS


def test_a_scenario_says_it_does_not_prefilter(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text(default_vehicle_text() + "\n[prefilter]\ncutoff = 10.0\n")
    with pytest.warns(VestimWarning, match=r"car.toml: the \[prefilter\] table applies to logs"):
        vehicle_file, _ = vehicle_and_gains(SCENARIOS["paper"], path)
    assert vehicle_file.prefilter is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vehicle_and_gains(SCENARIOS["paper"], None)  # the default vehicle: nothing to say


def test_an_output_set_is_written_whole_or_not_at_all(tmp_path):
    from vestim.jobs.common import output_set

    (tmp_path / "manifest.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("kept")  # not written by the job: left as it is
    (tmp_path / "timeseries.csv").write_text("old")
    with pytest.raises(RuntimeError, match="figure"):
        with output_set(tmp_path):
            (tmp_path / "timeseries.csv").write_text("new")
            (tmp_path / "metrics.json").write_text("{}")
            raise RuntimeError("the figure could not be drawn")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["notes.txt"]  # the old manifest would have labelled the new files


def test_non_finite_metrics_are_json_nulls():
    import json

    from vestim.jobs.common import json_safe

    metrics = json_safe({"rmse": {"vx": float("nan"), "vy": 0.5}, "end": [float("inf"), 1.0], "mode": "known"})
    assert metrics == {"rmse": {"vx": None, "vy": 0.5}, "end": [None, 1.0], "mode": "known"}
    json.dumps(metrics, allow_nan=False)
