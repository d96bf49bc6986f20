"""Recorder and statistics against numpy on known data."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import P_NS

from hil.rt.record import (
    F_DONE,
    F_ENCODE,
    F_MODEL,
    F_RECORD,
    F_RELEASE,
    F_RX,
    F_TICK,
    F_TX,
    F_WAKE,
    METRIC_NAMES,
    TickRecorder,
    metrics_of_rows,
)
from hil.rt.stats import percentile_from_histogram, run_metrics, summarize_ns, worst_ticks_section


def _feed(rec: TickRecorder, wake_ns: np.ndarray, tet_ns: np.ndarray) -> np.ndarray:
    """Record ticks with the given wake-up latency and TET (phases split 1/5 each)."""
    rows = np.zeros((wake_ns.size, rec.row.size), dtype=np.int64)
    for k, (w, t) in enumerate(zip(wake_ns, tet_ns, strict=True)):
        r = 10**9 + k * P_NS
        row = rec.row
        row[:] = 0
        row[F_TICK], row[F_RELEASE], row[F_WAKE] = k, r, r + w
        for i, slot in enumerate((F_RX, F_MODEL, F_ENCODE, F_TX, F_RECORD)):
            row[slot] = r + w + (t * (i + 1)) // 5
        row[F_DONE] = r + w + t
        rows[k] = row
        rec.record(False)
    return rows


@pytest.fixture
def data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(12)
    wake = rng.exponential(20_000, size=5000).astype(np.int64)
    wake[[17, 2500]] = [2_500_000, 3_000_000]  # two overflows of the 2000 us histogram
    tet = (40_000 + rng.normal(0, 5_000, size=5000)).astype(np.int64).clip(0)
    return wake, tet


def test_summary_matches_numpy(data: tuple[np.ndarray, np.ndarray]) -> None:
    wake, _ = data
    s = summarize_ns(wake, np.arange(wake.size) + 7)
    assert s["min"] == pytest.approx(wake.min() / 1000, abs=1e-3)
    assert s["avg"] == pytest.approx(wake.mean() / 1000, abs=1e-3)
    for name, q in (("p50", 50), ("p99", 99), ("p99.9", 99.9)):
        assert s[name] == pytest.approx(np.percentile(wake, q) / 1000, abs=1e-3)
    assert s["max"] == 3000.0 and s["max_tick"] == 2507


def test_empty_summary_has_no_nan() -> None:
    s = summarize_ns(np.array([], dtype=np.int64))
    assert s["count"] == 0 and s["avg"] is None and s["p99"] is None


def test_percentile_from_histogram_matches_numpy_inverted_cdf() -> None:
    rng = np.random.default_rng(3)
    v = rng.integers(0, 300, size=10_001)
    hist = np.bincount(v, minlength=400)
    for q in (1.0, 50.0, 99.0, 99.9):
        assert percentile_from_histogram(hist, 0, q) == np.percentile(v, q, method="inverted_cdf")
    assert percentile_from_histogram(np.zeros(10, dtype=np.int64), 0, 50.0) is None
    # a percentile inside the overflow reads as the range, never inf
    assert percentile_from_histogram(np.array([1, 0, 0], dtype=np.int64), 9, 99.0) == 3.0


def test_recorder_histograms_and_streaming(data: tuple[np.ndarray, np.ndarray]) -> None:
    wake, tet = data
    rec = TickRecorder(P_NS, ring_ticks=10_000, startup_ticks=0, histogram_range_us=2000,
                       overflow_ticks_kept=1, worst_ticks=3)
    rec.warm_up()
    rows = _feed(rec, wake, tet)
    expected, _ = np.histogram(wake // 1000, bins=np.arange(2001))
    np.testing.assert_array_equal(rec.hist_wake, expected)
    exp_tet, _ = np.histogram(tet // 1000, bins=np.arange(2001))
    np.testing.assert_array_equal(rec.hist_tet, exp_tet)
    assert rec.acc[37] == 2 and list(rec.ovf_wake) == [17]  # bounded: 1 kept of 2
    metrics, complete = run_metrics(rec)
    assert complete
    m = metrics_of_rows(rows, P_NS)
    for i, name in enumerate(METRIC_NAMES):
        assert metrics[name]["max"] == pytest.approx(m[:, i].max() / 1000, abs=1e-3), name
        assert metrics[name]["avg"] == pytest.approx(m[:, i].mean() / 1000, abs=1e-3), name
        assert metrics[name]["p99"] == pytest.approx(np.percentile(m[:, i], 99) / 1000, abs=1e-3)
    np.testing.assert_array_equal(m[:, 3], wake + tet - P_NS)  # lateness
    np.testing.assert_array_equal(m[:, 4:].sum(axis=1), tet)  # the phases add up to TET
    worst = worst_ticks_section(rec)
    resp = wake + tet
    assert [w["tick"] for w in worst] == list(np.argsort(-resp, kind="stable")[:3])


def test_ring_rollover_keeps_order_and_whole_run_stats(
        data: tuple[np.ndarray, np.ndarray]) -> None:
    wake, tet = data
    rec = TickRecorder(P_NS, ring_ticks=1000, startup_ticks=0)
    rec.warm_up()
    _feed(rec, wake, tet)
    rows = rec.rows()
    np.testing.assert_array_equal(rows[:, F_TICK], np.arange(4000, 5000))
    metrics, complete = run_metrics(rec)
    assert not complete
    assert metrics["wakeup_latency"]["max"] == 3000.0  # streamed over all 5000 ticks
    assert metrics["wakeup_latency"]["max_tick"] == 2500
    assert metrics["wakeup_latency"]["p50"] == np.percentile(wake // 1000, 50,
                                                            method="inverted_cdf")


def test_stale_phase_stamp_reads_as_zero_phase() -> None:
    row = np.zeros((1, 12), dtype=np.int64)
    row[0, F_RELEASE], row[0, F_WAKE], row[0, F_DONE] = 1000, 1500, 9500
    row[0, F_RX] = 3000
    row[0, F_MODEL] = 5  # stale: from a previous tick
    row[0, F_ENCODE], row[0, F_TX], row[0, F_RECORD] = 6000, 7000, 9000
    m = metrics_of_rows(row, 500)[0]
    np.testing.assert_array_equal(m, [500, 8000, 8500, 8000, 1500, 0, 3000, 1000, 2000])
