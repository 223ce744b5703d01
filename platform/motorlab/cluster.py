"""Batch work on a Dask cluster: a local one (``--workers N``) or an existing one (``--scheduler ADDR``).

Commands split their work into independent chunks whose results depend
only on their own inputs (each chunk is seeded by its own position), map
them here, and get the results back in submission order, so a run on any
cluster equals the serial run. ``dask.distributed`` is imported only when a
cluster is asked for.

On a cluster without code changes: start a scheduler and workers any way
Dask supports (``dask-jobqueue``'s ``SLURMCluster``/``PBSCluster``,
the Dask Kubernetes operator, or ``dask scheduler`` + ``dask worker`` by
hand) in an environment where this package is installed, and pass the
scheduler's address (``tcp://host:8786``) as ``--scheduler``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from typing import Any, Callable, Iterator, Sequence

from .command_spec import Arg, OneOf
from .errors import BadInput


# ``--workers N | --scheduler ADDR``, in the arguments of a command that maps work here.
OPTIONS = OneOf(
    Arg("--workers", type=int, metavar="N", help="run on a local Dask cluster of N worker processes"),
    Arg("--scheduler", metavar="ADDR", help="run on an existing Dask cluster (scheduler address, e.g. tcp://host:8786)"),
)


@contextlib.contextmanager
def client_for(workers: int | None = None, scheduler: str | None = None, connect_timeout_s: float = 20.0) -> Iterator[Any]:
    """A ``distributed.Client`` for the options, or None for in-process work."""
    if workers is None and scheduler is None:
        yield None
        return
    if workers is not None and not 1 <= workers <= 256:
        raise BadInput(f"--workers {workers}: give a number of worker processes from 1 to 256")
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise BadInput(f"--workers/--scheduler need dask.distributed, which is not installed ({exc}); "
                       "pip install 'dask[distributed]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BadInput(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); "
                           "give the address a running scheduler prints, e.g. tcp://10.0.0.5:8786") from None
        with client:
            yield client
        return
    # Each worker process starts numba's thread pool with its share of the cores, not all of them.
    env = {"NUMBA_NUM_THREADS": str(max((os.cpu_count() or 1) // workers, 1))}
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR, env=env) as cluster, Client(cluster) as client:
        yield client


def threads_per_worker(client: Any) -> int | None:
    """numba threads per chunk: on a local cluster, this machine's cores shared among its workers;
    on an existing cluster (``--scheduler``) None: its workers' own NUMBA_NUM_THREADS (set it in the
    workers' environment, e.g. dask-jobqueue's ``job_script_prologue``), since their cores are not ours to count."""
    if getattr(client, "cluster", None) is None:
        return None
    n = max(len(client.scheduler_info().get("workers", {})), 1)
    return max((os.cpu_count() or 1) // n, 1)


def map_ordered(client: Any, fn: Callable, items: Sequence[Any], *args: Any,
                on_done: Callable[[Any], None] | None = None, **kwargs: Any) -> list[Any]:
    """``[fn(*args, item, **kwargs) for item in items]``, in items' order, on ``client`` (or here if None)."""
    if client is None:
        out = []
        for item in items:
            out.append(fn(*args, item, **kwargs))
            if on_done:
                on_done(item)
        return out
    from distributed import as_completed

    futures = [client.submit(fn, *args, item, pure=False, **kwargs) for item in items]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[Any] = [None] * len(items)
    for fut in as_completed(futures):
        i = index[fut.key]
        results[i] = fut.result()
        if on_done:
            on_done(items[i])
    return results
