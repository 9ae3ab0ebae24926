"""Shared fixtures: the default vehicle, small custom scenarios, the shared/ folder."""

from __future__ import annotations

import os
import shutil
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


#: Chromium's flags for a machine with no network and no screen.
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--no-first-run", "--disable-quic"]  # fmt: skip


def browser_unavailable(reason):
    """Skip a browser test, or fail it where ``VESTIM_REQUIRE_BROWSER=1`` (CI): there a missing browser is an error."""
    if os.environ.get("VESTIM_REQUIRE_BROWSER") == "1":
        pytest.fail(f"VESTIM_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    """Headless Debian Chromium (``/usr/bin/chromium``, or ``VESTIM_CHROMIUM``) driven by playwright, which downloads no browser."""
    executable = os.environ.get("VESTIM_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not executable:
        browser_unavailable("no Chromium found (apt-get install chromium, or set VESTIM_CHROMIUM)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        browser_unavailable("playwright is not installed (pip install '.[test]')")
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=executable, args=BROWSER_ARGS)
        yield launched
        launched.close()
