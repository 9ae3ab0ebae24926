"""The reports in a real browser: headless Chromium, from file://, with the network blocked.

Needs Debian's ``chromium`` (``/usr/bin/chromium``, or the path in ``VESTIM_CHROMIUM``) and the
``playwright`` package (a test dependency), which drives the system browser and downloads
none.  Without a browser the tests skip, except where ``VESTIM_REQUIRE_BROWSER=1`` (CI sets
it): there a missing browser fails them.  ``VESTIM_SCREENSHOT=path.png`` also saves the
compare report's screenshot there (the README's picture).
"""

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
COMMONROAD_VEHICLE = ROOT / "examples" / "vehicles" / "commonroad_vehicle2.toml"
VIEWPORT = {"width": 1400, "height": 1000}


def vestim(*args, cwd=None):
    result = subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True, cwd=cwd)
    assert result.returncode == 0, result.stderr
    return result


@pytest.fixture(scope="module")
def compare_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "compare-paper"
    vestim("compare", "paper", "--report", "--out", str(out))
    return out / "report.html"


@pytest.fixture(scope="module")
def estimate_report(tmp_path_factory):
    pytest.importorskip("vehiclemodels", reason="commonroad-vehicle-models is a test dependency (pip install '.[test]')")
    import warnings

    sys.path.insert(0, str(ROOT / "tests"))
    import commonroad_drives

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the model divides by zero in its own clamps
        frame = commonroad_drives.double_lane_change()
    folder = tmp_path_factory.mktemp("commonroad")
    log = folder / "drive.csv"
    frame.to_csv(log, index=False)
    vestim("estimate", str(log), "--vehicle", str(COMMONROAD_VEHICLE), "--report")
    return folder / "drive_estimate.report.html"


class Page:
    """A report opened in a fresh offline context: its console errors and every request it made."""

    def __init__(self, browser, path: Path):
        self.context = browser.new_context(offline=True, viewport=VIEWPORT)
        self.requests, self.errors = [], []
        self.context.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file://") else (self.requests.append(route.request.url), route.abort()))
        self.page = self.context.new_page()
        self.page.on("request", lambda request: self.requests.append(request.url) if not request.url.startswith("file://") else None)
        self.page.on("console", lambda message: self.errors.append(message.text) if message.type == "error" else None)
        self.page.on("pageerror", lambda error: self.errors.append(str(error)))
        self.page.goto(path.resolve().as_uri())
        self.page.wait_for_selector("body[data-ready]", timeout=30_000)

    def traces(self) -> dict:
        return self.page.evaluate("Object.fromEntries(Array.from(document.querySelectorAll('div[data-figure]')).map(d => [d.id, d.data.length]))")

    def time_ranges(self) -> dict:
        return self.page.evaluate(
            "Object.fromEntries(Array.from(document.querySelectorAll('div[data-time=\"1\"]')).map(d => [d.id, d._fullLayout.xaxis.range.map(Number)]))"
        )

    def close(self):
        self.context.close()


@pytest.fixture(scope="module", params=["compare", "estimate"])
def opened(request, browser):
    """One page per report, shared by the tests below in their order (the zoom test comes last)."""
    path = request.getfixturevalue(f"{request.param}_report")
    page = Page(browser, path)
    yield request.param, path, page
    page.close()


def test_the_page_loads_offline_with_no_error(opened):
    _, _, page = opened
    assert page.page.get_attribute("body", "data-ready") == "1"
    assert page.errors == []
    assert page.requests == []  # nothing but the file itself


def _expected_compare_traces() -> dict:
    """From the registry: each panel draws the truth and every compared estimator estimating that quantity."""
    from vestim.analysis.compare import COMPARED_ROLES
    from vestim.estimators import estimators
    from vestim.layout import MEASUREMENT_FIELDS

    # an estimator that can estimate the friction is compared with it known and estimated (smo, smo+mu)
    compared = [e for e in estimators(*COMPARED_ROLES) for _ in range(2 if e.uses_friction and e.adapts_friction else 1)]
    has = {state: sum(state in e.estimates for e in compared) for state in ("vx", "vy", "yaw_rate")}
    has["sideslip"] = sum({"vx", "vy"} <= set(e.estimates) for e in compared)
    # four panels with the truth; the errors of each; every measured signal and what drove the car; the friction each
    # estimator that reads it used, per wheel; one band of every estimator's status
    drive = 8  # torque_* and brake_* of the simulated car
    friction = 4 * sum(e.uses_friction for e in compared)
    bands = 2 * 4 * sum(e.has_uncertainty for e in compared)  # +-2 sigma of the four quantities of every estimator with an uncertainty
    return {"estimates": sum(has.values()) + 4 + bands, "errors": sum(has.values()), "inputs": len(MEASUREMENT_FIELDS) + drive, "further-estimates": friction, "status": 1}


def test_every_plot_has_its_traces(opened):
    job, path, page = opened
    traces = page.traces()
    if job == "compare":
        assert traces == _expected_compare_traces()
    else:
        import pandas as pd

        log = pd.read_csv(path.parent / "drive.csv")
        inputs = [c for c in log.columns if c not in ("t", "vx", "vy", "yaw_rate")]
        # vx, vy, sideslip, yaw rate: the reference, the estimate and its +-2 sigma band; errors of each; the log's inputs; the friction used per wheel; the status band
        assert traces == {"estimates": 16, "errors": 4, "inputs": len(inputs), "further-estimates": 4, "status": 1}


def test_a_screenshot_is_not_blank(opened):
    job, _, page = opened
    page.page.locator("#estimates").scroll_into_view_if_needed()
    png = page.page.screenshot()
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    assert pixels.std() > 10.0
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50  # lines, text, colours: not one flat fill
    target = os.environ.get("VESTIM_SCREENSHOT")
    if job == "compare" and target:
        page.page.evaluate("window.scrollTo(0, 0)")
        Path(target).write_bytes(page.page.screenshot(full_page=True, clip={"x": 0, "y": 0, "width": VIEWPORT["width"], "height": 1500}))


def test_zooming_one_time_axis_moves_the_others(opened):
    _, _, page = opened
    before = page.time_ranges()
    assert len(before) >= 3
    box = page.page.locator("#estimates .nsewdrag[data-subplot='xy']").bounding_box()
    y = box["y"] + box["height"] / 2
    page.page.mouse.move(box["x"] + 0.30 * box["width"], y)
    page.page.mouse.down()
    page.page.mouse.move(box["x"] + 0.45 * box["width"], y + 2, steps=5)
    page.page.mouse.move(box["x"] + 0.60 * box["width"], y + 2, steps=5)
    page.page.mouse.up()
    page.page.wait_for_function(
        "() => { const r = Array.from(document.querySelectorAll('div[data-time=\"1\"]')).map(d => d._fullLayout.xaxis.range.map(Number));"
        " return r.every(x => Math.abs(x[0] - r[0][0]) < 1e-9 && Math.abs(x[1] - r[0][1]) < 1e-9); }",
        timeout=10_000,
    )
    after = page.time_ranges()
    zoomed = after["estimates"]
    full = before["estimates"]
    assert zoomed[1] - zoomed[0] < 0.5 * (full[1] - full[0])  # it zoomed ...
    for key, value in after.items():  # ... and every time axis followed
        assert value == pytest.approx(zoomed, rel=1e-9, abs=1e-9), key
        assert value != pytest.approx(before[key])
    assert page.errors == []
