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

from vestim.constants import VERSION
from vestim.errors import InputError
from vestim.io.files import write_json

#: File name of a folder job's manifest.
MANIFEST_NAME = "manifest.json"
#: Suffix of an estimate file's manifest: ``drive_estimate.csv`` -> ``drive_estimate.manifest.json``.
MANIFEST_SUFFIX = ".manifest.json"
#: What the ``format`` key of every manifest says.
MANIFEST_FORMAT = "vestim-output"
#: Version of the manifest layout; a reader refuses a newer one.
MANIFEST_VERSION = 1
#: The jobs that write a manifest.
JOBS = ("run", "estimate", "compare", "validate", "sweep", "reliability", "fleet")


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
    path = Path(output) / MANIFEST_NAME if manifest.job != "estimate" else manifest_path(output)
    return write_json(path, stamped.to_json())


#: The manifest's keys and the JSON types each may have (None: null allowed).
_KEY_TYPES = {
    "job": (str,), "files": (dict,), "command": (str, type(None)), "vehicle_source": (str, type(None)),
    "vehicle_toml": (str, type(None)), "settings": (dict,), "metrics": (dict, type(None)),
    "vestim_version": (str,), "created": (str,),
}  # fmt: skip


def read_manifest(output: str | Path) -> tuple[Manifest, Path]:
    """The manifest of ``output`` and the folder its file names are relative to.

    Raises :class:`~vestim.errors.InputError` (one line) when there is none, or it is damaged.
    """
    path = manifest_path(output)
    if not Path(output).exists():
        raise InputError(f"{output}: no such file or folder")
    if not path.is_file():
        raise InputError(f"{output}: not a vestim output (no {path.name}; every vestim job writes one beside its files)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{path}: damaged manifest (not UTF-8 text)") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: damaged manifest (not JSON: {error.msg} at line {error.lineno}, column {error.colno})") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise InputError(f"{path}: not a vestim manifest (no \"format\": \"{MANIFEST_FORMAT}\")")
    if not isinstance(data.get("version"), int) or data["version"] > MANIFEST_VERSION:
        raise InputError(f"{path}: manifest version {data.get('version')!r} is not one this vestim reads (<= {MANIFEST_VERSION}); update vestim")
    for key, types in _KEY_TYPES.items():
        if key not in data:
            raise InputError(f"{path}: damaged manifest (missing key '{key}')")
        if not isinstance(data[key], types):
            raise InputError(f"{path}: damaged manifest (key '{key}' has the wrong type)")
    if data["job"] not in JOBS:
        raise InputError(f"{path}: unknown job '{data['job']}' (one of {', '.join(JOBS)})")
    for role, name in data["files"].items():
        if not isinstance(name, str) or Path(name).is_absolute() or ".." in Path(name).parts:
            raise InputError(f"{path}: damaged manifest (files.{role} must be a file name inside the output)")
    return Manifest(**{key: data[key] for key in _KEY_TYPES}), path.parent


__all__ = ["JOBS", "MANIFEST_NAME", "MANIFEST_SUFFIX", "Manifest", "manifest_path", "read_manifest", "write_manifest"]
