"""Fan independent jobs out to the machine's cores: one small executor for every batch feature.

:func:`run_parallel` runs ``fn(item)`` for each item in worker processes
(:class:`concurrent.futures.ProcessPoolExecutor` on a ``forkserver`` context, so workers do not
inherit the parent's threads or open buses), with a tqdm progress bar on stderr, and returns the
results in input order. A job's exception becomes ``on_error(item, exc)`` for that item; the other
jobs go on. ``warm_up`` runs once in the parent before the fan-out: the numba kernels compile there
and land in the on-disk cache, so the workers load them instead of each compiling them.

Two back ends behind the one function: ``backend="process"`` (the default, above) and
``backend="dask"`` (:func:`run_dask`): Dask distributed, either a ``LocalCluster`` of
``workers`` single-threaded worker processes started here, or an existing cluster at
``scheduler`` (``tcp://host:8786``). Dask jobs go in batches of ``batch_size`` items per task,
since a task costs far more than a short item; a batch's items still fail one by one. The
``dask[distributed]`` package is the optional ``sweep`` extra.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


def default_workers() -> int:
    """The cores this process may run on (``os.sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _progress(total: int, desc: str, enabled: bool) -> object | None:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # the plot extra is optional: no bar then
        return None
    return tqdm(total=total, desc=desc, unit="job", file=sys.stderr, leave=False)


def run_parallel(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    on_error: Callable[[T, BaseException], R],
    workers: int | None = None,
    warm_up: Callable[[], object] | None = None,
    desc: str = "jobs",
    progress: bool = True,
    preload: Sequence[str] = (),
    backend: str = "process",
    scheduler: str | None = None,
    batch_size: int | None = None,
    env: dict[str, str] | None = None,
) -> list[R]:
    """``[fn(item) for item in items]`` on ``workers`` processes, in input order.

    :param fn: a module-level (picklable) function.
    :param on_error: the result of an item whose job raised (or whose worker died).
    :param workers: processes (default: the cores); 1 runs everything in this process.
    :param warm_up: called once here before the fan-out (JIT compile, caches).
    :param preload: modules the fork server imports once, so each worker starts with them.
    :param backend: ``process`` (ProcessPoolExecutor) or ``dask`` (see :func:`run_dask`; the
        ``scheduler``, ``batch_size`` and ``env`` arguments are for it).
    :raises ValueError: an unknown back end.
    :raises ImportError: ``dask`` without dask distributed installed (the message says how).
    """
    n = len(items)
    if n == 0:
        return []
    if backend == "dask":
        return run_dask(fn, items, on_error=on_error, workers=workers, scheduler=scheduler,
                        warm_up=warm_up, batch_size=batch_size, desc=desc, progress=progress, env=env)
    if backend != "process":
        raise ValueError(f"parallel back end {backend!r} unknown; expected process or dask")
    workers = min(workers or default_workers(), n)
    if warm_up is not None:
        warm_up()
    bar = _progress(n, desc, progress)
    results: list[R | None] = [None] * n
    try:
        if workers <= 1:
            for i, item in enumerate(items):
                try:
                    results[i] = fn(item)
                except Exception as err:  # the job's failure is its result
                    results[i] = on_error(item, err)
                if bar is not None:
                    bar.update(1)  # type: ignore[attr-defined]
        else:
            ctx = multiprocessing.get_context("forkserver")
            if preload:
                ctx.set_forkserver_preload(list(preload))
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures: dict[Future[R], int] = {pool.submit(fn, item): i for i, item in enumerate(items)}
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        results[i] = fut.result()
                    except Exception as err:  # includes BrokenProcessPool: a worker died
                        results[i] = on_error(items[i], err)
                    if bar is not None:
                        bar.update(1)  # type: ignore[attr-defined]
    finally:
        if bar is not None:
            bar.close()  # type: ignore[attr-defined]
    return results  # type: ignore[return-value]


#: tasks per worker when no batch size is given: small batches keep the tail short (the last
#: worker to finish idles the others for at most one batch), while a task's own cost (~1 ms of
#: scheduling and pickling) stays far below a batch of sweep cases (0.2-0.3 s each)
TASKS_PER_WORKER = 16

#: Dask configuration of our LocalCluster's workers (the nannies hand it to each worker process,
#: over the parent's): the statistical profiler samples every worker thread's stack every 10 ms
#: for a dashboard we do not start; off, it costs no CPU
_LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def _dask_client(workers: int, scheduler: str | None, env: dict[str, str] | None) -> tuple[Any, Any]:
    """``(client, cluster or None)``: a client of ``scheduler``, or of a new LocalCluster."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise ImportError("the Dask back end needs dask distributed: pip install 'hil[sweep]' "
                          "(or pip install 'dask[distributed]')") from err
    if scheduler is not None:
        return Client(scheduler), None
    import logging

    # env: the nannies start each worker process with these variables (e.g. NUMBA_CACHE_DIR)
    import dask.config

    with dask.config.set(_LOCAL_WORKER_CONFIG):  # the nannies copy the configuration they start in
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               env=dict(env or {}))
    return Client(cluster), cluster


def _run_items(fn: Callable[[T], R], batch: Sequence[T]) -> list[tuple[bool, Any]]:
    """One Dask task: ``fn`` over a batch, each item's exception kept as its outcome."""
    out: list[tuple[bool, Any]] = []
    for item in batch:
        try:
            out.append((True, fn(item)))
        except Exception as err:
            out.append((False, err))
    return out


def run_dask(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    on_error: Callable[[T, BaseException], R],
    workers: int | None = None,
    scheduler: str | None = None,
    warm_up: Callable[[], object] | None = None,
    batch_size: int | None = None,
    desc: str = "jobs",
    progress: bool = True,
    env: dict[str, str] | None = None,
    on_client: Callable[[Any], object] | None = None,
) -> list[R]:
    """``[fn(item) for item in items]`` on Dask distributed workers, in input order.

    :param fn: a picklable callable (module-level function or a ``functools.partial`` of one).
    :param on_error: the result of an item whose ``fn`` raised, or of every item of a task that
        failed as a whole (a worker died, a result would not pickle).
    :param workers: worker processes of the LocalCluster (default: the cores); ignored with
        ``scheduler``.
    :param scheduler: the address of a running scheduler (``dask scheduler``); its workers must
        have the same hil installed.
    :param warm_up: called once here before any worker starts.
    :param batch_size: items per task (default: enough for about :data:`TASKS_PER_WORKER` tasks
        per worker).
    :param env: environment of the LocalCluster's worker processes (added to this one's).
    :param on_client: called with the client after the last result, before it closes
        (e.g. ``client.run(...)`` to collect per-worker figures).
    :raises ImportError: dask distributed is not installed.
    """
    n = len(items)
    if n == 0:
        return []
    workers = min(workers or default_workers(), n)
    if warm_up is not None:
        warm_up()  # before the cluster exists: its workers find the compiled kernels on disk
    client, cluster = _dask_client(workers, scheduler, env)
    results: list[R | None] = [None] * n
    bar = _progress(n, desc, progress)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})) or workers)
        size = batch_size or max(1, -(-n // (TASKS_PER_WORKER * n_workers)))
        starts = list(range(0, n, size))
        futures = {client.submit(_run_items, fn, list(items[i:i + size]), pure=False): i for i in starts}
        from distributed import as_completed as dask_completed

        for fut in dask_completed(futures):
            i0 = futures[fut]
            batch = items[i0:i0 + size]
            try:
                outcomes = fut.result()
            except Exception as err:  # the task as a whole: every item of it failed
                outcomes = [(False, err)] * len(batch)
            for k, (ok, value) in enumerate(outcomes):
                results[i0 + k] = value if ok else on_error(batch[k], value)
            if bar is not None:
                bar.update(len(batch))  # type: ignore[attr-defined]
        if on_client is not None:
            on_client(client)
    finally:
        if bar is not None:
            bar.close()  # type: ignore[attr-defined]
        client.close()
        if cluster is not None:
            cluster.close()
    return results  # type: ignore[return-value]
