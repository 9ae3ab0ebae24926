"""`vestim report`: one self-contained HTML page for a finished job's output.

A job's output (a folder, or an estimate file) carries a manifest (:mod:`vestim.io.manifest`)
that says which job wrote it, with which command, vehicle and settings, and which files hold
what.  :func:`write_report` reads them, builds the page for that job (:mod:`vestim.report.jobs`)
and writes ``report.html`` beside them (``<estimate stem>.report.html`` for an estimate).  The
jobs' ``--report`` option calls the same function once their files are written.
"""

from __future__ import annotations

import json
from pathlib import Path

from vestim.errors import InputError
from vestim.io.files import write_text
from vestim.io.manifest import Manifest, read_manifest
from vestim.report.decimate import MAX_DISPLAY_POINTS

#: File name of a folder's report.
REPORT_NAME = "report.html"
#: Suffix of an estimate file's report: ``drive_estimate.csv`` -> ``drive_estimate.report.html``.
REPORT_SUFFIX = ".report.html"


class Output:
    """A job's output as the report reads it: the manifest, and its files by role, read on demand.

    Every failure to read a file is an :class:`~vestim.errors.InputError` naming the file.
    """

    def __init__(self, manifest: Manifest, folder: Path):
        self.manifest, self.folder = manifest, folder

    def path(self, role: str) -> Path:
        if role not in self.manifest.files:
            raise InputError(f"{self.folder}: damaged output (its manifest lists no '{role}' file)")
        path = self.folder / self.manifest.files[role]
        if not path.is_file():
            raise InputError(f"{path}: damaged output (listed in the manifest, missing)")
        return path

    def table(self, role: str):
        """A listed CSV or Parquet file as a DataFrame."""
        import pandas as pd

        path = self.path(role)
        try:
            return pd.read_parquet(path) if path.suffix.lower() == ".parquet" else pd.read_csv(path, low_memory=False)
        except Exception as error:  # pyarrow and pandas raise many kinds for a damaged file
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise InputError(f"{path}: damaged output (cannot be read: {reason})") from None

    def json(self, role: str) -> dict:
        path = self.path(role)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InputError(f"{path}: damaged output (not JSON: {error})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: damaged output (not a JSON object)")
        return data

    def columns(self, frame, role: str, needed) -> None:
        """Refuse a table without the columns the report draws."""
        missing = [column for column in needed if column not in frame.columns]
        if missing:
            raise InputError(f"{self.path(role)}: damaged output (no column '{missing[0]}')")

    def setting(self, key: str, default=None):
        return self.manifest.settings.get(key, default)


def _default_path(manifest: Manifest, folder: Path) -> Path:
    if manifest.job == "estimate":
        return folder / (Path(manifest.files.get("estimate", "estimate")).stem + REPORT_SUFFIX)
    return folder / REPORT_NAME


def report_path(output: str | Path) -> Path:
    """Where the report of ``output`` goes: ``report.html`` in a folder, ``<stem>.report.html`` beside an estimate."""
    return _default_path(*read_manifest(output))


def _render(manifest: Manifest, folder: Path, max_points: int) -> str:
    from vestim.report.jobs import page_for
    from vestim.report.page import render

    return render(page_for(Output(manifest, folder), max_points))


def build_report(output: str | Path, max_points: int = MAX_DISPLAY_POINTS) -> str:
    """The HTML page of ``output`` (a job's output folder or estimate file)."""
    return _render(*read_manifest(output), max_points)


def write_report(output: str | Path, out_path: str | Path | None = None, max_points: int = MAX_DISPLAY_POINTS) -> Path:
    """Write the report of ``output`` (atomically) to ``out_path`` (default: :func:`report_path`); return its path."""
    if max_points < 2:
        raise InputError(f"max_points must be at least 2, got {max_points}")
    manifest, folder = read_manifest(output)
    target = _default_path(manifest, folder) if out_path is None else Path(out_path)
    if target.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{target}: a report is written as .html")
    return write_text(target, _render(manifest, folder, max_points))


__all__ = ["REPORT_NAME", "REPORT_SUFFIX", "Output", "build_report", "report_path", "write_report"]
