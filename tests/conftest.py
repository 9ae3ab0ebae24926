"""Shared fixtures: the default vehicle, small custom scenarios, the shared/ folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vestim.layout import IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
from vestim.physics.params import default_vehicle
from vestim.simulation.scenarios import Scenario

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


@pytest.fixture(scope="session")
def vehicle():
    return default_vehicle()


def custom_scenario(name, duration, steer=None, torque=None, mu=None, truth_initial=(20.0, 0.0, 0.0), observer_initial=None):
    """A scenario from profile functions of t: steer(t) [rad], torque(t) -> (n, 4), mu(t) -> (n, 4)."""

    def inputs(t):
        table = np.zeros((t.shape[0], INPUT_SIZE))
        table[:, IN_STEER] = 0.0 if steer is None else steer(t)
        table[:, IN_TORQUE : IN_TORQUE + 4] = 0.0 if torque is None else torque(t)
        table[:, IN_MU : IN_MU + 4] = 1.0 if mu is None else mu(t)
        return table

    return Scenario(
        name=name,
        summary=name,
        duration=duration,
        inputs=inputs,
        truth_initial=truth_initial,
        observer_initial=truth_initial if observer_initial is None else observer_initial,
    )


@pytest.fixture(scope="session")
def paper_log():
    """The paper scenario's drive at 1 kHz as a log in vestim's schema, with the road's friction and the reference vx, vy (a DataFrame: copy it to change it)."""
    import pandas as pd

    from vestim.layout import LOG_REQUIRED
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    keep = [*LOG_REQUIRED, "mu_fl", "mu_fr", "mu_rl", "mu_rr", "vx", "vy"]
    return pd.DataFrame({name: columns[name] for name in keep})


def run_cli(capsys, *args):
    """``vestim ARGS`` in-process (each argument as text): (exit code, stdout, stderr)."""
    from vestim.cli.main import main

    try:
        main([str(arg) for arg in args])
        code = 0
    except SystemExit as exiting:
        code = exiting.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err
