"""Time-stamped delay lines: a ring of past samples read at ``t - tau(t)`` with linear interpolation.

All channels of the plant share one ring (they are pushed together once per step), so a delay
line is one column of the ring. A delay is defined in time, or in crank angle and converted with
the *current* speed (``tau = angle*pi/(180*w)``), never as a number of steps: the read
interpolates between the two stored samples that bracket ``t - tau``, so results are right when
the step size or the speed changes. A delay longer than the stored history (start-up, very low
speed, a stall) is clamped to the oldest sample.

Storage (kept in the engine state; few arrays, because each array handed around in njit code
costs an atomic reference count):

- ``hist``: float64[:, ::1] (capacity, 1 + n_channels); column 0 is the time stamp, s, column
  ``1 + c`` channel ``c``;
- ``meta[at]``, ``meta[at + 1]``: row of the newest sample and number of valid samples, stored as
  exact integers in a float64 array (the state vector).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

RING_HEAD = 0  # offsets from ``at`` in ``meta``
RING_COUNT = 1


def ring_capacity(max_delay_s: float, dt_s: float) -> int:
    """Number of samples that hold ``max_delay_s`` of history at step ``dt_s`` (plus a margin)."""
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise ValueError(f"delay ring: step dt_s must be > 0 and finite, got {dt_s!r}")
    if not (max_delay_s >= 0.0 and math.isfinite(max_delay_s)):
        raise ValueError(f"delay ring: max_delay_s must be >= 0 and finite, got {max_delay_s!r}")
    return math.ceil(max_delay_s / dt_s) + 3


def crank_delay_s(angle_deg: float, speed_rad_s: float) -> float:
    """Time the crank needs to turn ``angle_deg`` at ``speed_rad_s``."""
    return angle_deg * math.pi / (180.0 * speed_rad_s)


@njit(cache=True, error_model="numpy")
def ring_reset(hist: np.ndarray, meta: np.ndarray, at: int) -> None:
    """Empty the ring."""
    hist[:, :] = 0.0
    meta[at + RING_HEAD] = hist.shape[0] - 1
    meta[at + RING_COUNT] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def ring_begin(hist: np.ndarray, meta: np.ndarray, at: int, t_s: float) -> int:
    """Open the sample at time ``t_s`` and return its row; the caller then writes the channels.

    If the newest sample already has time ``t_s`` (an evaluation without a step, or a trim) the
    same row is reused, so time stamps stay strictly increasing.
    """
    cap = hist.shape[0]
    head = int(meta[at + RING_HEAD])
    count = int(meta[at + RING_COUNT])
    if count > 0 and hist[head, 0] == t_s:
        return head
    head += 1
    if head == cap:
        head = 0
    hist[head, 0] = t_s
    meta[at + RING_HEAD] = head
    if count < cap:
        meta[at + RING_COUNT] = count + 1
    return head


@njit(cache=True, error_model="numpy")
def ring_fill(
    hist: np.ndarray, meta: np.ndarray, at: int, t_s: float, dt_s: float, row: np.ndarray
) -> None:
    """Fill the whole ring with the constant channel values ``row`` at ``t_s, t_s - dt_s, ...``.

    Used by the trim: a steady state has had the same inputs forever.
    """
    cap = hist.shape[0]
    for k in range(cap):
        i = cap - 1 - k
        hist[i, 0] = t_s - k * dt_s
        for c in range(row.shape[0]):
            hist[i, 1 + c] = row[c]
    meta[at + RING_HEAD] = cap - 1
    meta[at + RING_COUNT] = cap


@njit(cache=True, inline="always", error_model="numpy")
def ring_locate(
    hist: np.ndarray, meta: np.ndarray, at: int, tau_s: float, dt_hint_s: float
) -> tuple[int, int, float]:
    """Where ``t_newest - tau_s`` lies in the ring: rows ``(i, j)`` and the weight ``w`` of row ``j``.

    Every channel at that time is then ``hist[i, 1 + c] + w * (hist[j, 1 + c] - hist[i, 1 + c])``
    (:func:`ring_read`), so channels with the same delay share one search. Clamped to the history:
    ``tau_s <= 0`` (or NaN) gives the newest row, a time before the oldest sample the oldest row,
    both with ``i == j`` and ``w == 0``; an empty ring gives the head row.

    ``dt_hint_s`` (the current step) only seeds the search: the bracketing samples are then found
    by walking the time stamps, so a changed step size gives the right answer, just a few more
    iterations.
    """
    cap = hist.shape[0]
    count = int(meta[at + RING_COUNT])
    head = int(meta[at + RING_HEAD])
    if count == 0 or not (tau_s > 0.0):
        return head, head, 0.0
    t_q = hist[head, 0] - tau_s
    oldest = head - (count - 1)
    if oldest < 0:
        oldest += cap
    if t_q <= hist[oldest, 0]:
        return oldest, oldest, 0.0
    # k = samples back from the head of the sample at or just before t_q
    k = int(tau_s / dt_hint_s) if dt_hint_s > 0.0 else 0
    if k > count - 1:
        k = count - 1
    i = head - k
    if i < 0:
        i += cap
    while hist[i, 0] > t_q:  # too new: step back (terminates: the oldest sample is < t_q)
        i = i - 1 if i > 0 else cap - 1
    while True:  # too old: step forward while the next sample is still <= t_q
        j = i + 1 if i + 1 < cap else 0
        if hist[j, 0] > t_q:
            break
        i = j
    j = i + 1 if i + 1 < cap else 0
    return i, j, (t_q - hist[i, 0]) / (hist[j, 0] - hist[i, 0])


@njit(cache=True, inline="always", error_model="numpy")
def ring_read(
    hist: np.ndarray, meta: np.ndarray, at: int, channel: int | np.int64, tau_s: float,
    dt_hint_s: float,
) -> float:
    """Value of ``channel`` at ``t_newest - tau_s``, linearly interpolated, clamped to the history
    (:func:`ring_locate`; 0 for an empty ring)."""
    if int(meta[at + RING_COUNT]) == 0:
        return 0.0
    i, j, w = ring_locate(hist, meta, at, tau_s, dt_hint_s)
    col = 1 + channel
    return hist[i, col] + w * (hist[j, col] - hist[i, col])


__all__ = [
    "RING_COUNT",
    "RING_HEAD",
    "crank_delay_s",
    "ring_begin",
    "ring_capacity",
    "ring_fill",
    "ring_locate",
    "ring_read",
    "ring_reset",
]
