"""Many independent runs (replays of a fleet's logs, simulated trials) on one process, on N
processes, or on a Dask cluster: the same function, the same answers, results in input order.

``run_all(task, items, jobs=N)`` maps ``task`` over ``items`` in this process (N = 1) or on a
pool of N spawned processes; ``scheduler="tcp://HOST:PORT"`` sends them to a Dask cluster
instead (the optional extra ``tropha[dask]``, distributed), and ``scheduler="local:N"`` starts
a ``LocalCluster`` of N worker processes for the run. ``task`` must be a module-level function
(it is pickled to the workers), and its results small. Ctrl-C cancels what has not started and
raises KeyboardInterrupt with the results so far in ``FleetInterrupted.done``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from tropha_cli.errors import InputError


class FleetInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a fleet run: ``done`` maps an item's index to its result."""

    def __init__(self, done: dict[int, Any]) -> None:
        super().__init__()
        self.done = done


def run_all(
    task: Callable[..., Any],
    items: Sequence[Any],
    *,
    args: tuple[Any, ...] = (),
    jobs: int | None = None,
    scheduler: str | None = None,
    on_result: Callable[[Any], None] | None = None,
) -> list[Any]:
    """``[task(item, *args) for item in items]``, on the processes or cluster asked for."""
    if scheduler is not None:
        return _on_dask(task, items, args, scheduler, on_result)
    workers = min(jobs or os.cpu_count() or 1, max(len(items), 1))
    if workers <= 1:
        out = []
        for item in items:
            out.append(task(item, *args))
            if on_result is not None:
                on_result(out[-1])
        return out
    return _on_processes(task, items, args, workers, on_result)


def _on_processes(task, items, args, workers, on_result) -> list[Any]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # fork would share the parent's OpenCV threads and state; spawn starts clean workers.
    context = multiprocessing.get_context("spawn")
    done: dict[int, Any] = {}
    pool = ProcessPoolExecutor(workers, mp_context=context)
    try:
        futures = [pool.submit(task, item, *args) for item in items]
        for index, future in enumerate(futures):
            done[index] = future.result()
            if on_result is not None:
                on_result(done[index])
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        raise FleetInterrupted(done) from None
    pool.shutdown()
    return [done[i] for i in range(len(items))]


def dask_client(scheduler: str) -> Any:
    """A distributed Client for ``tcp://HOST:PORT`` or ``local:N`` (a LocalCluster of N worker
    processes); InputError naming the option when distributed is missing or the address is bad."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError(
            "--scheduler needs Dask's distributed, which is not installed",
            hint="pip install 'tropha[dask]' (or .venv/bin/pip install distributed)",
        ) from None
    if scheduler.startswith("local:"):
        try:
            workers = int(scheduler.split(":", 1)[1])
        except ValueError:
            workers = 0
        if workers < 1:
            raise InputError(
                f"--scheduler {scheduler!r}: local:N needs a number of workers",
                hint="e.g. --scheduler local:2",
            )
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        return Client(cluster)
    if not scheduler.startswith(("tcp://", "tls://")):
        raise InputError(
            f"--scheduler {scheduler!r} is not a scheduler address",
            hint="give tcp://HOST:PORT (dask scheduler's own address) or local:N",
        )
    try:
        return Client(scheduler, timeout=10)
    except OSError as err:
        raise InputError(
            f"--scheduler {scheduler}: no Dask scheduler answers there ({err})",
            hint="start one with 'dask scheduler' and workers with 'dask worker ADDRESS'",
        ) from None


def _on_dask(task, items, args, scheduler, on_result) -> list[Any]:
    from distributed import as_completed

    client = dask_client(scheduler)
    done: dict[int, Any] = {}
    futures = []
    try:
        futures = [client.submit(task, item, *args, pure=False) for item in items]
        index = {future.key: i for i, future in enumerate(futures)}
        for future in as_completed(futures):
            done[index[future.key]] = future.result()
            if on_result is not None:
                on_result(done[index[future.key]])
    except KeyboardInterrupt:
        client.cancel(futures)
        raise FleetInterrupted(done) from None
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()
    return [done[i] for i in range(len(items))]
