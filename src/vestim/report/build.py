"""`vestim report`: one self-contained HTML page for a finished job's output.

A job's output (a folder, or an estimate file) carries a manifest (:mod:`vestim.io.manifest`)
that says which job wrote it, with which command, vehicle and settings, and which files hold
what.  :func:`write_report` reads them, builds the page for that job (:mod:`vestim.report.jobs`)
and writes ``report.html`` beside them (``<estimate stem>.report.html`` for an estimate).  The
jobs' ``--report`` option calls the same function once their files are written.
"""

from __future__ import annotations

from pathlib import Path

from vestim.errors import InputError, shown
from vestim.io.files import write_text
from vestim.io.manifest import JOB_ESTIMATE, Manifest, check_metrics, load_json, manifest_path, read_manifest
from vestim.report.decimate import MAX_DISPLAY_POINTS

#: File name of a folder's report.
REPORT_NAME = "report.html"
#: Suffix of an estimate file's report: ``drive_estimate.csv`` -> ``drive_estimate.report.html``.
REPORT_SUFFIX = ".report.html"


class Output:
    """A job's output as the report reads it: the manifest, and its files by role, read on demand.

    The report reads only inside the output's folder: a listed file (or the log of an
    estimate) whose real path, every link followed, lies outside the folder is refused
    (:meth:`inside`).  Every failure to read a file is an :class:`~vestim.errors.InputError`
    naming the file.  ``manifest_file`` is the manifest's path, for messages about its values.
    """

    def __init__(self, manifest: Manifest, folder: Path, manifest_file: Path | None = None):
        self.manifest, self.folder = manifest, folder
        self.root = Path(folder).resolve()
        self.manifest_file = manifest_file if manifest_file is not None else Path(folder) / "manifest.json"

    def inside(self, path: Path) -> bool:
        """Whether ``path`` (relative to the folder, or absolute) is inside the output folder once every link in it is followed."""
        try:
            return (self.folder / path).resolve().is_relative_to(self.root)
        except (OSError, ValueError, RuntimeError):  # a link loop, a NUL byte: not a file the report reads
            return False

    def path(self, role: str) -> Path:
        if role not in self.manifest.files:
            raise InputError(f"{shown(self.folder)}: damaged output (its manifest lists no '{shown(role)}' file)")
        path = self.folder / self.manifest.files[role]
        if not self.inside(path):
            raise InputError(
                f"{shown(path)}: listed in the manifest, but a link out of the output folder {shown(self.folder)}; the report reads only inside it"
            )
        if not path.is_file():
            raise InputError(f"{shown(path)}: damaged output (listed in the manifest, missing)")
        return path

    def table(self, role: str):
        """A listed CSV or Parquet file as a DataFrame."""
        import pandas as pd

        path = self.path(role)
        try:
            return pd.read_parquet(path) if path.suffix.lower() == ".parquet" else pd.read_csv(path, low_memory=False)
        except Exception as error:  # pyarrow and pandas raise many kinds for a damaged file
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise InputError(f"{shown(path)}: damaged output (cannot be read: {shown(reason[:200])})") from None

    def json(self, role: str) -> dict:
        path = self.path(role)
        data = load_json(path, "output")
        if not isinstance(data, dict):
            raise InputError(f"{shown(path)}: damaged output (not a JSON object)")
        return data

    def metrics(self, role: str = "metrics") -> dict:
        """A listed metrics file, its error tables and ``t_from`` checked (:func:`~vestim.io.manifest.check_metrics`)."""
        data = self.json(role)
        check_metrics(data, shown(self.path(role)), "output", "")
        return data

    def columns(self, frame, role: str, needed, numeric=()) -> None:
        """Refuse a table without the columns the report draws, or whose ``numeric`` columns hold anything but numbers (or blanks)."""
        import pandas as pd

        missing = [column for column in needed if column not in frame.columns]
        if missing:
            raise InputError(f"{shown(self.path(role))}: damaged output (no column '{shown(missing[0])}')")
        for column in numeric:
            values = frame[column]
            if not (pd.api.types.is_numeric_dtype(values) or values.isna().all()) or pd.api.types.is_complex_dtype(values):
                raise InputError(f"{shown(self.path(role))}: damaged output (column '{shown(column)}' must hold numbers)")

    def setting(self, key: str, default=None):
        value = self.manifest.settings.get(key)
        return default if value is None else value


def _default_path(manifest: Manifest, folder: Path) -> Path:
    if manifest.job == JOB_ESTIMATE:
        return folder / (Path(manifest.files.get("estimate", "estimate")).stem + REPORT_SUFFIX)
    return folder / REPORT_NAME


def report_path(output: str | Path) -> Path:
    """Where the report of ``output`` goes: ``report.html`` in a folder, ``<stem>.report.html`` beside an estimate."""
    return _default_path(*read_manifest(output))


def _render(output: str | Path, max_points: int) -> str:
    from vestim.report.jobs import page_for
    from vestim.report.page import render

    manifest, folder = read_manifest(output)
    return render(page_for(Output(manifest, folder, manifest_path(output)), max_points))


def build_report(output: str | Path, max_points: int = MAX_DISPLAY_POINTS) -> str:
    """The HTML page of ``output`` (a job's output folder or estimate file)."""
    return _render(output, max_points)


def write_report(output: str | Path, out_path: str | Path | None = None, max_points: int = MAX_DISPLAY_POINTS) -> Path:
    """Write the report of ``output`` (atomically) to ``out_path`` (default: :func:`report_path`); return its path."""
    if max_points < 2:
        raise InputError(f"max_points must be at least 2, got {max_points}")
    manifest, folder = read_manifest(output)
    target = _default_path(manifest, folder) if out_path is None else Path(out_path)
    if target.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{shown(target)}: a report is written as .html")
    return write_text(target, _render(output, max_points))


__all__ = ["REPORT_NAME", "REPORT_SUFFIX", "Output", "build_report", "report_path", "write_report"]
