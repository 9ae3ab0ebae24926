"""The manifest of a job's output: what made the files, with which command, vehicle and settings.

Every job (`vestim run`, `estimate` of one log or of a fleet, `compare`, `validate`, `sweep`,
`reliability`) writes one beside its files: ``manifest.json`` in an output folder, ``<estimate stem>.manifest.json``
beside an estimate file.  `vestim report` reads it to know what the folder holds; a folder
without one is not a vestim output.
"""

from __future__ import annotations

import datetime
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from vestim.checks import is_number
from vestim.constants import VERSION
from vestim.errors import InputError, shown
from vestim.io.files import write_json

#: File name of a folder job's manifest.
MANIFEST_NAME = "manifest.json"
#: Suffix of an estimate file's manifest: ``drive_estimate.csv`` -> ``drive_estimate.manifest.json``.
MANIFEST_SUFFIX = ".manifest.json"
#: What the ``format`` key of every manifest says.
MANIFEST_FORMAT = "vestim-output"
#: Version of the manifest layout; a reader refuses a newer one.
MANIFEST_VERSION = 1
#: The jobs that write a manifest (the name each records, and the report reads to choose its sections).
JOBS = (JOB_RUN, JOB_ESTIMATE, JOB_COMPARE, JOB_VALIDATE, JOB_SWEEP, JOB_RELIABILITY, JOB_FLEET) = ("run", "estimate", "compare", "validate", "sweep", "reliability", "fleet")


@dataclass(frozen=True)
class Manifest:
    """What one job wrote, and how it was asked to.

    ``files`` maps a role ("timeseries", "metrics", "comparison" ...) to a file name relative
    to the manifest's folder; ``settings`` holds the job's own settings (scenario, observer,
    log path ...) as JSON values.
    """

    job: str  # one of JOBS
    files: dict  # role -> file name, relative to the manifest's folder
    command: str | None = None  # the exact command line, None when called from Python
    vehicle_source: str | None = None  # the vehicle file's path, or "<default>"
    vehicle_toml: str | None = None  # the vehicle's values, as a vehicle file
    settings: dict = field(default_factory=dict)
    metrics: dict | None = None  # the job's headline errors, where it has some
    vestim_version: str = ""
    created: str = ""  # ISO 8601, UTC

    def to_json(self) -> dict:
        return {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, **asdict(self)}


def manifest_path(output: str | Path) -> Path:
    """The manifest of ``output``: a folder's ``manifest.json``, an estimate file's sidecar, or the manifest itself."""
    output = Path(output)
    if output.is_dir():
        return output / MANIFEST_NAME
    if output.name == MANIFEST_NAME or output.name.endswith(MANIFEST_SUFFIX):
        return output
    return output.with_name(output.stem + MANIFEST_SUFFIX)


def write_manifest(output: str | Path, manifest: Manifest) -> Path:
    """Write ``manifest`` for ``output`` (a folder, or an estimate file), stamped with the version and the time."""
    stamped = Manifest(**{**asdict(manifest), "vestim_version": VERSION, "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")})
    path = Path(output) / MANIFEST_NAME if manifest.job != JOB_ESTIMATE else manifest_path(output)
    return write_json(path, stamped.to_json())


#: The manifest's keys and the JSON types each may have (None: null allowed).
_KEY_TYPES = {
    "job": (str,), "files": (dict,), "command": (str, type(None)), "vehicle_source": (str, type(None)),
    "vehicle_toml": (str, type(None)), "settings": (dict,), "metrics": (dict, type(None)),
    "vestim_version": (str,), "created": (str,),
}  # fmt: skip
#: What a number in a manifest is (a finite int or float, not a bool).
NUMBER = "number"
#: The settings a reader of a manifest uses, and what each must be when present and not null
#: (any other setting is only shown as text).
SETTING_TYPES = {
    "log": str, "columns": str, "observer": str, "sensors": str, "scenario": str, "source": str,
    "truth_label": str, "replay": str, "fit_summary": str, "t_from": NUMBER, "split": NUMBER, "warnings": list,
}  # fmt: skip
#: The tables of headline errors in a job's metrics: quantity -> a number (or null).
METRIC_TABLES = ("rmse", "max_abs_error")
#: The metrics' own numbers a reader uses.
METRIC_NUMBERS = ("t_from",)


def _fits(value, kind) -> bool:
    return is_number(value) if kind == NUMBER else isinstance(value, kind)


def _kind_name(kind) -> str:
    return "a finite number" if kind == NUMBER else {str: "text", dict: "a table", list: "a list"}.get(kind, kind.__name__)


def check_settings(settings: dict, where: str) -> None:
    """Refuse (one line naming ``where`` and the key) a setting of :data:`SETTING_TYPES` that is neither null nor what it must be."""
    for key, kind in SETTING_TYPES.items():
        value = settings.get(key)
        if value is not None and not _fits(value, kind):
            raise InputError(f"{where}: damaged manifest (settings.{key} must be {_kind_name(kind)}, got {shown(repr(value)[:60])})")


def check_metrics(metrics: dict, where: str, what: str = "manifest", prefix: str = "metrics.") -> None:
    """Refuse (one line naming ``where`` and the key) metrics whose error tables are not tables of numbers, or whose ``t_from`` is no number.

    The shape every job writes: ``rmse`` and ``max_abs_error`` map each quantity to a number
    (null where it has none).  The message says "damaged ``what``" and names the key after
    ``prefix`` (``metrics.rmse`` in a manifest, ``rmse`` in a metrics file).
    """
    for table in METRIC_TABLES:
        values = metrics.get(table)
        if values is None:
            continue
        if not isinstance(values, dict):
            raise InputError(f"{where}: damaged {what} ({prefix}{table} must be a table of quantity = number)")
        for quantity, value in values.items():
            if value is not None and not is_number(value):
                raise InputError(f"{where}: damaged {what} ({prefix}{table}.{shown(quantity)} must be a finite number, got {shown(repr(value)[:60])})")
    for key in METRIC_NUMBERS:
        if metrics.get(key) is not None and not is_number(metrics[key]):
            raise InputError(f"{where}: damaged {what} ({prefix}{key} must be a finite number)")


def load_json(path: Path, what: str):
    """The JSON value in the file ``path``; any failure to read or parse it is one line naming the file and ``what`` it is ("manifest" ...).

    Covers what the JSON reader can raise besides a syntax error: text that is not UTF-8, an
    integer too long to convert, arrays or objects nested too deeply.
    """
    where = shown(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{where}: damaged {what} (not UTF-8 text)") from None
    except OSError as failure:
        raise InputError(f"{where}: cannot read the {what} ({failure.strerror or type(failure).__name__})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{where}: damaged {what} (not JSON: {error.msg} at line {error.lineno}, column {error.colno})") from None
    except ValueError as error:  # an integer beyond Python's conversion limit
        raise InputError(f"{where}: damaged {what} (not JSON vestim reads: {str(error).split(':')[0]})") from None
    except RecursionError:
        raise InputError(f"{where}: damaged {what} (nested too deeply)") from None


def read_manifest(output: str | Path) -> tuple[Manifest, Path]:
    """The manifest of ``output`` and the folder its file names are relative to.

    Raises :class:`~vestim.errors.InputError` (one line naming the manifest file and the key)
    when there is none, or it is damaged: not JSON, a key missing or of the wrong type, a
    setting or metric the report uses of the wrong type (:func:`check_settings`,
    :func:`check_metrics`), a listed file outside the folder, or a manifest that is a link
    to a file outside its folder.
    """
    path = manifest_path(output)
    where = shown(path)
    if not Path(output).exists():
        raise InputError(f"{shown(output)}: no such file or folder")
    if not path.is_file():
        raise InputError(f"{shown(output)}: not a vestim output (no {shown(path.name)}; every vestim job writes one beside its files)")
    if not path.resolve().is_relative_to(path.parent.resolve()):
        raise InputError(f"{where}: the manifest is a link to a file outside its folder; vestim reads a manifest only inside the output it describes")
    data = load_json(path, "manifest")
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise InputError(f"{where}: not a vestim manifest (no \"format\": \"{MANIFEST_FORMAT}\")")
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version > MANIFEST_VERSION:
        raise InputError(f"{where}: manifest version {shown(repr(version)[:40])} is not one this vestim reads (<= {MANIFEST_VERSION}); update vestim")
    for key, types in _KEY_TYPES.items():
        if key not in data:
            raise InputError(f"{where}: damaged manifest (missing key '{key}')")
        if not isinstance(data[key], types):
            raise InputError(f"{where}: damaged manifest (key '{key}' has the wrong type)")
    if data["job"] not in JOBS:
        raise InputError(f"{where}: unknown job '{shown(data['job'][:40])}' (one of {', '.join(JOBS)})")
    for role, name in data["files"].items():
        if not isinstance(name, str) or not name or "\x00" in name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise InputError(f"{where}: damaged manifest (files.{shown(role)} must be a file name inside the output)")
    check_settings(data["settings"], where)
    if data["metrics"] is not None:
        check_metrics(data["metrics"], where)
    return Manifest(**{key: data[key] for key in _KEY_TYPES}), path.parent


__all__ = [
    "JOBS", "MANIFEST_NAME", "MANIFEST_SUFFIX", "METRIC_TABLES", "SETTING_TYPES", "Manifest",
    "check_metrics", "check_settings", "load_json", "manifest_path", "read_manifest", "write_manifest",
]  # fmt: skip
