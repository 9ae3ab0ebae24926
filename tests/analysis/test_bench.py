"""`vestim bench`: its report, and one quick run through the command line (the timings themselves are never asserted)."""

import json
import shutil
import subprocess
import sys

from vestim.analysis.bench import machine, report
from vestim.analysis.bench_profile import FMA_LATENCY_CYCLES
from vestim.deploy import exportable
from vestim.estimators import get, names, smo
from vestim.estimators.friction import ESTIMATED_SUFFIX


def test_machine_names_the_cpu():
    info = machine()
    assert info["cores"] >= 1 and info["cpu"]


def _results():
    return {
        "machine": {"cpu": "cpu", "cores": 2, "python": "3.11", "machine": "x86_64"},
        "repetitions": 5, "quick": True,
        "plant_smo_ns_per_step": 400.0,
        "plant_smo_uncompiled_ns_per_step": 20000.0, "compiled_speedup": 50.0,
        "plant_smo_uncompiled_exact_fma_ns_per_step": 400000.0, "compiled_speedup_exact_fma": 1000.0,
        "estimator_ns_per_sample": {smo.NAME: 150.0, "ekf": 2.0, "ukf": 3.0},
        "run_paper_warm_s": 1.0, "run_paper_cold_s": 2.0,
        "profile": {"plant_evaluation_ns": 80.0, "eight_curves_ns": 50.0, "observer_step_ns": 100.0, "unguarded_observer_step_ns": 60.0,
                    "plant_only_step_ns": 330.0, "plant_smo_step_ns": 400.0, "clock_ghz": 3.0},
    }  # fmt: skip


def test_report_is_a_table_of_every_measurement():
    text = report(_results())
    for fragment in ("400 ns/step", "50x slower", "1000x slower", f"{smo.NAME} on a 1 kHz log", "ukf", "warm", "cold", "2 cores"):
        assert fragment in text


def test_report_explains_a_step_by_its_profile():
    text = report(_results())
    assert "330 ns = 4 x 80 ns evaluations +10 ns" in text  # plant-only step = four chained evaluations + the rest
    assert "400 ns = plant only +70 ns: the observer step (100 ns) runs in a second thread" in text
    assert "observer step 100 ns +50 ns" in text  # the SMO batch API per sample
    assert "100 ns (~300 cycles at the estimated clock) = 60 ns without the guard" in text
    assert "3.00 GHz" in text
    assert "| 4 x 50 = 200 ns |" in text  # the RK4 step's floor: four chained stages of curves
    assert "target" not in text
    results = _results()
    del results["profile"]
    assert "profile" not in report(results)  # results written before the profile existed


def test_report_names_the_latency_the_clock_estimate_assumes():
    clock_row = next(line for line in report(_results()).splitlines() if "GHz" in line)
    assert f"assumes a {FMA_LATENCY_CYCLES}-cycle fused multiply-add, as on Intel Skylake and later" in clock_row
    assert "estimated clock" in clock_row


def test_report_has_a_row_per_generated_c_step_and_flags():
    results = _results()
    results["c_step_ns_per_sample"] = {smo.NAME: {"-O2": 480.0, "-O2 -march=native -fno-math-errno": 118.0}}
    text = report(results)
    assert f"| {smo.NAME}, generated C step (`vestim export c`), cc -O2 | 480 ns/sample |" in text
    assert "cc -O2 -march=native -fno-math-errno | 118 ns/sample |" in text


def test_report_shows_the_spread_of_the_repetitions_when_kept():
    results = _results()
    assert "repetitions" not in report(results).split("\n", 1)[1]  # older results have no ranges: medians only
    results["ranges"] = {"plant_smo_ns_per_step": [380.0, 455.0], f"{smo.NAME}_ns_per_sample": [140.0, 171.0], "run_paper_warm_s": [0.94, 1.21]}
    text = report(results)
    assert "400 ns/step (repetitions 380-455)" in text
    assert "150 ns/sample (repetitions 140-171)" in text
    assert "1.0 s (repetitions 0.9-1.2)" in text
    assert "ekf on a 1 kHz log, batch API | 2 ns/sample |" in text  # no range kept for it: none shown


def test_quick_bench_through_the_command_line(tmp_path):
    """``vestim bench --quick --json``: every measurement in the table and the JSON (about a minute)."""
    path = tmp_path / "bench.json"
    result = subprocess.run([sys.executable, "-m", "vestim", "bench", "--quick", "--json", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    results = json.loads(path.read_text())
    estimator_names = tuple(name + suffix for name in names("estimator") for suffix in ("", ESTIMATED_SUFFIX) if suffix == "" or get(name).adapts_friction)
    assert set(results) == {
        "machine", "repetitions", "quick", "plant_smo_ns_per_step", "plant_smo_uncompiled_ns_per_step",
        "plant_smo_uncompiled_exact_fma_ns_per_step", "compiled_speedup", "compiled_speedup_exact_fma",
        "estimator_ns_per_sample", "offsets_ns_per_sample", "safety_net_ns_per_sample", "c_step_ns_per_sample", "profile", "run_paper_warm_s",
        "run_paper_cold_s", "ranges",
    }  # fmt: skip
    assert results["quick"] is True
    assert tuple(results["estimator_ns_per_sample"]) == estimator_names
    assert set(results["profile"]) == {
        "plant_evaluation_ns", "eight_curves_ns", "observer_step_ns", "unguarded_observer_step_ns",
        "plant_only_step_ns", "plant_smo_step_ns", "clock_ghz",
    }  # fmt: skip
    exported = exportable() if shutil.which("cc") else ()
    assert set(results["c_step_ns_per_sample"]) == set(exported)
    c_ranges = {f"{name}_c_{label}" for name in exported for label in results["c_step_ns_per_sample"][name]}
    assert set(results["ranges"]) == {
        "plant_smo_ns_per_step", "run_paper_warm_s", "run_paper_cold_s", "offsets_ns_per_sample", "safety_net_ns_per_sample",
        *(f"{name}_ns_per_sample" for name in estimator_names), *c_ranges,
    }  # fmt: skip
    assert results["offsets_ns_per_sample"] > 0.0 and "sensor-offset compensator" in result.stdout
    assert results["safety_net_ns_per_sample"] > 0.0 and "the safety net" in result.stdout
    table = [line for line in result.stdout.splitlines() if line.startswith("| ")]
    # header, plant + SMO (3), estimators, the offset compensator, the safety net, the generated C at two sets of flags, run walls (2), profile (8)
    assert len(table) == 1 + 3 + len(estimator_names) + 1 + 1 + 2 * len(exported) + 2 + 8
    assert result.stdout.strip().endswith(f"results in {path}")
