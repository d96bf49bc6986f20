"""Statistics of a run, computed after it: cyclictest's min/avg/max plus percentiles and max tick.

Inputs are the recorder's arrays (:mod:`hil.rt.record`). Percentiles come from the per-tick ring
when it holds the whole window; when the ring has rolled over, wake-up latency and TET
percentiles come from their whole-run 1 us histograms (:func:`percentile_from_histogram`) and the
other metrics' percentiles from the rows still in the ring (the report says which).
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

from hil.rt.record import (
    A_COUNT,
    A_MAX,
    A_MAXTICK,
    A_MIN,
    A_NOVF_TET,
    A_NOVF_WAKE,
    A_OVF_TET,
    A_OVF_WAKE,
    A_SUM,
    F_TICK,
    METRIC_NAMES,
    N_METRICS,
    PHASE_NAMES,
    TickRecorder,
    metrics_of_rows,
)

#: the percentiles reported, as (name, q in percent)
PERCENTILES: Final = (("p50", 50.0), ("p99", 99.0), ("p99.9", 99.9))


def _us(ns: float) -> float:
    return round(float(ns) / 1000.0, 3)


def summarize_ns(values_ns: np.ndarray, ticks: np.ndarray | None = None) -> dict[str, Any]:
    """min/avg/p50/p99/p99.9/max (us) and the tick of the max, of one metric's values in ns.

    Percentiles use numpy's default (linear) method. An empty input gives ``None`` values and
    ``count`` 0, never NaN.
    """
    v = np.asarray(values_ns, dtype=np.int64)
    out: dict[str, Any] = {"count": int(v.size)}
    if v.size == 0:
        out.update({"min": None, "avg": None, **{n: None for n, _ in PERCENTILES},
                    "max": None, "max_tick": None})
        return out
    sum_ns = int(v.sum())
    i_max = int(np.argmax(v))
    pct = np.percentile(v, [q for _, q in PERCENTILES])
    out["min"] = _us(v.min())
    out["avg"] = _us(sum_ns / v.size)
    for (name, _), p in zip(PERCENTILES, pct, strict=True):
        out[name] = _us(p)
    out["max"] = _us(v[i_max])
    out["max_tick"] = int(ticks[i_max]) if ticks is not None else i_max
    return out


def percentile_from_histogram(hist: np.ndarray, overflow: int, q: float) -> float | None:
    """The q-th percentile (us) of values binned in 1 us bins (cyclictest ``-h`` style).

    Returns the smallest bin ``b`` with at least ``q`` % of all samples at or below it (numpy's
    ``inverted_cdf`` on the bin values); ``inf`` is never returned: a percentile that falls in
    the overflow is reported as the histogram range. ``None`` when there are no samples.
    """
    h = np.asarray(hist, dtype=np.int64)
    total = int(h.sum()) + int(overflow)
    if total == 0:
        return None
    need = q / 100.0 * total
    cum = np.cumsum(h)
    idx = int(np.searchsorted(cum, need - 1e-9, side="left"))
    return float(min(idx, h.size))


def streaming_metric(recorder: TickRecorder, m: int) -> dict[str, Any]:
    """min/avg/max/max_tick (us) of metric ``m`` over the whole steady-state window (streamed)."""
    acc = recorder.acc
    count = int(acc[A_COUNT])
    if count == 0:
        return {"count": 0, "min": None, "avg": None, "max": None, "max_tick": None}
    b = 4 * m
    return {
        "count": count,
        "min": _us(acc[b + A_MIN]),
        "avg": _us(int(acc[b + A_SUM]) / count),
        "max": _us(acc[b + A_MAX]),
        "max_tick": int(acc[b + A_MAXTICK]),
    }


def window_metrics(rows: np.ndarray, period_ns: int) -> dict[str, dict[str, Any]]:
    """Every metric of :data:`METRIC_NAMES` summarised over ``rows`` (int64 tick rows)."""
    m = metrics_of_rows(rows, period_ns)
    ticks = rows[:, F_TICK]
    return {name: summarize_ns(m[:, i], ticks) for i, name in enumerate(METRIC_NAMES)}


def run_metrics(recorder: TickRecorder) -> tuple[dict[str, dict[str, Any]], bool]:
    """The steady-state metrics; returns ``(metrics_us, ring_complete)``.

    min/avg/max/max_tick always cover the whole window (streamed). Percentiles come from the
    ring; when it rolled over, wake-up latency and TET percentiles come from the histograms.
    """
    rows = recorder.rows()
    complete = recorder.count <= recorder.ring.shape[0]
    metrics = window_metrics(rows, recorder.period_ns)
    for i, name in enumerate(METRIC_NAMES):
        metrics[name].update(streaming_metric(recorder, i))
    if not complete:
        acc = recorder.acc
        for name, hist, a_ovf in (("wakeup_latency", recorder.hist_wake, A_OVF_WAKE),
                                  ("TET", recorder.hist_tet, A_OVF_TET)):
            for pname, q in PERCENTILES:
                metrics[name][pname] = percentile_from_histogram(hist, int(acc[a_ovf]), q)
    return metrics, complete


def load_metrics(metrics: dict[str, dict[str, Any]], period_ns: int) -> dict[str, float | None]:
    """Load TET/P: ``{"avg": ..., "p99": ...}`` (fractions of the period)."""
    tet = metrics["TET"]
    p_us = period_ns / 1000.0
    return {
        key: (round(tet[key] / p_us, 5) if tet.get(key) is not None else None)
        for key in ("avg", "p99")
    }


def histogram_section(recorder: TickRecorder) -> dict[str, Any]:
    """The ``histograms`` report section: non-zero 1 us bins, overflows and overflow ticks."""
    acc = recorder.acc
    out: dict[str, Any] = {}
    for name, hist, ovf_ticks, a_ovf, a_n in (
        ("wakeup_latency", recorder.hist_wake, recorder.ovf_wake, A_OVF_WAKE, A_NOVF_WAKE),
        ("TET", recorder.hist_tet, recorder.ovf_tet, A_OVF_TET, A_NOVF_TET),
    ):
        nz = np.flatnonzero(hist)
        n_ovf = int(acc[a_ovf])
        n_kept = int(acc[a_n])
        out[name] = {
            "bin_us": 1,
            "range_us": int(hist.size),
            "bins": [[int(b), int(hist[b])] for b in nz],
            "overflows": n_ovf,
            "overflow_ticks": [int(t) for t in ovf_ticks[:n_kept]],
            "overflow_ticks_not_kept": n_ovf - n_kept,
        }
    return out


def worst_ticks_section(recorder: TickRecorder) -> list[dict[str, Any]]:
    """The worst-K ticks (largest response time first) with every phase time, in us."""
    rows = recorder.worst_rows()
    if rows.shape[0] == 0:
        return []
    m = metrics_of_rows(rows, recorder.period_ns)
    out = []
    for row, mv in zip(rows, m, strict=True):
        item: dict[str, Any] = {"tick": int(row[F_TICK]), "release_ns": int(row[1])}
        for i, name in enumerate(METRIC_NAMES[:4]):
            item[f"{name}_us"] = _us(mv[i])
        for i, ph in enumerate(PHASE_NAMES):
            item[f"{ph}_us"] = _us(mv[4 + i])
        item["missed"] = int(row[9])
        item["model_steps"] = int(row[10])
        item["flags"] = int(row[11])
        out.append(item)
    return out


__all__ = [
    "N_METRICS",
    "PERCENTILES",
    "histogram_section",
    "load_metrics",
    "percentile_from_histogram",
    "run_metrics",
    "streaming_metric",
    "summarize_ns",
    "window_metrics",
    "worst_ticks_section",
]
