"""The FMU export (vestim.deploy.fmu): built, validated and run with FMPy.

A toy estimator written here in C, following the header contract of
vestim.deploy.c_export, checks the wrapper itself: value references, start values, the
one-step output delay, dt, tunable parameters, rejected steps and the build's errors.
"""

from __future__ import annotations

import ctypes
import re
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from vestim.layout import STD_COLUMNS

fmpy = pytest.importorskip("fmpy", reason="the FMU export needs FMPy (pip install 'vestim[fmu]')")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_instances import instantiated  # noqa: E402

from vestim.deploy import fmu as fmu_module  # noqa: E402
from vestim.deploy.fmu import build_fmu  # noqa: E402
from vestim.errors import InputError  # noqa: E402

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the FMU export builds linux64 FMUs")

INPUTS = ("ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer", "mu_fl", "mu_fr", "mu_rl", "mu_rr")

TOY_HEADER = """\
#ifndef VESTIM_TOY_H
#define VESTIM_TOY_H
typedef struct { double ax, ay, yaw_rate, omega_fl, omega_fr, omega_rl, omega_rr, steer, mu_fl, mu_fr, mu_rl, mu_rr; } vestim_measurement;
typedef struct { double vx, vy, yaw_rate, beta, vx_std, vy_std, yaw_rate_std, beta_std; } vestim_estimate;
#define VESTIM_STATUS_REJECTED (-1)
typedef struct { double vehicle[2]; double gain[3]; } vestim_toy_parameters;
extern const vestim_toy_parameters vestim_toy_default_parameters;
typedef struct { vestim_toy_parameters parameters; double elapsed; double held; int started; } vestim_toy_state;
void vestim_toy_init(vestim_toy_state *state, const vestim_toy_parameters *parameters, const double *initial);
int vestim_toy_step(vestim_toy_state *state, const vestim_measurement *measurement, double dt, vestim_estimate *estimate);
#endif
"""

# vx = radius * omega_fl (held when omega_fl is NaN: status 1), vy = the sum of the dt given
# since the first step, yaw_rate = gain[2] * yaw_rate + mu_fl, beta = steer.
TOY_CODE = """\
#include <math.h>
#include "vestim_toy.h"
const vestim_toy_parameters vestim_toy_default_parameters = {{0.3, 2.0}, {0.0, 0.0, 1.0}};
void vestim_toy_init(vestim_toy_state *state, const vestim_toy_parameters *parameters, const double *initial)
{
    state->parameters = *parameters;
    state->elapsed = 0.0;
    state->held = initial != 0 ? initial[0] : 0.0;
    state->started = 0;
}
int vestim_toy_step(vestim_toy_state *state, const vestim_measurement *m, double dt, vestim_estimate *estimate)
{
    int status = 0;
    if (state->started && !(dt > 0.0 && isfinite(dt))) {
        return VESTIM_STATUS_REJECTED;
    }
    state->elapsed += state->started ? dt : 0.0;
    state->started = 1;
    if (isfinite(m->omega_fl)) {
        state->held = state->parameters.vehicle[0] * m->omega_fl;
    } else {
        status = 1;
    }
    estimate->vx = state->held;
    estimate->vy = state->elapsed;
    estimate->yaw_rate = state->parameters.gain[2] * m->yaw_rate + m->mu_fl;
    estimate->beta = m->steer;
    return status;
}
"""


@dataclass(frozen=True)
class Parameter:
    name: str
    member: str
    index: int
    value: float
    description: str


@dataclass(frozen=True)
class ToySource:
    """What vestim.deploy.c_export.CSource gives, for the toy estimator."""

    name: str
    files: dict
    parameters: tuple
    inputs: tuple
    nominal_mu: float = 1.0
    behaviour: str = "toy behaviour"


def toy_source(code=TOY_CODE, parameters=None):
    parameters = parameters or (
        Parameter("vehicle.wheel_radius", "vehicle", 0, 0.3, "wheel radius [m]"),
        Parameter("vehicle.spare", "vehicle", 1, 2.0, "unused"),
        Parameter("gain[2]", "gain", 2, 1.0, "yaw rate gain"),
    )
    files = {"vestim_toy.h": TOY_HEADER, "vestim_toy.c": code, "README.md": "# vestim_toy\n\nA toy.\n"}
    return ToySource("toy", files, parameters, INPUTS)


@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory):
    return build_fmu(toy_source(), tmp_path_factory.mktemp("fmu") / "toy.fmu", sample_period=1e-3)


def signals(t, **columns):
    """A structured input array for simulate_fmu."""
    table = np.zeros(len(t), dtype=[("time", np.float64)] + [(name, np.float64) for name in columns])
    table["time"] = t
    for name, values in columns.items():
        table[name] = values
    return table


def test_toy_fmu_validates_and_has_the_fmi_layout(toy_fmu):
    assert validate_fmu(str(toy_fmu)) == []
    with zipfile.ZipFile(toy_fmu) as archive:
        names = set(archive.namelist())
        readme = archive.read("documentation/README.md").decode()
    assert names == {
        "modelDescription.xml",
        "binaries/linux64/vestim_toy.so",
        "documentation/README.md",
        "sources/vestim_toy.h",
        "sources/vestim_toy.c",
        "sources/fmi2_wrapper.c",
        "sources/fmu_core.h",
        "sources/vestim_fmu_table.h",
    }
    assert readme.startswith("# vestim_toy") and "t + h" in readme
    description = read_model_description(str(toy_fmu))
    assert description.fmiVersion == "2.0" and description.coSimulation.modelIdentifier == "vestim_toy"
    assert description.generationTool.startswith("vestim ") and "t + h" in description.description
    assert description.defaultExperiment.stepSize == "0.001"
    variables = {v.name: v for v in description.modelVariables}
    assert [variables[name].valueReference for name in INPUTS] == list(range(12))
    assert [variables[name].valueReference for name in ("vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", *STD_COLUMNS)] == list(range(12, 20))
    assert [variables[name].valueReference for name in ("vehicle.wheel_radius", "vehicle.spare", "gain[2]", "status")] == [20, 21, 22, 23]
    assert variables["gain[2]"].causality == "parameter" and variables["gain[2]"].variability == "tunable"
    assert variables["status"].type == "Integer" and variables["status"].causality == "output"
    assert float(variables["mu_rr"].start) == 1.0 and float(variables["omega_fl"].start) == 0.0
    assert sorted(o.variable.name for o in description.outputs) == sorted(["beta_hat", "status", "vx_hat", "vy_hat", "yaw_rate_hat", *STD_COLUMNS])


def test_every_fmi2_function_is_exported(toy_fmu, tmp_path):
    header = (Path(fmpy.__file__).parent / "c-code" / "fmi2Functions.h").read_text()
    functions = re.findall(r"#define (fmi2\w+)\s+fmi2FullName", header)
    assert len(functions) > 40
    with zipfile.ZipFile(toy_fmu) as archive:
        library = Path(archive.extract("binaries/linux64/vestim_toy.so", tmp_path))
    loaded = ctypes.CDLL(str(library))
    assert [name for name in functions if not hasattr(loaded, name)] == []
    assert not hasattr(loaded, "vestim_toy_step")  # only the FMI functions are visible


def test_outputs_lag_the_inputs_by_one_step(toy_fmu):
    t = np.arange(11) * 1e-3
    table = signals(t, omega_fl=50.0 + 1000.0 * t, yaw_rate=0.1 + t, steer=0.01 * np.arange(11))
    result = simulate_fmu(str(toy_fmu), input=table, output=["vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", "status"], stop_time=0.01, output_interval=1e-3)
    assert np.allclose(result["time"], t, rtol=0, atol=1e-12)
    assert result["vx_hat"][0] == 0.0 and result["status"][0] == 0  # before the first step
    np.testing.assert_allclose(result["vx_hat"][1:], 0.3 * table["omega_fl"][:-1], rtol=1e-12)
    np.testing.assert_allclose(result["vy_hat"][1:], t[:-1], rtol=1e-9, atol=1e-15)  # dt since the previous step
    np.testing.assert_allclose(result["yaw_rate_hat"][1:], table["yaw_rate"][:-1] + 1.0, rtol=1e-12)  # mu_fl starts at 1
    np.testing.assert_allclose(result["beta_hat"][1:], table["steer"][:-1], rtol=1e-12)
    assert list(result["status"]) == [0] * 11


def test_start_values_of_tunable_parameters_change_the_estimate(toy_fmu):
    t = np.arange(5) * 1e-3
    result = simulate_fmu(
        str(toy_fmu),
        input=signals(t, omega_fl=np.full(5, 40.0)),
        output=["vx_hat"],
        stop_time=0.004,
        output_interval=1e-3,
        start_values={"vehicle.wheel_radius": 0.5},
    )
    np.testing.assert_allclose(result["vx_hat"][1:], 20.0, rtol=1e-15)


@pytest.fixture
def slave(toy_fmu, tmp_path):
    with instantiated(toy_fmu, tmp_path / "unzipped") as opened:
        yield opened


def test_parameters_tuned_between_steps_act_at_the_next_step(slave):
    instance, vr = slave
    instance.setReal([vr["omega_fl"]], [40.0])
    instance.doStep(0.0, 1e-3)
    assert instance.getReal([vr["vx_hat"]]) == [pytest.approx(12.0, rel=1e-15)]
    instance.setReal([vr["vehicle.wheel_radius"], vr["gain[2]"], vr["yaw_rate"]], [0.25, 3.0, 0.5])
    assert instance.getReal([vr["vehicle.wheel_radius"], vr["gain[2]"]]) == [0.25, 3.0]
    instance.doStep(1e-3, 1e-3)
    assert instance.getReal([vr["vx_hat"], vr["yaw_rate_hat"]]) == [pytest.approx(10.0, rel=1e-15), pytest.approx(2.5, rel=1e-15)]
    with pytest.raises(Exception, match="fmi2SetReal"):
        instance.setReal([vr["vehicle.wheel_radius"]], [float("nan")])  # a parameter must be finite
    with pytest.raises(Exception, match="fmi2SetReal"):
        instance.setReal([vr["vx_hat"]], [1.0])  # an output cannot be set


def test_a_rejected_step_holds_the_outputs_and_reports_minus_one(slave):
    instance, vr = slave
    instance.setReal([vr["omega_fl"]], [10.0])
    instance.doStep(0.0, 1e-3)
    instance.doStep(1e-3, 1e-3)
    instance.setReal([vr["omega_fl"]], [20.0])
    status = instance.fmi2DoStep(instance.component, 1e-3, 1e-3, 1)  # t did not advance
    assert status == 1  # fmi2Warning
    assert instance.getInteger([vr["status"]]) == [-1]
    assert instance.getReal([vr["vx_hat"], vr["vy_hat"]]) == [pytest.approx(3.0), pytest.approx(1e-3)]
    instance.doStep(3e-3, 1e-3)  # dt runs from the last accepted step
    assert instance.getInteger([vr["status"]]) == [0]
    assert instance.getReal([vr["vx_hat"], vr["vy_hat"]]) == [pytest.approx(6.0), pytest.approx(3e-3)]


def test_a_nan_input_is_the_estimators_business(slave):
    instance, vr = slave
    instance.setReal([vr["omega_fl"]], [10.0])
    instance.doStep(0.0, 1e-3)
    instance.setReal([vr["omega_fl"]], [float("nan")])
    instance.doStep(1e-3, 1e-3)
    assert instance.getInteger([vr["status"]]) == [1] and instance.getReal([vr["vx_hat"]]) == [pytest.approx(3.0)]


def test_fmu_state_and_directional_derivatives_are_errors(slave):
    instance, vr = slave
    with pytest.raises(Exception, match="fmi2GetFMUstate"):
        instance.getFMUstate()
    with pytest.raises(Exception, match="fmi2GetDirectionalDerivative"):
        instance.getDirectionalDerivative([vr["vx_hat"]], [vr["ax"]], [1.0])


def test_the_build_is_reproducible(toy_fmu, tmp_path):
    again = build_fmu(toy_source(), tmp_path / "again.fmu", sample_period=1e-3)
    assert read_model_description(str(again)).guid == read_model_description(str(toy_fmu)).guid
    other = build_fmu(toy_source(), tmp_path / "other.fmu", sample_period=2e-3)
    assert read_model_description(str(other)).guid != read_model_description(str(toy_fmu)).guid
    with zipfile.ZipFile(toy_fmu) as archive:
        table = archive.read("sources/vestim_fmu_table.h").decode()
    assert f'"{read_model_description(str(toy_fmu)).guid}"' in table


def _assert_failed_cleanly(folder, out, before):
    assert out.read_text() == before  # the previous file is untouched: never a partial FMU
    assert sorted(path.name for path in folder.iterdir()) == [out.name]  # no temporary file left


@pytest.fixture
def previous(tmp_path):
    out = tmp_path / "toy.fmu"
    out.write_text("previous")
    return out


def test_no_compiler_is_one_line_and_leaves_no_fmu(previous, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(InputError, match=r"needs a C compiler: no 'cc' on PATH") as error:
        build_fmu(toy_source(), previous, 1e-3)
    assert "\n" not in str(error.value)
    _assert_failed_cleanly(tmp_path, previous, "previous")


def test_a_compiler_error_is_one_line_and_leaves_no_fmu(previous, tmp_path):
    with pytest.raises(InputError, match=r"cc could not compile the FMU's C code: .*vestim_toy\.c.*error") as error:
        build_fmu(toy_source(code=TOY_CODE.replace("status = 1;", "status = 1")), previous, 1e-3)
    assert "\n" not in str(error.value)
    _assert_failed_cleanly(tmp_path, previous, "previous")


def test_a_parameter_outside_its_member_does_not_compile(previous, tmp_path):
    outside = (Parameter("gain[3]", "gain", 3, 1.0, "past the end"),)
    with pytest.raises(InputError, match="could not compile"):
        build_fmu(toy_source(parameters=outside), previous, 1e-3)
    _assert_failed_cleanly(tmp_path, previous, "previous")


def test_without_fmpy_the_error_says_what_to_install(previous, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "fmpy", None)  # import fmpy raises ImportError
    with pytest.raises(InputError) as error:
        build_fmu(toy_source(), previous, 1e-3)
    assert str(error.value) == "vestim export fmu needs FMPy for the FMI headers: pip install 'vestim[fmu]'"
    _assert_failed_cleanly(tmp_path, previous, "previous")


def test_another_platform_is_refused(previous, monkeypatch, tmp_path):
    monkeypatch.setattr(fmu_module.platform, "machine", lambda: "aarch64")
    with pytest.raises(InputError, match="builds linux64 FMUs only"):
        build_fmu(toy_source(), previous, 1e-3)
    _assert_failed_cleanly(tmp_path, previous, "previous")


@pytest.mark.parametrize("period", [0.0, -1e-3, float("nan"), float("inf")])
def test_a_bad_sample_period_is_refused(previous, tmp_path, period):
    with pytest.raises(InputError, match="sample period"):
        build_fmu(toy_source(), previous, period)
    _assert_failed_cleanly(tmp_path, previous, "previous")


def test_variable_names_fall_back_to_flat_naming(tmp_path):
    odd = (Parameter("vehicle.2nd", "vehicle", 1, 2.0, "not a structured name"),)
    out = build_fmu(toy_source(parameters=odd), tmp_path / "flat.fmu", 1e-3)
    assert validate_fmu(str(out)) == []
    assert read_model_description(str(out)).variableNamingConvention == "flat"


# --- the real estimators: vestim.deploy.c_export's C in the FMU equals vestim's streaming estimators ---

OUTPUTS = ("vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", "status")


def _exportable():
    """The estimators that export as C and FMU."""
    from vestim.deploy import exportable

    return exportable()


@pytest.fixture(scope="module")
def paper_log():
    """The paper scenario's 1 kHz sensors: times (n,) and measurement rows (n, 12)."""
    from vestim.layout import MEASUREMENT_FIELDS
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    columns = run_scenario(SCENARIOS["paper"], dt=1e-3, observer=False).columns
    return np.asarray(columns["t"], dtype=float), np.column_stack([columns[name] for name in MEASUREMENT_FIELDS]).astype(float)


@pytest.fixture(scope="module")
def real_fmus(tmp_path_factory):
    """Each exportable estimator's FMU for the default vehicle, with its CSource."""
    from vestim.deploy.c_export import generate_c
    from vestim.physics.params import default_vehicle_file

    folder, vehicle_file = tmp_path_factory.mktemp("real"), default_vehicle_file()
    built = {}
    for name in _exportable():
        source = generate_c(vehicle_file, name)
        built[name] = (build_fmu(source, folder / f"{name}.fmu", sample_period=1e-3), source)
    return built


def streaming_estimates(name, times, rows):
    """vestim's own streaming estimator on the rows: vx, vy, yaw rate, sideslip and the status bits."""
    from vestim.estimators import Sample, registry
    from vestim.estimators.guard import FLAG_LABELS
    from vestim.physics.params import default_vehicle_file

    vehicle_file, estimator = default_vehicle_file(), registry.get(name)
    streaming = estimator.streaming(vehicle_file.vehicle, estimator.pick_options(vehicle_file.gains) or estimator.defaults, None)
    estimates = [streaming.step(Sample(float(t), *map(float, row))) for t, row in zip(times, rows)]
    bits = {label: flag for flag, label in FLAG_LABELS}
    status = [sum(bits[label] for label in e.status.split("+")) if e.status != "ok" else 0 for e in estimates]
    return np.array([[e.vx, e.vy, e.yaw_rate, e.sideslip] for e in estimates]), np.array(status)


@pytest.mark.parametrize("name", _exportable())
def test_real_fmu_validates_with_the_c_parameters(real_fmus, name):
    path, source = real_fmus[name]
    assert validate_fmu(str(path)) == []
    variables = {v.name: v for v in read_model_description(str(path)).modelVariables}
    for parameter in source.parameters:
        assert variables[parameter.name].causality == "parameter" and float(variables[parameter.name].start) == parameter.value


@pytest.mark.parametrize("name", _exportable())
def test_real_fmu_on_the_paper_log_equals_vestim_estimate(real_fmus, paper_log, name, tmp_path):
    import subprocess
    import sys

    import pandas as pd

    from vestim.layout import MEASUREMENT_FIELDS
    from vestim.physics.params import default_vehicle_text

    times, rows = paper_log
    table = np.zeros(len(times), dtype=[("time", np.float64)] + [(field, np.float64) for field in MEASUREMENT_FIELDS])
    table["time"] = times
    for column, field in enumerate(MEASUREMENT_FIELDS):
        table[field] = rows[:, column]
    result = simulate_fmu(str(real_fmus[name][0]), input=table, output=list(OUTPUTS), stop_time=times[-1], output_interval=1e-3)
    assert np.array_equal(result["time"], times)
    # the same log through `vestim estimate`, as a user runs it
    log = pd.DataFrame(rows, columns=MEASUREMENT_FIELDS)
    log.insert(0, "t", times)
    log.to_parquet(tmp_path / "paper.parquet")
    (tmp_path / "vehicle.toml").write_text(default_vehicle_text())
    command = [sys.executable, "-m", "vestim", "estimate", str(tmp_path / "paper.parquet"), "--vehicle", str(tmp_path / "vehicle.toml"),
               "--observer", name, "--out", str(tmp_path / "estimate.parquet"), "--safety-net", "off"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    expected = pd.read_parquet(tmp_path / "estimate.parquet")
    fmu = np.column_stack([result[output] for output in OUTPUTS[:4]])
    wanted = expected[list(OUTPUTS[:4])].to_numpy()[:-1]  # the output at t_k+1 is the estimate at t_k
    np.testing.assert_array_equal(fmu[1:, :3], wanted[:, :3])  # vx, vy, r to the bit
    np.testing.assert_allclose(fmu[1:, 3], wanted[:, 3], rtol=1e-15, atol=1e-17)  # beta: libm's atan2 against numpy's arctan2, 1 ulp
    _, status = streaming_estimates(name, times, rows)
    assert list(expected["status"].astype(str)) == ["ok"] * len(times) and not status.any()
    np.testing.assert_array_equal(result["status"][1:], status[:-1])


@pytest.mark.parametrize("name", _exportable())
def test_real_fmu_equals_the_streaming_estimator_on_a_hostile_log(real_fmus, paper_log, name, tmp_path):
    """NaN and inf samples (skipped), a gap of 50 ms and a jump in the wheel speeds, the inputs set exactly with FMPy's low-level API."""
    times, rows = paper_log[0][:3000].copy(), paper_log[1][:3000].copy()
    rows[1000:1010, 3] = np.nan
    rows[1500, 0] = np.inf
    rows[2500:, 3:7] *= 1.5
    keep = np.r_[0:2000, 2050:3000]
    times, rows = times[keep], rows[keep]
    with instantiated(real_fmus[name][0], tmp_path / "unzipped") as (instance, vr):
        inputs, outputs = [vr[field] for field in INPUTS], [vr[output] for output in OUTPUTS[:4]]
        estimates, status = [], []
        for k, t in enumerate(times):
            instance.setReal(inputs, list(rows[k]))
            instance.doStep(t, (times[k + 1] if k + 1 < len(times) else t + 1e-3) - t)
            estimates.append(instance.getReal(outputs))
            status.append(instance.getInteger([vr["status"]])[0])
    expected, expected_status = streaming_estimates(name, times, rows)
    assert {1} <= set(expected_status)  # the hostile samples are skipped
    np.testing.assert_allclose(np.array(estimates), expected, rtol=1e-9, atol=0)
    np.testing.assert_array_equal(status, expected_status)


@pytest.mark.parametrize("name", _exportable())
def test_tuning_a_real_parameter_changes_the_estimate(real_fmus, paper_log, name, tmp_path):
    times, rows = paper_log[0][:4001], paper_log[1][:4001]
    names = [parameter.name for parameter in real_fmus[name][1].parameters]
    assert "vehicle.mass" in names
    runs = []
    for scale in (1.0, 1.3):
        with instantiated(real_fmus[name][0], tmp_path / f"unzipped{scale}") as (instance, vr):
            inputs = [vr[field] for field in INPUTS]
            for k, t in enumerate(times):
                if k == 2000:  # tuned while it runs: from the next step on
                    mass = instance.getReal([vr["vehicle.mass"]])[0]
                    instance.setReal([vr["vehicle.mass"]], [mass * scale])
                instance.setReal(inputs, list(rows[k]))
                instance.doStep(t, 1e-3)
            runs.append(instance.getReal([vr["vy_hat"], vr["vx_hat"]]))
    expected, _ = streaming_estimates(name, times, rows)
    np.testing.assert_allclose(runs[0], expected[-1, [1, 0]], rtol=1e-9, atol=0)
    assert runs[1] != runs[0]
