"""Per-tick recording without allocation: the tick-row layout, the ring and the streaming statistics.

One executed tick is one row of ``N_FIELDS`` int64 values (:data:`F_TICK` ... :data:`F_FLAGS`).
The loop fills the row (release, wake, done, flags); the work fills the phase stamps
``row[PH_RX] ... row[PH_RECORD]`` with ``time.perf_counter_ns()`` after each of its phases. One
njit call per tick (:func:`_record_tick`) then copies the row into a preallocated ring, updates
the streaming min/max/sum of every metric, the 1 us histograms of wake-up latency and TET (with a
bounded list of overflow ticks) and the worst-K ticks, in the manner of cyclictest's
``timerthread``. Percentiles are computed after the run (:mod:`hil.rt.stats`).
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numba import njit

# ---- the tick row ------------------------------------------------------------------------------
F_TICK: Final = 0  # release index k of this tick
F_RELEASE: Final = 1  # r_k = t0 + k*P, ns
F_WAKE: Final = 2  # t_w: the loop's clock read after the wait, ns
F_RX: Final = 3  # end of the rx/decode phase (written by the work), ns
F_MODEL: Final = 4  # end of actuators + model step(s), ns
F_ENCODE: Final = 5  # end of sensors + encode, ns
F_TX: Final = 6  # end of tx, ns
F_RECORD: Final = 7  # end of the work's own recording, ns
F_DONE: Final = 8  # t_d: the loop's clock read after the work returned, ns
F_MISSED: Final = 9  # releases that passed while this tick ran (skipped), count
F_STEPS: Final = 10  # model steps this tick was asked to run (1 + catch-up)
F_FLAGS: Final = 11  # FLAG_* bits
N_FIELDS: Final = 12

#: indices of ``stamps`` the work writes (``perf_counter_ns`` after each phase)
PH_RX: Final = F_RX
PH_MODEL: Final = F_MODEL
PH_ENCODE: Final = F_ENCODE
PH_TX: Final = F_TX
PH_RECORD: Final = F_RECORD
PHASE_NAMES: Final = ("rx", "model", "encode", "tx", "record")

FLAG_OVERRUN: Final = 1  # completed after its deadline r_k + P
FLAG_LATE_WAKE: Final = 2  # woke more than one period after its release
FLAG_VIOLATION: Final = 4  # missed more releases than the overrun policy allows
FLAG_RESYNC: Final = 8  # the schedule jumped after this tick (resync policy or startup)
FLAG_STARTUP: Final = 16  # inside the start-up window

# ---- metrics, in the order of the accumulator blocks -------------------------------------------
METRIC_NAMES: Final = (
    "wakeup_latency",
    "TET",
    "response_time",
    "lateness",
    "phase.rx",
    "phase.model",
    "phase.encode",
    "phase.tx",
    "phase.record",
)
N_METRICS: Final = 9
# accumulator layout: per metric m, acc[4m + A_*]; then the global slots below
A_MIN: Final = 0
A_MAX: Final = 1
A_SUM: Final = 2
A_MAXTICK: Final = 3
A_COUNT: Final = 4 * N_METRICS  # ticks accumulated (outside the start-up window)
A_OVF_WAKE: Final = A_COUNT + 1  # wake-up latency histogram overflows
A_OVF_TET: Final = A_COUNT + 2  # TET histogram overflows
A_NOVF_WAKE: Final = A_COUNT + 3  # overflow ticks stored for wake-up latency
A_NOVF_TET: Final = A_COUNT + 4  # overflow ticks stored for TET
A_NWORST: Final = A_COUNT + 5  # worst ticks stored
A_STARTUP: Final = A_COUNT + 6  # ticks written to the start-up ring
N_ACC: Final = A_COUNT + 7

_I64_MAX = np.iinfo(np.int64).max
_I64_MIN = np.iinfo(np.int64).min


@njit(cache=True)
def _metrics_of(row: np.ndarray, period_ns: int, out: np.ndarray) -> None:
    """Fill ``out`` (int64[N_METRICS], ns) with the metrics of one tick row (int64[N_FIELDS]).

    A phase stamp the work did not write this tick is older than the stamp before it; it is read
    as that stamp (a phase of zero duration) so stale values never produce negative phases.
    """
    r = row[1]
    t_w = row[2]
    t_d = row[8]
    out[0] = t_w - r
    out[1] = t_d - t_w
    out[2] = t_d - r
    out[3] = t_d - r - period_ns
    prev = t_w
    for i in range(5):
        s = row[3 + i]
        if s < prev:
            s = prev
        if s > t_d:
            s = t_d
        out[4 + i] = s - prev
        prev = s


@njit(cache=True)
def _record_tick(
    row: np.ndarray,
    period_ns: int,
    startup: bool,
    ring: np.ndarray,
    startup_ring: np.ndarray,
    acc: np.ndarray,
    metric: np.ndarray,
    hist_wake: np.ndarray,
    hist_tet: np.ndarray,
    ovf_wake: np.ndarray,
    ovf_tet: np.ndarray,
    worst: np.ndarray,
    worst_resp: np.ndarray,
) -> int:
    """Record one executed tick; return 0 (no failure mode: the ring overwrites its oldest row).

    Parameters
    ----------
    row : ndarray(int64, ndim=1), shape (N_FIELDS,)
        The tick row filled by the loop and the work.
    period_ns : int
        P, for the lateness t_d - (r_k + P).
    startup : bool
        True inside the start-up window: the row goes to ``startup_ring`` only.
    ring, startup_ring : ndarray(int64, ndim=2), shape (N, N_FIELDS)
        Preallocated rings; ``ring`` row ``count % N`` is overwritten.
    acc : ndarray(int64), shape (N_ACC,)
        Streaming accumulators (see the ``A_*`` constants), min/max initialised to +/-int64 max.
    metric : ndarray(int64), shape (N_METRICS,)
        Scratch for this tick's metrics (ns).
    hist_wake, hist_tet : ndarray(int64), shape (range_us,)
        1 us bins; values below 0 count in bin 0, values >= range_us count as overflows.
    ovf_wake, ovf_tet : ndarray(int64), shape (K_ovf,)
        Tick numbers of the first K_ovf overflows.
    worst, worst_resp : ndarray(int64), shapes (K, N_FIELDS) and (K,)
        The K ticks with the largest response time seen so far and their response times.
    """
    n_fields = row.shape[0]
    if startup:
        i = acc[A_STARTUP]
        if i < startup_ring.shape[0]:
            for f in range(n_fields):
                startup_ring[i, f] = row[f]
            acc[A_STARTUP] = i + 1
        return 0
    count = acc[A_COUNT]
    slot = count % ring.shape[0]
    for f in range(n_fields):
        ring[slot, f] = row[f]
    acc[A_COUNT] = count + 1
    _metrics_of(row, period_ns, metric)
    tick = row[0]
    for m in range(N_METRICS):
        v = metric[m]
        b = 4 * m
        if v < acc[b + A_MIN]:
            acc[b + A_MIN] = v
        if v > acc[b + A_MAX]:
            acc[b + A_MAX] = v
            acc[b + A_MAXTICK] = tick
        acc[b + A_SUM] += v
    # cyclictest: diff >= histogram -> overflow (and remember the cycle), else hist[diff]++
    _hist_add(metric[0] // 1000, tick, hist_wake, ovf_wake, acc, A_OVF_WAKE, A_NOVF_WAKE)
    _hist_add(metric[1] // 1000, tick, hist_tet, ovf_tet, acc, A_OVF_TET, A_NOVF_TET)
    resp = metric[2]
    k_worst = worst_resp.shape[0]
    n_worst = acc[A_NWORST]
    if n_worst < k_worst:
        j = n_worst
        acc[A_NWORST] = n_worst + 1
    else:
        j = 0
        for w in range(1, k_worst):
            if worst_resp[w] < worst_resp[j]:
                j = w
        if resp <= worst_resp[j]:
            return 0
    worst_resp[j] = resp
    for f in range(n_fields):
        worst[j, f] = row[f]
    return 0


@njit(cache=True)
def _hist_add(
    bin_us: int,
    tick: int,
    hist: np.ndarray,
    ovf_ticks: np.ndarray,
    acc: np.ndarray,
    a_ovf: int,
    a_nstored: int,
) -> None:
    """Add one value (already in whole us) to a histogram with overflow bookkeeping."""
    if bin_us < 0:
        bin_us = 0
    if bin_us >= hist.shape[0]:
        acc[a_ovf] += 1
        n = acc[a_nstored]
        if n < ovf_ticks.shape[0]:
            ovf_ticks[n] = tick
            acc[a_nstored] = n + 1
    else:
        hist[bin_us] += 1


class TickRecorder:
    """Owns the preallocated ring, histograms, accumulators and worst-K table of one run.

    Every array is allocated and touched (page-faulted in) here, before the loop, so the loop
    itself never allocates or faults.
    """

    def __init__(
        self,
        period_ns: int,
        ring_ticks: int,
        startup_ticks: int,
        histogram_range_us: int = 2000,
        overflow_ticks_kept: int = 1000,
        worst_ticks: int = 10,
    ) -> None:
        """Allocate for ``ring_ticks`` steady-state rows and ``startup_ticks`` start-up rows."""
        self.period_ns = int(period_ns)
        self.histogram_range_us = int(histogram_range_us)
        self.row = np.zeros(N_FIELDS, dtype=np.int64)
        self.ring = np.zeros((max(1, ring_ticks), N_FIELDS), dtype=np.int64)
        self.startup_ring = np.zeros((max(1, startup_ticks), N_FIELDS), dtype=np.int64)
        self.acc = np.zeros(N_ACC, dtype=np.int64)
        self.metric = np.zeros(N_METRICS, dtype=np.int64)
        self.hist_wake = np.zeros(self.histogram_range_us, dtype=np.int64)
        self.hist_tet = np.zeros(self.histogram_range_us, dtype=np.int64)
        self.ovf_wake = np.zeros(max(0, overflow_ticks_kept), dtype=np.int64)
        self.ovf_tet = np.zeros(max(0, overflow_ticks_kept), dtype=np.int64)
        self.worst = np.zeros((max(1, worst_ticks), N_FIELDS), dtype=np.int64)
        self.worst_resp = np.zeros(max(1, worst_ticks), dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Clear everything (and write every page once, so the loop does not fault them in)."""
        for arr in (self.row, self.ring, self.startup_ring, self.acc, self.metric, self.hist_wake,
                    self.hist_tet, self.ovf_wake, self.ovf_tet, self.worst, self.worst_resp):
            arr.fill(0)
        for m in range(N_METRICS):
            self.acc[4 * m + A_MIN] = _I64_MAX
            self.acc[4 * m + A_MAX] = _I64_MIN
            self.acc[4 * m + A_MAXTICK] = -1

    def warm_up(self) -> None:
        """Compile (or load from cache) the kernel with this recorder's types, then reset."""
        self.record(False)
        self.record(True)
        self.reset()

    def record(self, startup: bool) -> None:
        """Record :attr:`row` as one executed tick (one njit call)."""
        _record_tick(
            self.row, self.period_ns, startup, self.ring, self.startup_ring, self.acc, self.metric,
            self.hist_wake, self.hist_tet, self.ovf_wake, self.ovf_tet, self.worst, self.worst_resp,
        )

    @property
    def count(self) -> int:
        """Steady-state ticks recorded (the ring holds the last ``min(count, len(ring))``)."""
        return int(self.acc[A_COUNT])

    def rows(self) -> np.ndarray:
        """The recorded steady-state rows in chronological order (a copy)."""
        n = self.count
        cap = self.ring.shape[0]
        if n <= cap:
            return self.ring[:n].copy()
        start = n % cap
        return np.concatenate((self.ring[start:], self.ring[:start]))

    def startup_rows(self) -> np.ndarray:
        """The start-up rows in chronological order (a copy)."""
        return self.startup_ring[: int(self.acc[A_STARTUP])].copy()

    def worst_rows(self) -> np.ndarray:
        """The worst-K rows, largest response time first (a copy)."""
        n = int(self.acc[A_NWORST])
        order = np.argsort(-self.worst_resp[:n], kind="stable")
        return self.worst[:n][order].copy()


def metrics_of_rows(rows: np.ndarray, period_ns: int) -> np.ndarray:
    """Vectorised :func:`_metrics_of`: int64 array (n_rows, N_METRICS) of metrics in ns."""
    rows = np.asarray(rows, dtype=np.int64)
    out = np.empty((rows.shape[0], N_METRICS), dtype=np.int64)
    r = rows[:, F_RELEASE]
    t_w = rows[:, F_WAKE]
    t_d = rows[:, F_DONE]
    out[:, 0] = t_w - r
    out[:, 1] = t_d - t_w
    out[:, 2] = t_d - r
    out[:, 3] = t_d - r - period_ns
    prev = t_w.copy()
    for i in range(5):
        s = np.minimum(np.maximum(rows[:, F_RX + i], prev), t_d)
        out[:, 4 + i] = s - prev
        prev = s
    return out
