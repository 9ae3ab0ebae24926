"""`vestim bench` reports (the measurements themselves are benchmarks, never asserted here)."""

from vestim.bench import machine, report


def test_machine_names_the_cpu():
    info = machine()
    assert info["cores"] >= 1 and info["cpu"]


def test_report_is_a_table_of_every_measurement():
    results = {
        "machine": {"cpu": "cpu", "cores": 2, "python": "3.11", "machine": "x86_64"},
        "repetitions": 5, "quick": True,
        "plant_smo_ns_per_step": 100.0, "plant_smo_uncompiled_ns_per_step": 5000.0, "compiled_speedup": 50.0,
        "estimator_ns_per_sample": {"smo": 1.0, "ekf": 2.0, "ukf": 3.0},
        "run_paper_warm_s": 1.0, "run_paper_cold_s": 2.0,
    }  # fmt: skip
    text = report(results)
    for fragment in ("100 ns/step", "50x slower", "smo on a 1 kHz log", "ukf", "warm", "cold", "2 cores"):
        assert fragment in text
