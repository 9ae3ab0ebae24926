"""A sweep under careless and hostile use: parts lost or damaged, --resume with other settings, sizes and steps refused up front, nothing listening on the dashboard's port."""

import math
import os

import pytest

import vestim.analysis.sweep as sweep
from vestim.analysis.sweep import MAX_RUNS, run_sweep
from vestim.analysis.sweep_folder import PART_NAME
from vestim.errors import InputError, VestimWarning

STEP = 1e-3  # coarse plant step: these tests are about the machinery, not the numbers
#: The dashboard's port, which dask's scheduler serves HTTP on by default even with the dashboard off.
DASHBOARD_PORT = 8787


def _numbers(frame):
    return frame.drop(columns=["seconds"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    """A 6-run sweep written one run per part (as a long sweep writes many parts)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sweep, "PART_ROWS", 1)
        out = tmp_path_factory.mktemp("complete")
        return out, run_sweep("paper", 6, out, seed=5, workers=1, dt=STEP)


def _copy(source, target):
    target.mkdir(parents=True)
    for path in source.rglob("*"):
        if path.is_file():
            (target / path.relative_to(source)).parent.mkdir(parents=True, exist_ok=True)
            (target / path.relative_to(source)).write_bytes(path.read_bytes())
    return target


def test_parts_are_named_by_run_index_and_a_lost_part_is_recomputed_alone(complete, tmp_path, monkeypatch):
    source, result = complete
    names = sorted(path.name for path in (source / "parts").iterdir())
    assert names == [PART_NAME.format(index) for index in range(6)]
    out = _copy(source, tmp_path / "resumed")
    (out / "parts" / PART_NAME.format(2)).unlink()
    monkeypatch.setattr(sweep, "PART_ROWS", 1)
    resumed = run_sweep("paper", 6, out, seed=5, workers=1, dt=STEP, resume=True)
    assert resumed.computed == 1 and resumed.summary["runs"] == 6
    assert _numbers(resumed.runs).equals(_numbers(result.runs))
    assert sorted(path.name for path in (out / "parts").iterdir()) == names  # no part overwritten by another


def test_a_damaged_part_is_said_and_its_runs_computed_again(complete, tmp_path):
    source, result = complete
    out = _copy(source, tmp_path / "damaged")
    part = out / "parts" / PART_NAME.format(4)
    part.write_bytes(part.read_bytes()[:100])  # truncated, as by a full disk
    with pytest.warns(VestimWarning, match=r"part-000000004\.parquet: a damaged part file .*its runs are computed again"):
        resumed = run_sweep("paper", 6, out, seed=5, workers=1, dt=STEP, resume=True)
    assert resumed.computed == 1 and _numbers(resumed.runs).equals(_numbers(result.runs))


@pytest.mark.parametrize("changed, setting", [({"observer": "ukf"}, "observer"), ({"dt": 5e-4}, "dt"), ({"observer": "ukf", "dt": 5e-4}, "dt")])
def test_a_resume_with_other_settings_is_refused(complete, tmp_path, changed, setting):
    source, _ = complete
    out = _copy(source, tmp_path / "other")
    before = {path.name: path.read_bytes() for path in (out / "parts").iterdir()}
    with pytest.raises(InputError, match=f"--resume with another {setting} than its outputs were made with"):
        run_sweep("paper", 8, out, seed=5, workers=1, resume=True, **{"dt": STEP, **changed})
    assert {path.name: path.read_bytes() for path in (out / "parts").iterdir()} == before


@pytest.mark.parametrize(
    "keywords, message",
    [
        ({"runs": MAX_RUNS + 1}, "the number of runs must be a whole number from 1 to"),
        ({"runs": 10**12}, "the number of runs must be a whole number from 1 to"),
        ({"dt": math.nan}, "plant step dt must be a number in"),
        ({"dt": 0.0}, "plant step dt must be a number in"),
        ({"dt": -1.0}, "plant step dt must be a number in"),
        ({"dt": 1e-12}, "plant step dt = 1e-12 s is too small for scenario 'paper'"),
        ({"workers": 10**6}, "--workers must be a whole number from 1 to"),
        ({"workers": 0}, "--workers must be a whole number from 1 to"),
    ],
)
def test_sizes_and_steps_are_refused_before_anything_is_written(tmp_path, keywords, message):
    out = tmp_path / "out"
    with pytest.raises(InputError, match=message):
        run_sweep("paper", **{"runs": 2, "dt": STEP, "workers": 1, **keywords}, out_dir=out)
    assert not out.exists()


def test_nothing_listens_on_the_dashboard_port_during_a_sweep(tmp_path):
    import psutil

    seen = []

    def listening(done, total):
        me = psutil.Process(os.getpid())
        for process in [me, *me.children(recursive=True)]:
            try:
                seen.extend(connection.laddr.port for connection in process.net_connections(kind="inet") if connection.status == psutil.CONN_LISTEN)
            except psutil.Error:
                continue

    result = run_sweep("paper", 2, tmp_path / "out", seed=1, workers=1, dt=STEP, progress=listening)
    assert result.computed == 2 and seen  # the sockets were looked at while the cluster ran: its own connections
    assert DASHBOARD_PORT not in seen


def test_the_seeds_are_made_one_by_one():
    from vestim.analysis.spread import run_seed, run_seeds

    assert [run_seed(9, index) for index in range(5)] == run_seeds(9, 5)
    import numpy as np

    assert run_seed(9, 999) == int(np.random.SeedSequence(9).spawn(1000)[999].generate_state(1, dtype=np.uint32)[0])
