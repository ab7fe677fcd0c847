"""The Dask client of a command: a running scheduler (``--scheduler``), local worker processes
(``--workers N``, the default 2) or none (``--workers 0``: serial in this process)."""
from __future__ import annotations

import contextlib

from gear_dynamics.errors import ConfigError


@contextlib.contextmanager
def dask_client(command: str, scheduler: str | None, workers: int):
    """Yield (client or None, a description of where the work runs); closes what it opened."""
    if workers < 0:
        raise ConfigError(command, "--workers", workers, "an integer >= 0")
    cluster = client = None
    try:
        if scheduler:
            from distributed import Client
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError) as exc:
                raise ConfigError(command, "--scheduler", scheduler, f"a reachable Dask scheduler ({exc})") \
                    from None
        elif workers > 0:
            from distributed import Client

            from gear_dynamics.analysis.sweep import local_cluster
            cluster = local_cluster(workers)
            client = Client(cluster)
        yield client, (f"scheduler {scheduler}" if scheduler else
                       f"{workers} local worker processes" if workers else "serial")
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
