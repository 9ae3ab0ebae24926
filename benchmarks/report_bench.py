"""The report of a 1 h drive at 1 kHz: its size, the time to write it, the time to open it in headless Chromium.

The log is benchmarks/large_log.py's (the `paper` scenario's sensors repeated to 1 h, 3.6
million rows, Parquet).  Run:

    python benchmarks/report_bench.py [--observer smo|ekf|ukf] [--keep DIR] [--chromium PATH]

It prints the wall time of `vestim estimate --report` and of `vestim report` alone, the
report's size, and the time from navigation to every figure drawn (``data-ready``) in
headless Chromium, median of 3 loads (needs playwright and a Chromium: /usr/bin/chromium, or
--chromium).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from large_log import build  # noqa: E402

from vestim.physics.params import default_vehicle_text  # noqa: E402

#: The flags of a headless Chromium with no network.
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def timed(command: list[str]) -> float:
    started = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(result.stderr)
    return time.perf_counter() - started


def open_times(report: Path, chromium: str, loads: int = 3) -> list[float]:
    from playwright.sync_api import sync_playwright

    times = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=BROWSER_ARGS)
        for _ in range(loads):
            context = browser.new_context(offline=True, viewport={"width": 1400, "height": 1000})
            page = context.new_page()
            started = time.perf_counter()
            page.goto(report.resolve().as_uri())
            page.wait_for_selector("body[data-ready]", timeout=60_000)
            times.append(time.perf_counter() - started)
            if page.get_attribute("body", "data-ready") != "1":
                raise SystemExit(f"{report}: a figure failed to draw")
            context.close()
        browser.close()
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observer", default="smo")
    parser.add_argument("--keep", type=Path, default=None, help="folder for the files (default: a temporary one)")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        vehicle = folder / "car.toml"
        vehicle.write_text(default_vehicle_text())
        log = build(folder, ("parquet",))["parquet"]
        estimate = folder / "hour_estimate.parquet"
        vestim = [sys.executable, "-m", "vestim"]
        plain = timed([*vestim, "estimate", str(log), "--vehicle", str(vehicle), "--out", str(estimate), "--observer", args.observer])
        reported = timed([*vestim, "estimate", str(log), "--vehicle", str(vehicle), "--out", str(estimate), "--observer", args.observer, "--report"])
        alone = timed([*vestim, "report", str(estimate)])
        report = folder / "hour_estimate.report.html"
        print(f"1 h log at 1 kHz, {args.observer}: vestim estimate {plain:.1f} s, with --report {reported:.1f} s, vestim report alone {alone:.1f} s")
        print(f"report: {report.stat().st_size / 1e6:.2f} MB")
        if Path(args.chromium).exists():
            times = open_times(report, args.chromium)
            print(f"opened in headless Chromium (to every figure drawn): median {statistics.median(times):.2f} s of {', '.join(f'{t:.2f}' for t in times)} s")
        else:
            print(f"no Chromium at {args.chromium}: open time not measured")


if __name__ == "__main__":
    main()
