"""Fixtures of the hil.can tests: the numba cache beside the other tests' (the layout kernel), a
fresh hil_shm channel name per test, and no hil_shm segment may leak.

Like python-can's own conftest asserting that no virtual channel outlives a test: a test that
leaves a ``/dev/shm/hil_shm.<its channel>*`` segment or a ``/dev/shm/hil_shm_wake.<its channel>*``
wake FIFO behind (a bus not shut down, a child not cleaned up) fails. Only the test's own names
are checked: other runs share ``/dev/shm``.
"""

from __future__ import annotations

import os
import sys
import uuid
from collections.abc import Iterator

import pytest

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", "..",
                                                      ".numba_cache"))

#: hil_shm lives in /dev/shm: its tests run on Linux only (the layout and E2E tests everywhere)
LINUX = sys.platform.startswith("linux")


def pytest_ignore_collect(collection_path: os.PathLike[str], config: pytest.Config) -> bool:
    """Leave out the hil_shm test modules where there is no ``/dev/shm``."""
    return not LINUX and os.path.basename(str(collection_path)).startswith("test_shm")


@pytest.fixture
def channel() -> Iterator[str]:
    """A channel name no other test uses; the test fails if it leaves a segment of that name
    (or ``name-suffix``) behind."""
    from hil.can.shm_pipe import list_fifos
    from hil.can.shm_segment import SHM_DIR, list_channels, segment_path

    name = f"t-{uuid.uuid4().hex[:16]}"
    yield name

    def ours(ch: str) -> bool:
        return ch == name or ch.startswith(name + "-")

    leaked = [ch for ch in list_channels() if ours(ch)]
    for ch in leaked:
        segment_path(ch).unlink(missing_ok=True)
    fifos = [path for ch, _ns, _node, path in list_fifos(SHM_DIR) if ours(ch)]
    for path in fifos:
        path.unlink(missing_ok=True)
    if leaked or fifos:
        pytest.fail(f"hil_shm segments leaked by this test: {leaked}, wake FIFOs: "
                    f"{[p.name for p in fifos]}")


@pytest.fixture(params=["lock-free", "flock"])
def writers(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run a hil_shm test with each kind of writers: the compiled lock-free ring (skipped where it
    is not built) and the pure-Python flock fallback (``HIL_SHM_LOCK_FREE=0``, inherited by child
    processes). Segments the test creates get that kind."""
    from hil.can.shm_segment import HELPER_ENV, helper_status, lock_free_helper

    if request.param == "flock":
        monkeypatch.setenv(HELPER_ENV, "0")
    elif lock_free_helper() is None:
        pytest.skip(f"no lock-free ring here: {helper_status()}")
    return str(request.param)
