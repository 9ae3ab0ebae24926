"""What the jobs that spread work over processes share (`vestim sweep`, a fleet of logs): the dask.distributed client, and the settings ``--resume`` checks.

A local cluster serves nothing but what its scheduler and workers say to each other: dask
starts an HTTP server (status pages, metrics; the dashboard's port 8787 on the scheduler)
in the scheduler and in every worker even with the dashboard off, so the scheduler's is
bound to a free port of the loopback interface and closed at once, and every worker's
(a restarted worker's too) is closed when the worker starts (:class:`NoHttpServer`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from vestim.errors import InputError, shown

#: Most local worker processes per core: more only share the cores and multiply the memory.
MAX_WORKERS_PER_CORE = 2
#: Most workers a job may ask of an existing scheduler (``--workers`` sizes the job's tasks there).
MAX_REMOTE_WORKERS = 10_000
#: Where a local scheduler's HTTP server is bound before it is closed: any free port, loopback only.
CLOSED_HTTP_ADDRESS = "127.0.0.1:0"


def max_workers(scheduler: str | None = None) -> int:
    """The most workers a job may ask for: :data:`MAX_WORKERS_PER_CORE` per core of this machine, or :data:`MAX_REMOTE_WORKERS` with a ``scheduler``."""
    return MAX_REMOTE_WORKERS if scheduler is not None else MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)


def check_workers(workers, scheduler: str | None = None) -> int:
    """``workers`` if it is a whole number from 1 to :func:`max_workers`; an :class:`~vestim.errors.InputError` (one line) otherwise."""
    limit = max_workers(scheduler)
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit:
        where = "with a scheduler" if scheduler is not None else f"on this machine ({os.cpu_count() or 1} cores, {MAX_WORKERS_PER_CORE} workers per core)"
        raise InputError(f"--workers must be a whole number from 1 to {limit} {where}, got {workers!r}")
    return workers


def _close_http_server(node) -> None:
    """Stop ``node``'s (a scheduler's or a worker's) HTTP server: nothing of the job listens beyond the cluster's own connections."""
    server = getattr(node, "http_server", None)
    if server is not None:
        server.stop()


def _close_scheduler_http_server(dask_scheduler=None) -> None:
    """:func:`_close_http_server` of the scheduler (run on it by ``Client.run_on_scheduler``)."""
    _close_http_server(dask_scheduler)


def _worker_plugin():
    """A worker plugin that closes each worker's HTTP server when the worker starts (restarted workers included)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class NoHttpServer(WorkerPlugin):
        name = "vestim-no-http-server"

        def setup(self, worker):
            _close_http_server(worker)

    return NoHttpServer()


#: The file in a resumable job's output folder (a sweep, a fleet) with the settings its outputs are made with: ``--resume`` checks them.
RESUME_SETTINGS = "resume.json"
#: Hex digits of a digest a one-line message shows.
SHOWN_DIGEST = 12


def digest(value) -> str:
    """A SHA-256 of ``value``'s repr (a vehicle, a spread, a sensor model: frozen dataclasses of numbers and text)."""
    return hashlib.sha256(repr(value).encode()).hexdigest()


def file_digest(path: Path | None) -> str | None:
    """A SHA-256 of the file at ``path``'s content (None for no file): a setting that is a file, by what it says, not where it is."""
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        raise InputError(f"{shown(path)}: cannot read the file ({error.strerror or error})") from None


def _shown_setting(value) -> str:
    """A recorded setting in a one-line message: JSON, a digest shortened to :data:`SHOWN_DIGEST` digits."""
    text = json.dumps(value)
    return shown(text[: SHOWN_DIGEST + 1] + "...\"" if isinstance(value, str) and len(value) == 64 else text)


def check_resume_settings(out_dir: Path, settings: dict, resume: bool) -> None:
    """With ``resume``, check that ``settings`` (JSON values) are those ``out_dir``'s :data:`RESUME_SETTINGS` recorded (:func:`record_resume_settings`).

    A resumed job keeps what is there and computes the rest: with other settings its
    outputs would mix two jobs under one summary.  The first setting that differs is an
    :class:`~vestim.errors.InputError` (one line) naming it.  Nothing to check without
    ``resume`` or without the file (a job that had not started).
    """
    path = Path(out_dir) / RESUME_SETTINGS
    if not (resume and path.is_file()):
        return
    settings = json.loads(json.dumps(settings))  # as the file holds them: lists for tuples
    from vestim.io.manifest import load_json

    recorded = load_json(path, "recorded settings")
    if not isinstance(recorded, dict):
        raise InputError(f"{shown(path)}: the recorded settings are not a table; choose another output folder")
    for key, value in settings.items():
        if key not in recorded or recorded[key] != value:
            before = "not recorded" if key not in recorded else _shown_setting(recorded[key])
            raise InputError(
                f"{shown(out_dir)}: --resume with another {key} than its outputs were made with ({before} there, {_shown_setting(value)} now); "
                "resume with the same settings or choose another output folder"
            )  # fmt: skip


def record_resume_settings(out_dir: Path, settings: dict) -> None:
    """Write ``settings`` to ``out_dir``'s :data:`RESUME_SETTINGS` (atomically), before the job's first output: what :func:`check_resume_settings` compares."""
    from vestim.io.files import write_json

    write_json(Path(out_dir) / RESUME_SETTINGS, settings)


def dask_client(workers: int, scheduler: str | None):
    """A client of a new local cluster of ``workers`` processes, or of the scheduler at ``scheduler``; and the cluster (or None).

    ``workers`` outside 1 .. :func:`max_workers` and an unreachable scheduler are an
    :class:`~vestim.errors.InputError` (one line).  A local cluster listens on the loopback
    interface only, for its own connections (no HTTP server).
    """
    from dask.distributed import Client, LocalCluster

    check_workers(workers, scheduler)
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, scheduler_kwargs={"dashboard_address": CLOSED_HTTP_ADDRESS},
        )  # fmt: skip
        client = Client(cluster)
        try:
            client.run_on_scheduler(_close_scheduler_http_server)
            client.register_plugin(_worker_plugin())
        except BaseException:
            client.close()
            cluster.close()
            raise
        return client, cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError) as error:
        raise InputError(f"cannot reach the dask scheduler at {scheduler} ({error})") from None


__all__ = ["MAX_REMOTE_WORKERS", "MAX_WORKERS_PER_CORE", "RESUME_SETTINGS", "check_resume_settings", "check_workers", "dask_client", "digest", "file_digest", "max_workers", "record_resume_settings"]
