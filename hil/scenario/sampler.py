"""The one interpolator of scenario inputs: a cursor sampler in njit, over a compiled scenario.

Every scenario input is piecewise linear in time between its breakpoints, held before the first
and after the last, and right-continuous at a jump (two breakpoints at the same time: the later
value holds from that instant on) -- exactly :func:`numpy.interp`, which is the slow reference
(:meth:`hil.scenario.trajectory.Trajectory.sample`, :meth:`hil.scenario.Scenario.sample`) the
tests hold this module to. Nothing else interpolates scenario inputs: the fused loop
(:func:`sample_active`), the per-command sampling of the actuator inputs (:func:`sample_into`)
and the initial inputs all call :func:`span_at`.

:func:`span_at` takes a segment hint: time only moves forward between two calls for the same
input (or wraps once when the scenario loops), so from the last segment finding the next costs a
comparison or two; without a usable hint it falls back to a binary search (O(log n)).

The arrays come in two bundles (NamedTuples: fields by name, so two int64 arrays cannot be
swapped silently; numba passes them at the cost of their arrays):

- :class:`ScenarioArrays` ``(t_s, values, offsets, loop_period_s)`` of a
  :class:`~hil.scenario.compiled.CompiledScenario`;
- :class:`ActiveInputs` ``(input_index, u_slot, cursor)``: the inputs the fused loop writes into
  the plant inputs ``u`` every step, the slot each goes to, and one segment hint per input.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

SAMPLE_OK = 0
SAMPLE_BAD_TIME = 1  # t_s was not finite; out holds NaN


class ScenarioArrays(NamedTuple):
    """A compiled scenario as the njit samplers take it (see :mod:`hil.scenario.compiled`)."""

    #: breakpoint times of every input, concatenated, s
    t_s: np.ndarray
    #: the matching values, in each input's unit
    values: np.ndarray
    #: int64[N_INPUTS + 1]: input i owns ``t_s[offsets[i]:offsets[i+1]]`` (empty: not given)
    offsets: np.ndarray
    #: > 0: the inputs repeat with this period (``t mod loop_period_s``); 0: no loop
    loop_period_s: float


class ActiveInputs(NamedTuple):
    """The scenario inputs written straight into ``u`` by the fused loop, one entry each."""

    #: int64[n]: the input (index into ``SCENARIO_INPUTS``)
    input_index: np.ndarray
    #: int64[n]: the plant input it is written to (``hil.engine.layout.U_*``)
    u_slot: np.ndarray
    #: int64[n]: segment hint of each input (any value at first)
    cursor: np.ndarray


@njit(cache=True)
def scenario_time(t_s: float, loop_period_s: float) -> float:
    """The time at which the inputs are evaluated: ``t_s``, or ``t_s mod loop_period_s``.

    :param t_s: run time, s.
    :param loop_period_s: > 0 when the scenario loops.
    """
    if loop_period_s > 0.0:
        return t_s - np.floor(t_s / loop_period_s) * loop_period_s
    return t_s


@njit(cache=True)
def span_at(
    t_s: np.ndarray, values: np.ndarray, lo: int, hi: int, x: float, hint: int | np.int64
) -> tuple[float, int | np.int64]:
    """``np.interp(x, t_s[lo:hi], values[lo:hi])`` without slicing, from a segment hint.

    :param t_s: breakpoint times (non-decreasing within ``[lo, hi)``, ``hi > lo``).
    :param values: breakpoint values.
    :param lo: first breakpoint of the input.
    :param hi: one past its last breakpoint.
    :param x: evaluation time (finite).
    :param hint: the segment returned by the previous call for this input (any value: ignored
        when it is not a segment at or before ``x``).
    :returns: ``(value, segment)``: the segment ``i`` with ``t_s[i] <= x < t_s[i+1]``, or
        ``hint`` unchanged when ``x`` lies beyond the ends (the value is then held).
    """
    if x <= t_s[lo]:
        # at a jump placed on the first time the later value holds (as np.interp does)
        j = lo
        while j + 1 < hi and t_s[j + 1] <= x:
            j += 1
        return values[j], hint
    if x >= t_s[hi - 1]:
        return values[hi - 1], hint
    i = hint
    if i < lo or i > hi - 2 or t_s[i] > x:
        # no usable hint (first call, a wrap-around, a jump back): binary search for the last
        # i with t_s[i] <= x
        i = lo
        b = hi - 1
        while b - i > 1:
            m = (i + b) // 2
            if t_s[m] <= x:
                i = m
            else:
                b = m
    else:
        while t_s[i + 1] <= x:  # t_s[hi - 1] > x ends the walk
            i += 1
    # t_s[i] <= x < t_s[i + 1], so no 0/0 at a jump
    return values[i] + (values[i + 1] - values[i]) * (x - t_s[i]) / (t_s[i + 1] - t_s[i]), i


@njit(cache=True)
def sample_into(
    cs_t: np.ndarray,
    cs_v: np.ndarray,
    cs_off: np.ndarray,
    t_s: float,
    loop_period_s: float,
    out: np.ndarray,
) -> int:
    """Evaluate every scenario input at ``t_s`` into ``out`` (NaN where not given); no allocation.

    :param cs_t: concatenated breakpoint times, s (:class:`ScenarioArrays` ``t_s``).
    :param cs_v: concatenated values.
    :param cs_off: int64[N_INPUTS + 1] offsets.
    :param t_s: run time, s.
    :param loop_period_s: > 0: evaluate at ``t_s mod loop_period_s``.
    :param out: float64[>= N_INPUTS], in ``SCENARIO_INPUTS`` order.
    :returns: ``SAMPLE_OK``, or ``SAMPLE_BAD_TIME`` when ``t_s`` is not finite (``out`` all NaN).
    """
    n = cs_off.shape[0] - 1
    if not np.isfinite(t_s):
        for i in range(n):
            out[i] = np.nan
        return SAMPLE_BAD_TIME
    x = scenario_time(t_s, loop_period_s)
    for i in range(n):
        lo = cs_off[i]
        hi = cs_off[i + 1]
        if hi <= lo:
            out[i] = np.nan
        else:
            out[i] = span_at(cs_t, cs_v, lo, hi, x, np.int64(-1))[0]  # not a literal: one compile
    return SAMPLE_OK


# inlined into the fused loop at the IR level: a call per step measured slower there (CPU time of
# the plant-only drive trace, scripts/bench_offline.py's first case)
@njit(cache=True, inline="always")
def sample_active(scen: ScenarioArrays, active: ActiveInputs, t_s: float, u: np.ndarray) -> None:
    """Write the active scenario inputs at ``t_s`` into ``u`` (the fused loop, every step).

    :param scen: the compiled scenario.
    :param active: which inputs, to which slot of ``u``, with their segment hints (updated).
    :param t_s: run time, s (finite).
    :param u: the plant inputs, float64[N_U].
    """
    x = scenario_time(t_s, scen.loop_period_s)
    cursor = active.cursor
    for k in range(active.input_index.shape[0]):
        j = active.input_index[k]
        value, segment = span_at(
            scen.t_s, scen.values, scen.offsets[j], scen.offsets[j + 1], x, cursor[k]
        )
        cursor[k] = segment
        u[active.u_slot[k]] = value


__all__ = [
    "SAMPLE_BAD_TIME",
    "SAMPLE_OK",
    "ActiveInputs",
    "ScenarioArrays",
    "sample_active",
    "sample_into",
    "scenario_time",
    "span_at",
]
