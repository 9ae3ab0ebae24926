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
