"""The Dask cluster of a campaign (:mod:`diablo_drake.analysis.montecarlo`): a
``LocalCluster`` of worker processes, or an existing scheduler's (``--scheduler``), whose
handshake, first worker and every later wait for a worker are bounded by one timeout
(``--connect-timeout``), so that no campaign waits for ever."""

from __future__ import annotations

import contextlib
import os
import time


class CampaignLostError(RuntimeError):
    """The cluster went away in the middle of a campaign (the scheduler died, the connection
    was lost): the runs not done yet have no row."""


def connect(workers: int | None, scheduler: str | None, connect_timeout_s: float = 30.0):
    """``(client, cluster)``: a client of ``scheduler`` once it has answered Dask's handshake
    and has a worker (cluster None), each within ``connect_timeout_s``, else ConfigError;
    without ``scheduler``, a new ``LocalCluster`` of ``workers`` processes and its client."""
    import dask
    from dask.distributed import Client, LocalCluster

    from diablo_drake.yaml_io import ConfigError

    if scheduler:
        handshake(scheduler, connect_timeout_s)
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except OSError as err:  # TimeoutError too
            raise ConfigError(f"--scheduler={scheduler}: no scheduler answered within "
                              f"{connect_timeout_s:g} s (--connect-timeout): {err}") from None
        try:
            client.wait_for_workers(1, timeout=connect_timeout_s)
        except (OSError, TimeoutError):
            client.close()
            raise ConfigError(f"--scheduler={scheduler}: no worker joined within "
                              f"{connect_timeout_s:g} s (--connect-timeout)") from None
        return client, None
    # A run whose worker dies is tried on one more worker, then it is a row with its error.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        # One single-threaded process per core: the runs are Python- and plant-step bound.
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, processes=True,
                               threads_per_worker=1, dashboard_address=None)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def handshake(scheduler: str, timeout_s: float) -> None:
    """Dask's handshake with ``scheduler`` and its identity, all within ``timeout_s``; else
    ConfigError. ``Client(timeout=)`` bounds the connection only: a server that accepts and
    never answers (not Dask) would hold it for ever."""
    import asyncio

    from distributed.comm import connect as open_comm

    from diablo_drake.yaml_io import ConfigError

    async def identity():
        comm = await open_comm(scheduler, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), timeout_s))
    except (OSError, TimeoutError) as err:
        raise ConfigError(f"--scheduler={scheduler}: no scheduler answered within "
                          f"{timeout_s:g} s (--connect-timeout): {err or type(err).__name__}"
                          ) from None
    except Exception as err:  # the address's form, or a server speaking something else
        raise ConfigError(f"--scheduler={scheduler}: not a Dask scheduler "
                          f"({type(err).__name__}: {err})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise ConfigError(f"--scheduler={scheduler}: answers, but not as a Dask scheduler")


def results(completed, client, no_worker_s: float, where: str):
    """``(future, result)`` of ``completed`` (an ``as_completed``) as they come; raises
    :class:`CampaignLostError` once the cluster has had no worker for ``no_worker_s`` (every
    worker left, the scheduler stayed: its runs would wait for ever)."""
    alone_since, checked = None, 0.0
    while not completed.is_empty():
        if completed.has_ready():
            yield from completed.next_batch(block=False)
            continue
        now = time.monotonic()
        if now - checked >= 1.0:
            checked = now
            try:
                workers = len(client.nthreads())
            except Exception:  # the scheduler gone: its futures come back cancelled
                workers = 0
            alone_since = None if workers else alone_since or now
            if alone_since is not None and now - alone_since > no_worker_s:
                raise CampaignLostError(f"no worker in the cluster ({where}) for "
                                        f"{no_worker_s:g} s (--connect-timeout) with "
                                        f"{completed.count()} runs to go")
        time.sleep(0.02)


def close(client, cluster) -> None:
    """The client, and the local cluster with its worker processes, shut down (a failure to
    is not the campaign's)."""
    for closing in (lambda: client.close(timeout=10),
                    lambda: cluster is not None and cluster.close(timeout=20)):
        with contextlib.suppress(Exception):  # already on the way out
            closing()
