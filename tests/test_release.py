"""The release a stranger installs: the wheel and the sdist build, pass ``twine check``, carry the package data, and the
wheel installed in a fresh virtual environment runs ``vestim run paper --dt 1e-4``, with its numba cache in the user's
cache folder where site-packages is read-only.

Slow (a fresh environment installs every dependency from pip's cache or the index: about a minute), so it is one module
with one build and one install.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: What the wheel must carry besides the modules: the files the code reads at run time.
PACKAGE_DATA = ("vestim/data/default_vehicle.toml", "vestim/deploy/fmi2_wrapper.c", "vestim/deploy/fmi3_wrapper.c", "vestim/deploy/fmu_core.h",
                "vestim/examples/vehicles/stanford_base.toml", "vestim/examples/vehicles/commonroad_vehicle2.toml",
                "vestim/examples/columns/can.toml", "vestim/examples/columns/can_dbc.toml", "vestim/examples/can/vestim_demo.dbc", "vestim/examples/can/drive.blf", "vestim/examples/scenarios/split_brake_turn.toml")  # fmt: skip


def _run(*command, **kwargs):
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{command}: {result.stderr[-3000:]}"
    return result


def test_every_package_is_listed():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {".".join(path.parent.relative_to(ROOT / "src").parts) for path in (ROOT / "src" / "vestim").rglob("__init__.py")}
    examples = {"vestim.examples", *(f"vestim.examples.{path.name}" for path in (ROOT / "examples").iterdir() if path.is_dir() and not path.name.startswith((".", "_")))}
    assert listed == found | examples


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    pytest.importorskip("build", reason="build is a test dependency (pip install '.[test]')")
    out = tmp_path_factory.mktemp("dist")
    source = tmp_path_factory.mktemp("source") / "vestim"  # a copy without the checkout's caches and venv
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "runs", "site", "build", "dist", "*.egg-info", "__pycache__", ".cache",
                                                               ".pytest_cache", ".hypothesis"))  # fmt: skip
    _run(sys.executable, "-m", "build", "--outdir", out, source)
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1
    return wheels[0], sdists[0]


def test_twine_accepts_both(dist):
    pytest.importorskip("twine", reason="twine is a test dependency (pip install '.[test]')")
    result = _run(sys.executable, "-m", "twine", "check", "--strict", *dist)
    assert result.stdout.count("PASSED") == 2


def test_the_wheel_carries_the_package_data_and_the_metadata(dist):
    wheel, sdist = dist
    from vestim.constants import VERSION

    assert wheel.name == f"vestim-{VERSION}-py3-none-any.whl" and sdist.name == f"vestim-{VERSION}.tar.gz"
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        metadata = Parser().parsestr(archive.read(f"vestim-{VERSION}.dist-info/METADATA").decode())
    assert set(PACKAGE_DATA) <= names
    assert f"vestim-{VERSION}.dist-info/licenses/LICENSE" in names
    assert not any(name.endswith((".nbi", ".nbc", ".pyc")) for name in names)
    assert metadata["Requires-Python"] == ">=3.11" and metadata["License-Expression"] == "MIT"
    assert len(metadata.get_all("Classifier")) >= 5 and len(metadata.get_all("Project-URL")) >= 2
    assert "Provides-Extra: docs" in str(metadata) and "vestim run paper" in metadata.get_payload()  # the README as description


def _read_only_mount_works(path: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount --bind '{path}' '{path}' && mount -o remount,ro,bind '{path}'"], capture_output=True)
    return probe.returncode == 0


@pytest.fixture(scope="module")
def installed(dist, tmp_path_factory):
    """A fresh virtual environment with the wheel installed, and ``vestim run paper --dt 1e-4`` run from it.

    Where a mount namespace can be made (root, as in CI), the installed package is mounted read-only for
    the run, as in a system-wide install; HOME is a temporary folder, so numba's user cache is found there.
    """
    wheel, _ = dist
    folder = tmp_path_factory.mktemp("fresh")
    venv = folder / "venv"
    _run(sys.executable, "-m", "venv", venv)
    _run(venv / "bin" / "pip", "install", "--quiet", "--no-compile", wheel)  # no .pyc of the dependencies up front: Python writes them on import
    package = venv / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages" / "vestim"
    home = folder / "home"
    home.mkdir()
    command = f"'{venv / 'bin' / 'vestim'}' run paper --dt 1e-4 --out '{folder / 'paper'}'"
    read_only = _read_only_mount_works(package)
    if read_only:
        command = f"mount --bind '{package}' '{package}' && mount -o remount,ro,bind '{package}' && {command}"
        command = f"unshare -m sh -c \"{command}\""
    environment = {key: value for key, value in os.environ.items() if not key.startswith(("NUMBA_", "VIRTUAL_ENV", "PYTHON"))}
    run = subprocess.run(command, shell=True, capture_output=True, text=True, cwd=folder, env={**environment, "HOME": str(home)})
    return folder, venv, package, home, read_only, run


def test_the_installed_wheel_runs_the_paper_study(installed):
    folder, venv, _, _, _, run = installed
    assert run.returncode == 0, run.stderr[-3000:]
    metrics = json.loads((folder / "paper" / "metrics.json").read_text())
    assert metrics["rmse"]["vx"] < 1e-3 and metrics["rmse"]["vy"] < 1e-3
    assert (folder / "paper" / "estimates.png").is_file()
    examples = _run(venv / "bin" / "vestim", "examples", folder / "examples")
    assert examples.stdout.strip() == f"9 example files in {folder / 'examples'}"


def test_a_read_only_install_caches_the_kernels_in_the_users_folder(installed):
    _, _, package, home, read_only, run = installed
    if not read_only:
        pytest.skip("no mount namespace here (needs root): the read-only install is not tried")
    assert run.returncode == 0, run.stderr[-3000:]
    assert any((home / ".cache" / "numba").rglob("*.nbi"))
    assert not any(package.rglob("*.nbi"))
