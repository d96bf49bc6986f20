"""Table interpolation against numpy / a slow reference, and the time-stamped delay lines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.engine.delay import (
    RING_COUNT,
    crank_delay_s,
    ring_begin,
    ring_capacity,
    ring_fill,
    ring_locate,
    ring_read,
    ring_reset,
)
from hil.engine.tables import interp1, interp1_py, interp2


def test_interp1_matches_np_interp_including_clamping() -> None:
    rng = np.random.default_rng(1)
    xp = np.cumsum(rng.uniform(0.1, 2.0, 12))
    fp = rng.normal(size=12)
    xq = rng.uniform(xp[0] - 3.0, xp[-1] + 3.0, 500)
    got = np.array([interp1(xp, fp, x) for x in xq])
    np.testing.assert_allclose(got, np.interp(xq, xp, fp), rtol=0, atol=1e-12)
    assert interp1(xp, fp, xp[0] - 100.0) == fp[0]
    assert interp1(xp, fp, xp[-1] + 100.0) == fp[-1]
    # the Python twin for set-up values gives the very same numbers
    assert [interp1_py(xp, fp, x) for x in xq[:100]] == list(got[:100])
    assert interp1_py(xp[:1], fp[:1], 3.0) == interp1(xp[:1], fp[:1], 3.0)


def _slow_bilinear(xp, yp, zp, x, y):  # type: ignore[no-untyped-def]
    """Reference: interpolate each row in y with np.interp, then across rows in x."""
    col = np.array([np.interp(y, yp, row) for row in zp])
    return float(np.interp(x, xp, col))


def test_interp2_matches_slow_reference() -> None:
    rng = np.random.default_rng(2)
    xp = np.cumsum(rng.uniform(100.0, 800.0, 9))
    yp = np.cumsum(rng.uniform(2.0, 15.0, 7))
    zp = np.ascontiguousarray(rng.normal(size=(9, 7)))
    for _ in range(300):
        x = rng.uniform(xp[0] - 500.0, xp[-1] + 500.0)
        y = rng.uniform(yp[0] - 20.0, yp[-1] + 20.0)
        assert interp2(xp, yp, zp, x, y) == pytest.approx(_slow_bilinear(xp, yp, zp, x, y),
                                                          abs=1e-12)
    # exact at the nodes
    assert interp2(xp, yp, zp, xp[3], yp[4]) == pytest.approx(zp[3, 4], abs=1e-14)


def _ring(cap: int, nch: int = 2) -> tuple[np.ndarray, np.ndarray]:
    hist = np.zeros((cap, 1 + nch))
    meta = np.zeros(4)  # ring indices at offset 1, to check the offset is honoured
    ring_reset(hist, meta, 1)
    return hist, meta


def test_ring_read_interpolates_a_ramp_exactly_with_variable_step() -> None:
    hist, meta = _ring(64)
    rng = np.random.default_rng(3)
    t = 0.0
    for _ in range(200):  # wraps the ring several times; the step size changes every sample
        row = ring_begin(hist, meta, 1, t)
        hist[row, 1] = 3.0 * t + 1.0
        hist[row, 2] = -t
        t += rng.uniform(0.5e-3, 2e-3)
    t_new = hist[int(meta[1]), 0]
    for tau in (0.0, 0.7e-3, 5.3e-3, 20.1e-3, 40e-3):
        assert ring_read(hist, meta, 1, 0, tau, 1e-3) == pytest.approx(
            3.0 * (t_new - tau) + 1.0, abs=1e-12
        )
        # a wrong step hint only costs search iterations
        assert ring_read(hist, meta, 1, 1, tau, 1e-4) == pytest.approx(-(t_new - tau), abs=1e-12)
    assert meta[0] == 0.0 and meta[3] == 0.0


def test_ring_read_clamps_to_the_oldest_sample() -> None:
    hist, meta = _ring(8, 1)
    for k in range(20):
        row = ring_begin(hist, meta, 1, k * 0.01)
        hist[row, 1] = float(k)
    assert meta[1 + RING_COUNT] == 8
    assert ring_read(hist, meta, 1, 0, 10.0, 0.01) == 12.0  # oldest of k = 12..19
    assert ring_read(hist, meta, 1, 0, math.inf, 0.01) == 12.0
    assert ring_read(hist, meta, 1, 0, 0.0, 0.01) == 19.0


def test_ring_locate_gives_every_channel_at_one_delay_as_ring_read_does() -> None:
    # the step searches the ring once per delay and interpolates each channel read at it
    hist, meta = _ring(8, 2)
    for k in range(20):
        row = ring_begin(hist, meta, 1, k * 0.01)
        hist[row, 1] = float(k)
        hist[row, 2] = -2.0 * k
    for tau in (0.0, -1.0, math.nan, 0.004, 0.0153, 0.07, 10.0):
        i, j, w = ring_locate(hist, meta, 1, tau, 0.01)
        for c in (0, 1):
            got = hist[i, 1 + c] + w * (hist[j, 1 + c] - hist[i, 1 + c])
            assert got == ring_read(hist, meta, 1, c, tau, 0.01)
    assert ring_locate(hist, meta, 1, 10.0, 0.01)[2] == 0.0  # clamped: one row, no weight
    assert ring_read(hist, meta, 1, 1, 0.0153, 0.01) == pytest.approx(-2.0 * (19 - 1.53))


def test_ring_begin_reuses_a_sample_at_the_same_time_and_fill_is_constant() -> None:
    hist, meta = _ring(16, 2)
    ring_fill(hist, meta, 1, 1.0, 1e-3, np.array([2.0, 5.0]))
    assert hist[int(meta[1]), 0] == 1.0
    assert ring_read(hist, meta, 1, 1, 0.0123, 1e-3) == 5.0
    r1 = ring_begin(hist, meta, 1, 1.0)
    assert r1 == int(meta[1]) and meta[1 + RING_COUNT] == 16


def test_capacity_and_crank_delay_scaling() -> None:
    assert ring_capacity(0.1, 5e-4) == 203
    with pytest.raises(ValueError, match="dt_s"):
        ring_capacity(0.1, 0.0)
    # invariant 7: dT2 = 4 pi / w exactly, crank-angle delays scale as 1 / w
    assert crank_delay_s(720.0, 100.0) == pytest.approx(4.0 * math.pi / 100.0, rel=1e-15)
    assert crank_delay_s(540.0, 50.0) == pytest.approx(2.0 * crank_delay_s(540.0, 100.0))


def test_packed_lookups_match_the_array_versions() -> None:
    from hil.engine.tables import lookup1, lookup2

    rng = np.random.default_rng(4)
    xp = np.cumsum(rng.uniform(0.1, 2.0, 9))
    fp = rng.normal(size=9)
    yp = np.cumsum(rng.uniform(1.0, 3.0, 5))
    zp = np.ascontiguousarray(rng.normal(size=(9, 5)))
    pad = np.array([7.0, 7.0, 7.0])
    tab = np.concatenate([pad, xp, fp, xp, yp, zp.ravel(), pad])
    for x in rng.uniform(xp[0] - 2.0, xp[-1] + 2.0, 100):
        assert lookup1(tab, 3, 9, x) == interp1(xp, fp, x)
        y = rng.uniform(yp[0] - 2.0, yp[-1] + 2.0)
        assert lookup2(tab, 21, 9, 5, x, y) == pytest.approx(interp2(xp, yp, zp, x, y),
                                                             abs=1e-14)
