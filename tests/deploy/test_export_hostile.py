"""`vestim export c|fmu` on hostile and careless input: no user text in the generated code, one line and exit 2 for a bad vehicle file or mode.

A vehicle file's path or name with a comment end, a line break and a ``#include`` must not
reach the generated C: the code compiles under the strict flags and, loaded, runs nothing of
the path's.  A vehicle file whose values overflow a parameter, or a ``--friction`` /
``--offsets`` mode the C does not implement, is refused in one line with nothing written.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from vestim.deploy import fmi3
from vestim.deploy import fmu as fmu_module
from vestim.deploy.c_export import generate_c, safe_text
from vestim.deploy.native import STRICT_FLAGS, compile_files
from vestim.errors import InputError
from vestim.physics.params import default_vehicle_file, default_vehicle_text

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")

#: A constructor that runs a shell command when the library is loaded, in a folder name: the attack of issue 32.
INJECTED_CODE = '#include <stdlib.h>\nstatic void __attribute__((constructor)) f(void){ if (system("touch PWNED")) {} }\n'
#: Folder and file names that close the generated comment, break its line and open code or a trigraph.
HOSTILE_PARTS = (("inj", "x*", "\n" + INJECTED_CODE, "*.toml"), ("plain", "car*\n" + INJECTED_CODE + "??=.toml"))
#: What must never appear in the generated files from a path (its words may, made inert: "_constructor_").
INJECTED_MARKERS = ("#include <stdlib.h>", "system(", "__attribute__((constructor))")


def cli(*arguments, cwd):
    return subprocess.run([sys.executable, "-m", "vestim", *arguments], capture_output=True, text=True, cwd=cwd)


def hostile_vehicle(tmp_path: Path, parts: tuple) -> Path:
    """The default vehicle file at ``tmp_path / parts...`` (a folder or file name may hold a newline on Linux)."""
    path = tmp_path.joinpath(*parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(default_vehicle_text())
    return path


def assert_no_injected_text(texts: dict, tmp_path: Path):
    for name, text in texts.items():
        for marker in INJECTED_MARKERS:
            assert marker not in text, (name, marker)
        assert str(tmp_path) not in text, name  # no folder of the user's machine


def assert_refused(result, tmp_path: Path, before: set):
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and result.stderr.startswith("vestim: error:"), result.stderr
    assert set(tmp_path.iterdir()) == before


def test_safe_text_leaves_no_comment_delimiter_line_break_or_trigraph():
    text = safe_text("a*/b/*c\nd??=e\\f`g\"h'i\u00e9j\x00k" + "x" * 200)
    for forbidden in ("*/", "/*", "\n", "??", "\\", "`", '"', "'", "\x00"):
        assert forbidden not in text
    assert text.isascii() and text.isprintable() and len(text) <= 80
    assert safe_text("commonroad_vehicle2.toml") == "commonroad_vehicle2.toml"


@pytest.mark.parametrize("parts", HOSTILE_PARTS, ids=("folder", "file-name"))
def test_export_c_of_a_hostile_path_compiles_and_holds_no_text_of_it(tmp_path, parts):
    vehicle = hostile_vehicle(tmp_path, parts)
    result = cli("export", "c", "--vehicle", str(vehicle), "--out", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.splitlines()) == 1
    files = {path.name: path.read_text() for path in (tmp_path / "out").iterdir()}
    assert_no_injected_text(files, tmp_path)
    assert "(SHA-256 " in files["vestim_smo.h"] and "(SHA-256 " in files["README.md"]
    library = tmp_path / "libsmo.so"
    compile_files([tmp_path / "out" / "vestim_smo.c"], library, tmp_path / "out", (*STRICT_FLAGS, "-fPIC", "-shared"))
    ctypes.CDLL(str(library))
    assert not (tmp_path / "PWNED").exists() and not Path("PWNED").exists()


def test_export_c_of_a_path_with_a_comment_end_compiles(tmp_path):
    vehicle = hostile_vehicle(tmp_path, ("a */ b", "car.toml"))
    result = cli("export", "c", "--vehicle", str(vehicle), "--out", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    compile_files([tmp_path / "out" / "vestim_smo.c"], tmp_path / "smo.o", tmp_path / "out", (*STRICT_FLAGS, "-c"))


@pytest.mark.parametrize("fmi", ("2", "3"))
def test_export_fmu_of_a_hostile_path_runs_nothing_of_it(tmp_path, fmi):
    pytest.importorskip("fmpy", reason="the FMU export needs FMPy (pip install 'vestim[fmu]')")
    vehicle = hostile_vehicle(tmp_path, HOSTILE_PARTS[0])
    result = cli("export", "fmu", "--fmi", fmi, "--vehicle", str(vehicle), "--out", "pwn.fmu", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(tmp_path / "pwn.fmu") as archive:
        texts = {name: archive.read(name).decode("utf-8") for name in archive.namelist() if not name.startswith("binaries/")}
        library = next(name for name in archive.namelist() if name.endswith(".so"))
        archive.extract(library, tmp_path / "unzipped")
    for shipped in (fmu_module.WRAPPER, fmi3.WRAPPER, fmu_module.CORE):  # vestim's own C, the same for every FMU
        if f"sources/{shipped.name}" in texts:
            assert texts.pop(f"sources/{shipped.name}") == shipped.read_text(encoding="utf-8")
    assert_no_injected_text(texts, tmp_path)
    ctypes.CDLL(str(tmp_path / "unzipped" / library))  # its constructors, if any, run here
    assert not (tmp_path / "PWNED").exists() and not Path("PWNED").exists()


@pytest.mark.parametrize("command", ("c", "fmu"))
def test_a_parameter_that_overflows_is_one_line_naming_it_and_the_file(tmp_path, command):
    (tmp_path / "big.toml").write_text(default_vehicle_text().replace("mass = 1500.0   ", "mass = 1e308   "))
    before = set(tmp_path.iterdir())
    out = "out.fmu" if command == "fmu" else "out"
    result = cli("export", command, "--vehicle", "big.toml", "--out", out, cwd=tmp_path)
    assert_refused(result, tmp_path, before)
    assert "big.toml" in result.stderr and ("vehicle.load_static_fl" in result.stderr or "mass" in result.stderr)  # or refused as it is read


@pytest.mark.parametrize("observer", ("smo", "ekf", "ukf"))
def test_generate_c_names_the_parameter_that_is_not_finite(observer):
    vehicle_file = default_vehicle_file()
    huge = dataclasses.replace(vehicle_file, vehicle=dataclasses.replace(vehicle_file.vehicle, mass=1e308), source="dir/\ncar.toml")
    with pytest.raises(InputError, match=r"^dir/\\ncar\.toml: the exported parameter vehicle\.load_static_fl \[N\] is inf, not a finite number") as error:
        generate_c(huge, observer)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("mode", (("--friction", "estimate"), ("--offsets", "estimate")))
@pytest.mark.parametrize("command", ("c", "fmu"))
def test_a_mode_the_c_does_not_implement_is_refused_in_one_line(tmp_path, command, mode):
    before = set(tmp_path.iterdir())
    out = "out.fmu" if command == "fmu" else "out"
    result = cli("export", command, *mode, "--out", out, cwd=tmp_path)
    assert_refused(result, tmp_path, before)
    assert f"{mode[0]} estimate is not exported" in result.stderr and "--friction known --offsets off" in result.stderr


def test_the_exported_modes_are_accepted_and_said_in_the_summary_and_readme(tmp_path):
    result = cli("export", "c", "--friction", "known", "--offsets", "off", "--out", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "equal to vestim estimate --friction known --offsets off --safety-net off" in result.stdout
    assert "equal to vestim estimate --friction known --offsets off --safety-net off" in (tmp_path / "out" / "README.md").read_text()
    assert os.listdir(tmp_path / "out") and "VESTIM_SMO_NOMINAL_MU" in (tmp_path / "out" / "vestim_smo.h").read_text()


@pytest.mark.parametrize("command", ("c", "fmu"))
def test_an_export_never_replaces_its_vehicle_file(tmp_path, command):
    """The vehicle file named as the FMU, or as a file the C export writes, is refused and left as it was."""
    if command == "fmu":
        vehicle, out = tmp_path / "car.fmu", "car.fmu"
    else:
        (tmp_path / "out").mkdir()
        vehicle, out = tmp_path / "out" / "README.md", "out"
    vehicle.write_text(default_vehicle_text())
    before = set(tmp_path.rglob("*"))
    result = cli("export", command, "--vehicle", str(vehicle), "--out", out, cwd=tmp_path)
    assert result.returncode == 2 and "would replace the input" in result.stderr, result.stderr
    assert len(result.stderr.splitlines()) == 1
    assert vehicle.read_text() == default_vehicle_text()
    assert set(tmp_path.rglob("*")) == before
