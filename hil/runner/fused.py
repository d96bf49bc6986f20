"""The fused inner loop: scenario -> plant step -> sensor dynamics -> record, all inside one njit call.

Between two I/O events (a frame due, an ECU step, a command received) nothing in Python needs to
run, so both clocks hand the steps in between to :func:`advance`. The plant kernel
(:func:`hil.engine.kernel.step`) and the sensor kernel (:func:`hil.io.sensor_kernel.sensor_step`,
here as ``sensor_step_gains`` with the lags' gains computed once per call, since the step is
fixed) are the same functions the per-tick path calls; fusing them only removes the Python call
overhead.

The arguments come in bundles built once per run (NamedTuples of arrays: fields by name, so no
two arrays of one type can be swapped silently; numba unboxes them at the cost of their arrays):

- :class:`PlantArrays`: the plant state ``(x, hist)`` (:class:`~hil.engine.kernel.EngineState`),
  its packed parameters ``(pf, pt, pi)`` (:func:`~hil.engine.packed.pack_params`), ``u``, ``y``;
- :class:`SensorArrays`: the sensor state, its packed parameters and the snapshot buffer;
- :class:`~hil.scenario.sampler.ScenarioArrays` and :class:`~hil.scenario.sampler.ActiveInputs`;
- :class:`RecordArrays`: the signal record and the ``extra`` columns copied into each row;
- the counters: one int64 array indexed by the ``C_*`` constants, read and written in place.

Flat arrays cross the Python/njit boundary in ~0.2 us each, records (jitclass, structref) in
~5 us; the real-time loop calls :func:`advance` every tick. numba types a NamedTuple argument in
Python at every call (several microseconds), so the runners call the compiled entry point that
:func:`bind` returns for the bundles' types: it unboxes the arrays and nothing else
(``scripts/bench_fused_call.py`` measures both against the old 25 flat arguments).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final, NamedTuple

import numpy as np
from numba import njit, typeof

from hil.engine.kernel import step as engine_step
from hil.engine.layout import N_Y, STATUS_NONFINITE
from hil.engine.packed import state_of, unpack_params
from hil.io.sensor_gains import sensor_gains
from hil.io.sensor_kernel import params_from_array, sensor_step_gains
from hil.scenario.sampler import ActiveInputs, ScenarioArrays, sample_active

#: counters of :func:`advance` (int64 array): the global step, the next record row, record every
#: n-th step (0: never), the step at which to copy the sensor state (-1: none), steps to run
C_STEP, C_ROW, C_REC_EVERY, C_SNAP_STEP, C_N_STEPS = range(5)
N_COUNTERS: Final = 5


class PlantArrays(NamedTuple):
    """The plant's arrays: state, packed parameters, inputs, outputs and the step size."""

    x: np.ndarray
    hist: np.ndarray
    pf: np.ndarray
    pt: np.ndarray
    pi: np.ndarray
    u: np.ndarray
    y: np.ndarray
    dt_s: float


class SensorArrays(NamedTuple):
    """The sensor state, its packed parameters and the snapshot the loop may copy it into."""

    state: np.ndarray
    params: np.ndarray
    snap: np.ndarray


class RecordArrays(NamedTuple):
    """The signal record (rows of ``y``, sensor state, ``extra``) and the ``extra`` columns."""

    rec: np.ndarray
    extra: np.ndarray


def new_counters(rec_every: int) -> np.ndarray:
    """A counters array at step 0, row 0, recording every ``rec_every`` steps, no snapshot.

    :param rec_every: record a row every this many global steps (0: never).
    """
    c = np.zeros(N_COUNTERS, dtype=np.int64)
    c[C_REC_EVERY] = rec_every
    c[C_SNAP_STEP] = -1
    return c


def bind(fn: Any, *args: Any) -> Callable[..., Any]:
    """The compiled entry point of the njit function ``fn`` for the types of ``args``.

    Calling it skips numba's per-call typing of the arguments (the costly part for NamedTuples);
    it must then be called with arguments of exactly those types (the same bundles, or bundles
    built the same way), which is what the data path does.

    :param fn: an ``@njit`` dispatcher.
    :param args: example arguments (not run); compiled, or loaded from the cache, for their types.
    :returns: the entry point, called like ``fn``.
    """
    return fn.compile(tuple(typeof(a) for a in args))


@njit(cache=True)
def record_row(rec: np.ndarray, row: int, y: np.ndarray, ss: np.ndarray, extra: np.ndarray) -> int:
    """Copy ``y``, the sensor state ``ss`` and ``extra`` into ``rec[row]``; return the next row.

    Returns ``row`` unchanged when the record array is full (the caller sized it for the run).
    """
    if row >= rec.shape[0]:
        return row
    n_ss = ss.shape[0]
    for j in range(N_Y):
        rec[row, j] = y[j]
    for j in range(n_ss):
        rec[row, N_Y + j] = ss[j]
    for j in range(extra.shape[0]):
        rec[row, N_Y + n_ss + j] = extra[j]
    return row + 1


@njit(cache=True)
def advance(
    plant: PlantArrays,
    sensor: SensorArrays,
    scen: ScenarioArrays,
    active: ActiveInputs,
    record: RecordArrays,
    counters: np.ndarray,
) -> int:
    """Run ``counters[C_N_STEPS]`` fixed steps from the global step ``counters[C_STEP]``.

    Each step: the active scenario inputs are sampled at the step's start time into ``u``
    (:func:`~hil.scenario.sampler.sample_active`: the last writer of ``u``, see
    :mod:`hil.io.command_input`); the plant steps; the sensor dynamics step; every
    ``C_REC_EVERY``-th global step a row is recorded. When the global step count reaches
    ``C_SNAP_STEP`` the sensor state is copied into ``sensor.snap``, so a frame due inside the
    run can be sampled from the state of its own time afterwards (the lockstep clock sends it
    then, stamped with that time).

    :param plant: the plant's arrays.
    :param sensor: the sensor's arrays.
    :param scen: the compiled scenario.
    :param active: the scenario inputs written into ``u``.
    :param record: the signal record.
    :param counters: int64[N_COUNTERS]; ``C_STEP`` and ``C_ROW`` are updated in place.
    :returns: the worst status of the steps done. ``STATUS_NONFINITE`` or worse stops early (the
        failing step is not counted); a stall (``STATUS_STALLED``) is reported but the loop goes
        on at zero speed.
    """
    st = state_of(plant.x, plant.hist)
    p = unpack_params(plant.pf, plant.pt, plant.pi)
    sp = params_from_array(sensor.params)
    u, y, dt_s, ss = plant.u, plant.y, plant.dt_s, sensor.state
    rec, extra = record.rec, record.extra
    step_index = counters[C_STEP]
    rec_row = counters[C_ROW]
    rec_every = counters[C_REC_EVERY]
    snap_step = counters[C_SNAP_STEP]
    worst = 0
    gains = sensor_gains(sp, dt_s)  # the step is fixed: the lags' gains are too
    for _ in range(counters[C_N_STEPS]):
        sample_active(scen, active, step_index * dt_s, u)
        status = engine_step(st, p, u, dt_s, y)
        if status >= STATUS_NONFINITE:
            worst = status
            break
        if status > worst:
            worst = status
        sensor_step_gains(ss, sp, gains, y, dt_s)
        step_index += 1
        if step_index == snap_step:
            # a loop, not ``snap[:] = ss``: the slice assignment's shape-error path (string
            # formatting) costs seconds of the first compile
            snap = sensor.snap
            for i in range(ss.shape[0]):
                snap[i] = ss[i]
        if rec_every > 0 and step_index % rec_every == 0:
            rec_row = record_row(rec, rec_row, y, ss, extra)
    counters[C_STEP] = step_index
    counters[C_ROW] = rec_row
    return worst
