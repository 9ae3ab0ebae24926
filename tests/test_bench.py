"""`vestim bench` reports (the measurements themselves are benchmarks, never asserted here)."""

from vestim.analysis.bench import machine, report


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
        "estimator_ns_per_sample": {"smo": 150.0, "ekf": 2.0, "ukf": 3.0},
        "run_paper_warm_s": 1.0, "run_paper_cold_s": 2.0,
        "profile": {"plant_evaluation_ns": 80.0, "eight_curves_ns": 50.0, "observer_step_ns": 100.0, "unguarded_observer_step_ns": 60.0,
                    "plant_only_step_ns": 330.0, "plant_smo_step_ns": 400.0, "clock_ghz": 3.0},
    }  # fmt: skip


def test_report_is_a_table_of_every_measurement():
    text = report(_results())
    for fragment in ("400 ns/step", "50x slower", "1000x slower", "smo on a 1 kHz log", "ukf", "warm", "cold", "2 cores"):
        assert fragment in text


def test_report_explains_a_step_by_its_profile():
    text = report(_results())
    assert "330 ns = 4 x 80 ns evaluations +10 ns" in text  # plant-only step = four chained evaluations + the rest
    assert "400 ns = plant only +70 ns: the observer step (100 ns) runs in a second thread" in text
    assert "observer step 100 ns +50 ns" in text  # the SMO batch API per sample
    assert "100 ns (300 cycles) = 60 ns without the guard" in text
    assert "3.00 GHz" in text
    assert "4 x 50 = 200 ns (0.8x the 250 ns/step target)" in text  # the RK4 step's floor: four chained stages of curves
    results = _results()
    del results["profile"]
    assert "profile" not in report(results)  # results written before the profile existed


def test_report_shows_the_spread_of_the_repetitions_when_kept():
    results = _results()
    assert "repetitions" not in report(results).split("\n", 1)[1]  # older results have no ranges: medians only
    results["ranges"] = {"plant_smo_ns_per_step": [380.0, 455.0], "smo_ns_per_sample": [140.0, 171.0], "run_paper_warm_s": [0.94, 1.21]}
    text = report(results)
    assert "400 ns/step (repetitions 380-455)" in text
    assert "150 ns/sample (repetitions 140-171)" in text
    assert "1.0 s (repetitions 0.9-1.2)" in text
    assert "ekf on a 1 kHz log, batch API | 2 ns/sample |" in text  # no range kept for it: none shown
