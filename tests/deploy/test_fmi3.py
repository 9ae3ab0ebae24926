"""The FMI 3.0 FMU export (vestim.deploy.fmi3): built, validated and run with FMPy.

The real SMO, EKF and UKF of the default vehicle as FMI 3.0 FMUs: valid, every fmi3 function
of the standard header exported, and on the paper log equal to the FMI 2.0 FMU to the bit
(same C, same flags; the FMI 2.0 FMU is checked against vestim itself in test_fmu.py).
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy", reason="the FMU export needs FMPy (pip install 'vestim[fmu]')")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_instances import instantiated  # noqa: E402

from vestim.deploy import exportable  # noqa: E402
from vestim.deploy import fmu as fmu_module  # noqa: E402
from vestim.deploy.fmi3 import build_fmu3  # noqa: E402
from vestim.deploy.fmu import build_fmu  # noqa: E402
from vestim.errors import InputError  # noqa: E402
from vestim.layout import STD_COLUMNS  # noqa: E402

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the FMU export builds x86_64-linux FMUs")

OUTPUTS = ("vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", *STD_COLUMNS, "status")
NAMES = exportable()


@pytest.fixture(scope="module")
def paper_table():
    """The paper scenario's 1 kHz sensors as simulate_fmu's input table."""
    from vestim.layout import MEASUREMENT_FIELDS
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    columns = run_scenario(SCENARIOS["paper"], dt=1e-3, observer=False).columns
    table = np.zeros(len(columns["t"]), dtype=[("time", np.float64)] + [(field, np.float64) for field in MEASUREMENT_FIELDS])
    table["time"] = np.asarray(columns["t"], dtype=float)
    for field in MEASUREMENT_FIELDS:
        table[field] = np.asarray(columns[field], dtype=float)
    return table


@pytest.fixture(scope="module")
def sources():
    """Each exportable estimator's generated C for the default vehicle."""
    from vestim.deploy.c_export import generate_c
    from vestim.physics.params import default_vehicle_file

    vehicle_file = default_vehicle_file()
    return {name: generate_c(vehicle_file, name) for name in NAMES}


@pytest.fixture(scope="module")
def built(sources, tmp_path_factory):
    """Each estimator's FMI 3.0 and FMI 2.0 FMU: name -> (fmi3 path, fmi2 path)."""
    folder = tmp_path_factory.mktemp("fmi3")
    return {name: (build_fmu3(source, folder / f"{name}3.fmu", 1e-3), build_fmu(source, folder / f"{name}2.fmu", 1e-3)) for name, source in sources.items()}


def simulate(path, table, **options):
    return simulate_fmu(str(path), input=table, output=list(OUTPUTS), stop_time=table["time"][-1], output_interval=1e-3, **options)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_validates_and_describes_the_c(built, sources, name):
    path = built[name][0]
    assert validate_fmu(str(path)) == []
    description = read_model_description(str(path))
    assert description.fmiVersion == "3.0" and description.coSimulation.modelIdentifier == f"vestim_{name}"
    assert description.coSimulation.canHandleVariableCommunicationStepSize and description.defaultExperiment.stepSize == "0.001"
    variables = {v.name: v for v in description.modelVariables}
    assert [variables[o].type for o in OUTPUTS] == ["Float64"] * 8 + ["Int32"]
    assert [u.variable.name for u in description.outputs] == list(OUTPUTS)
    for parameter in sources[name].parameters:
        variable = variables[parameter.name]
        assert (variable.causality, variable.variability, float(variable.start)) == ("parameter", "tunable", parameter.value)
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    assert f"binaries/x86_64-linux/vestim_{name}.so" in names and "sources/fmi3_wrapper.c" in names
    assert "sources/buildDescription.xml" in names and "documentation/README.md" in names


def test_every_fmi3_function_of_the_header_is_exported(built, tmp_path):
    header = (Path(fmpy.__file__).parent / "c-code" / "fmi3Functions.h").read_text()
    declared = re.findall(r"^FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", header, flags=re.M)
    assert len(declared) >= 75 and set(declared) == set(re.findall(r"^#define (fmi3\w+)\s+fmi3FullName\(", header, flags=re.M))
    name = NAMES[0]
    with zipfile.ZipFile(built[name][0]) as archive:
        library = tmp_path / "library.so"
        library.write_bytes(archive.read(f"binaries/x86_64-linux/vestim_{name}.so"))
    loaded = ctypes.CDLL(str(library))
    assert [function for function in declared if not hasattr(loaded, function)] == []


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_equals_fmi2_on_the_paper_log_to_the_bit(built, paper_table, name):
    fmi3_path, fmi2_path = built[name]
    three, two = simulate(fmi3_path, paper_table), simulate(fmi2_path, paper_table)
    assert np.array_equal(three["time"], paper_table["time"]) and np.array_equal(three["time"], two["time"])
    for output in OUTPUTS:
        assert np.array_equal(three[output], two[output]), output
    assert three["vx_hat"][0] == 0.0 and np.all(np.isfinite(three["vx_hat"])) and not three["status"].any()


@pytest.mark.parametrize("name", NAMES)
def test_a_tuned_parameter_changes_the_estimate(built, sources, paper_table, name):
    mass = next(p.value for p in sources[name].parameters if p.name == "vehicle.mass")
    table = paper_table[:4001]
    plain, tuned = simulate(built[name][0], table), simulate(built[name][0], table, start_values={"vehicle.mass": 1.3 * mass})
    assert np.array_equal(plain["vy_hat"], simulate(built[name][1], table)["vy_hat"])
    assert not np.array_equal(plain["vy_hat"], tuned["vy_hat"])
    tuned_fmi2 = simulate(built[name][1], table, start_values={"vehicle.mass": 1.3 * mass})
    assert all(np.array_equal(tuned[output], tuned_fmi2[output]) for output in OUTPUTS)


def test_steps_tuning_rejection_and_unsupported_functions(built, paper_table, tmp_path):
    from vestim.layout import MEASUREMENT_FIELDS

    with instantiated(built[NAMES[0]][0], tmp_path / "unzipped") as (instance, vr):
        inputs = [vr[field] for field in MEASUREMENT_FIELDS]
        for k in range(3):
            instance.setFloat64(inputs, [float(paper_table[field][k]) for field in MEASUREMENT_FIELDS])
            _, _, early, last = instance.doStep(k * 1e-3, 1e-3)
            assert not early and last == pytest.approx((k + 1) * 1e-3, abs=1e-15)
        assert instance.getInt32([vr["status"]]) == [0] and instance.getFloat64([vr["time"]]) == [pytest.approx(3e-3)]
        held = instance.getFloat64([vr["vx_hat"], vr["vy_hat"]])
        instance.doStep(2e-3, 1e-3)  # t did not advance: rejected, a warning
        assert instance.getInt32([vr["status"]]) == [-1] and instance.getFloat64([vr["vx_hat"], vr["vy_hat"]]) == held
        mass = instance.getFloat64([vr["vehicle.mass"]])[0]
        instance.setFloat64([vr["vehicle.mass"]], [2 * mass])
        assert instance.getFloat64([vr["vehicle.mass"]]) == [2 * mass]
        with pytest.raises(Exception, match="fmi3SetFloat64"):
            instance.setFloat64([vr["vehicle.mass"]], [float("nan")])  # a parameter must be finite
        with pytest.raises(Exception, match="fmi3SetFloat64"):
            instance.setFloat64([vr["vx_hat"]], [1.0])  # an output cannot be set
        with pytest.raises(Exception, match="fmi3GetFMUState"):
            instance.getFMUState()
        with pytest.raises(Exception, match="fmi3GetDirectionalDerivative"):
            instance.getDirectionalDerivative([vr["vx_hat"]], [vr["ax"]], [1.0])


# --- the bad inputs: one-line errors, and never a file (neither a partial FMU nor a temporary one) ---


@pytest.fixture
def empty(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


def _refused(source, folder, match, period=1e-3):
    with pytest.raises(InputError, match=match) as error:
        build_fmu3(source, folder / "x.fmu", period)
    assert "\n" not in str(error.value)
    assert list(folder.iterdir()) == []


def test_no_compiler_leaves_no_file(sources, empty, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    monkeypatch.delenv("CC", raising=False)
    _refused(sources[NAMES[0]], empty, r"needs a C compiler: no 'cc' on PATH")


def broken(source):
    """``source`` with a syntax error in its C."""
    c_file = f"vestim_{source.name}.c"
    return dataclasses.replace(source, files={**source.files, c_file: source.files[c_file] + "\nint broken(void) { return 0 }\n"})


def test_a_compiler_error_leaves_no_file(sources, empty):
    _refused(broken(sources[NAMES[0]]), empty, rf"cc could not compile the FMU's C code: .*vestim_{NAMES[0]}\.c.*error")


def test_without_fmpy_the_error_says_what_to_install(sources, empty, monkeypatch):
    monkeypatch.setitem(sys.modules, "fmpy", None)  # import fmpy raises ImportError
    _refused(sources[NAMES[0]], empty, re.escape("vestim export fmu needs FMPy for the FMI headers: pip install 'vestim[fmu]'"))


def test_another_platform_is_refused(sources, empty, monkeypatch):
    monkeypatch.setattr(fmu_module.platform, "machine", lambda: "aarch64")
    _refused(sources[NAMES[0]], empty, "builds x86_64-linux FMUs only")


@pytest.mark.parametrize("period", [0.0, -1e-3, float("nan"), float("inf"), "1e-3"])
def test_a_bad_sample_period_is_refused(sources, empty, period):
    _refused(sources[NAMES[0]], empty, "sample period", period)


def test_a_failed_build_keeps_the_previous_fmu(sources, tmp_path):
    out = tmp_path / "kept.fmu"
    out.write_text("previous")
    with pytest.raises(InputError):
        build_fmu3(broken(sources[NAMES[0]]), out, 1e-3)
    assert out.read_text() == "previous" and [path.name for path in tmp_path.iterdir()] == ["kept.fmu"]
