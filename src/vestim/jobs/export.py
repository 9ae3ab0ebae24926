"""`vestim export c` and `vestim export fmu`: an estimator as C99 sources or as an FMI co-simulation FMU."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from vestim.errors import InputError, shown
from vestim.io.files import current_umask
from vestim.jobs.common import vehicle_file_or_default
from vestim.pipeline.outputs import refuse_overwriting_inputs

#: The FMU's default communication step [s]: the 1 kHz of the ESP sensors' logs.
DEFAULT_SAMPLE_PERIOD = 1e-3


def write_directory(out_dir: Path, files: dict) -> Path:
    """Write ``files`` (name -> text) into ``out_dir``: all in a temporary folder first, then moved in (never a partial set)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{shown(out_dir)}: exists and is not a folder")
    parent = out_dir.parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-", dir=parent))
    staging.chmod(0o777 & ~current_umask())  # mkdtemp makes it private; the folder the user gets has the usual mode
    try:
        for name, text in files.items():
            (staging / name).write_text(text, encoding="utf-8")
        if not out_dir.exists():
            os.replace(staging, out_dir)
            return out_dir
        for name in files:
            os.replace(staging / name, out_dir / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out_dir


def export_c(vehicle_path: Path | None, observer: str, out_dir: Path, friction: str | None = None, offsets: str | None = None) -> str:
    """Generate the C of ``observer`` for the vehicle file into ``out_dir``; returns the summary line.

    ``friction`` and ``offsets``: the ``vestim estimate`` modes the C is to equal; a mode the C
    does not implement is refused (:func:`vestim.deploy.c_export.generate_c`).
    """
    from vestim.deploy.c_export import generate_c

    source = generate_c(vehicle_file_or_default(vehicle_path), observer, friction=friction, offsets=offsets)
    refuse_overwriting_inputs([Path(out_dir) / name for name in source.files], [vehicle_path])
    write_directory(out_dir, source.files)
    names = ", ".join(source.files)
    return f"{observer.upper()} as C99 in {shown(out_dir)}: {names} ({len(source.parameters)} parameters; {source.behaviour})"


#: The FMI versions `vestim export fmu` builds.
FMI_VERSIONS = ("2", "3")


def export_fmu(vehicle_path: Path | None, observer: str, out_path: Path, sample_period: float = DEFAULT_SAMPLE_PERIOD, fmi: str = "2",
               friction: str | None = None, offsets: str | None = None) -> str:  # fmt: skip
    """Build the FMI ``fmi`` (2 or 3) co-simulation FMU of ``observer`` at ``out_path``; returns the summary line.

    ``friction`` and ``offsets`` as for :func:`export_c`.
    """
    from vestim.deploy.c_export import generate_c
    from vestim.deploy.fmi3 import build_fmu3
    from vestim.deploy.fmu import build_fmu

    if fmi not in FMI_VERSIONS:
        raise InputError(f"--fmi must be one of {', '.join(FMI_VERSIONS)}, got {fmi!r}")

    out_path = Path(out_path)
    if out_path.suffix != ".fmu":
        raise InputError(f"{shown(out_path)}: an FMU file name must end in .fmu")
    if not sample_period > 0.0 or sample_period != sample_period or sample_period == float("inf"):
        raise InputError(f"--step must be a positive number of seconds, got {sample_period}")
    refuse_overwriting_inputs([out_path], [vehicle_path])
    source = generate_c(vehicle_file_or_default(vehicle_path), observer, friction=friction, offsets=offsets)
    (build_fmu if fmi == "2" else build_fmu3)(source, out_path, sample_period)
    size = out_path.stat().st_size / 1e3
    return f"{observer.upper()} as an FMI {fmi}.0 co-simulation FMU: {shown(out_path)} ({size:.0f} kB, step {sample_period:g} s; {source.behaviour})"


__all__ = ["export_c", "export_fmu"]
