"""The Dask back end of :mod:`hil.parallel`: input order, per-item errors inside a batch, env."""

from __future__ import annotations

import math

import pytest

from hil.parallel import run_parallel


def test_dask_backend_order_errors_batches() -> None:
    pytest.importorskip("distributed", reason="dask distributed is in the test extra")
    items = [4.0, -1.0, 9.0, 16.0, -4.0, 25.0, 36.0]
    # math.sqrt is importable on any worker; a negative item raises ValueError in its batch
    out = run_parallel(math.sqrt, items, on_error=lambda item, err: f"{item}: {type(err).__name__}",
                       workers=2, backend="dask", batch_size=3, progress=False)
    assert out == [2.0, "-1.0: ValueError", 3.0, 4.0, "-4.0: ValueError", 5.0, 6.0]


def test_unknown_backend() -> None:
    with pytest.raises(ValueError, match="parallel back end 'mpi' unknown; expected process or dask"):
        run_parallel(abs, [1], on_error=lambda i, e: None, backend="mpi")


def test_local_cluster_workers_run_without_the_profiler() -> None:
    pytest.importorskip("distributed", reason="dask distributed is in the test extra")
    import dask.config

    # dask.config.get is importable on any worker: it reads the worker's own configuration
    out = run_parallel(dask.config.get, ["distributed.worker.profile.enabled"],
                       on_error=lambda item, err: repr(err), workers=1, backend="dask",
                       progress=False)
    assert out == [False]
