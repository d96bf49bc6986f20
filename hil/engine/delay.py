"""Time-stamped delay lines: a ring of past samples read at ``t - tau(t)`` with linear interpolation.

All channels of the plant share one ring of time stamps (they are pushed together once per step),
so a delay line is one column of ``values``. A delay is defined in time, or in crank angle and
converted with the *current* speed (``tau = angle*pi/(180*w)``), never as a number of steps:
the read interpolates between the two stored samples that bracket ``t - tau``, so results are
right when the step size or the speed changes. A delay longer than the stored history (start-up,
very low speed, a stall) is clamped to the oldest sample.

The ring is three arrays, kept in the engine state:

- ``times``: float64[::1] (capacity,) time stamps, s;
- ``values``: float64[:, ::1] (capacity, n_channels);
- ``ring``: int64[::1] (2,) = [index of the newest sample, number of valid samples].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

RING_HEAD = 0
RING_COUNT = 1


def ring_capacity(max_delay_s: float, dt_s: float) -> int:
    """Number of samples that hold ``max_delay_s`` of history at step ``dt_s`` (plus a margin)."""
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise ValueError(f"delay ring: step dt_s must be > 0 and finite, got {dt_s!r}")
    if not (max_delay_s >= 0.0 and math.isfinite(max_delay_s)):
        raise ValueError(f"delay ring: max_delay_s must be >= 0 and finite, got {max_delay_s!r}")
    return math.ceil(max_delay_s / dt_s) + 3


def crank_delay_s(angle_deg: float, speed_rad_s: float) -> float:
    """Time the crank needs to turn ``angle_deg`` at ``speed_rad_s`` (pure Python twin of the njit one)."""
    return angle_deg * math.pi / (180.0 * speed_rad_s)


@njit(cache=True, inline="always", error_model="numpy")
def ring_reset(times: np.ndarray, values: np.ndarray, ring: np.ndarray) -> None:
    """Empty the ring."""
    times[:] = 0.0
    values[:, :] = 0.0
    ring[RING_HEAD] = times.shape[0] - 1
    ring[RING_COUNT] = 0


@njit(cache=True, inline="always", error_model="numpy")
def ring_begin(times: np.ndarray, ring: np.ndarray, t_s: float) -> int:
    """Open the sample at time ``t_s`` and return its row; the caller then writes the channels.

    If the newest sample already has time ``t_s`` (an evaluation without a step, or a trim) the
    same row is reused, so time stamps stay strictly increasing.
    """
    cap = times.shape[0]
    head = ring[RING_HEAD]
    if ring[RING_COUNT] > 0 and times[head] == t_s:
        return head
    head = head + 1
    if head == cap:
        head = 0
    times[head] = t_s
    ring[RING_HEAD] = head
    if ring[RING_COUNT] < cap:
        ring[RING_COUNT] += 1
    return head


@njit(cache=True, inline="always", error_model="numpy")
def ring_fill(
    times: np.ndarray, values: np.ndarray, ring: np.ndarray, t_s: float, dt_s: float,
    row: np.ndarray,
) -> None:
    """Fill the whole ring with the constant sample ``row`` at times ``t_s, t_s - dt_s, ...``.

    Used by the trim: a steady state has had the same inputs forever.
    """
    cap = times.shape[0]
    for k in range(cap):
        i = cap - 1 - k
        times[i] = t_s - k * dt_s
        for c in range(values.shape[1]):
            values[i, c] = row[c]
    ring[RING_HEAD] = cap - 1
    ring[RING_COUNT] = cap


@njit(cache=True, inline="always", error_model="numpy")
def ring_read(
    times: np.ndarray, values: np.ndarray, ring: np.ndarray, channel: int, tau_s: float,
    dt_hint_s: float,
) -> float:
    """Value of ``channel`` at ``t_newest - tau_s``, linearly interpolated, clamped to the history.

    ``dt_hint_s`` (the current step) only seeds the search: the bracketing samples are then found
    by walking the time stamps, so a changed step size gives the right answer, just a few more
    iterations.
    """
    cap = times.shape[0]
    count = ring[RING_COUNT]
    head = ring[RING_HEAD]
    if count == 0:
        return 0.0
    if not (tau_s > 0.0):
        return values[head, channel]
    t_q = times[head] - tau_s
    oldest = head - (count - 1)
    if oldest < 0:
        oldest += cap
    if t_q <= times[oldest]:
        return values[oldest, channel]
    # k = samples back from the head of the sample at or just before t_q
    k = int(tau_s / dt_hint_s) if dt_hint_s > 0.0 else 0
    if k > count - 1:
        k = count - 1
    i = head - k
    if i < 0:
        i += cap
    while times[i] > t_q:  # too new: step back (terminates: times[oldest] < t_q)
        i = i - 1 if i > 0 else cap - 1
    while True:  # too old: step forward while the next sample is still <= t_q
        j = i + 1 if i + 1 < cap else 0
        if times[j] > t_q:
            break
        i = j
    j = i + 1 if i + 1 < cap else 0
    w = (t_q - times[i]) / (times[j] - times[i])
    return values[i, channel] + w * (values[j, channel] - values[i, channel])


__all__ = [
    "RING_COUNT",
    "RING_HEAD",
    "crank_delay_s",
    "ring_begin",
    "ring_capacity",
    "ring_fill",
    "ring_read",
    "ring_reset",
]
