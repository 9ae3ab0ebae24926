"""The dask.distributed client of the jobs that spread work over processes (`vestim sweep`, a fleet of logs)."""

from __future__ import annotations

from vestim.errors import InputError


def dask_client(workers: int, scheduler: str | None):
    """A client of a new local cluster of ``workers`` processes, or of the scheduler at ``scheduler``; and the cluster (or None).

    An unreachable scheduler is an :class:`~vestim.errors.InputError` (one line).
    """
    from dask.distributed import Client, LocalCluster

    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError) as error:
        raise InputError(f"cannot reach the dask scheduler at {scheduler} ({error})") from None


__all__ = ["dask_client"]
