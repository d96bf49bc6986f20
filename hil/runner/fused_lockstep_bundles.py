"""The bundles, index constants and chunk plan of the fused lockstep loop.

NamedTuples of arrays, built once per run by :mod:`hil.runner.fused_lockstep`, the names of the
slots of the int64 run state ``ls``, of the event kinds and of the frame log, and :func:`plan`,
the stop of a chunk (:mod:`hil.runner.fused_lockstep_kernel` runs the loop).
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
from numba import njit

# ---- the int64 run state ``ls`` ---------------------------------------------------------------
L_N_TOTAL, L_ECU_EVERY, L_DT_NS, L_NOISE_ROW, L_STALLED = range(5)
L_FAIL_SAFE, L_FS_ENTRIES, L_HAVE_CMD, L_LAST_VALID_NS, L_TIMED_OUT, L_TIMEOUTS = range(5, 11)
L_HIL_ALIVE_LAST, L_ECU_ALIVE, L_N_LOG, L_N_EVENTS, L_REJECTED, L_APPLIED = range(11, 17)
L_ECU_RECEIVED, L_ECU_IGNORED, L_ECU_SENT, L_ECU_QUEUED, L_TIMEOUT_NS = range(17, 22)
L_RX_RECEIVED, L_RX_ACCEPTED, L_RX_STALE, L_RX_OOR, L_RECORD_FRAMES, L_TICK_MASK = range(22, 28)
L_STOPPED_STATUS, L_ECU_QUEUED_IGNORED, L_LAST_ECU_STEP, L_STATUS_SENT = range(28, 32)
N_LS: Final = 32
#: ``L_HIL_ALIVE_LAST`` / ``L_LAST_VALID_NS`` before any frame (Python's None)
NONE: Final = -(2**62)
#: event kinds in ``events[:, 0]`` (``events[:, 1]`` is the step, ``events[:, 2]`` the DTC
#: index into ``hil.can.dtc.DTC_CODES`` of a DTC event)
(EV_ECU_ONLINE, EV_FAIL_SAFE_ENTERED, EV_FAIL_SAFE_LEFT, EV_ENGINE_STALLED, EV_DTC_SET,
 EV_DTC_CLEARED) = range(6)
#: ``log_frame`` of the ECU's command frame and of its ECU_Diag (other rows: the index into the
#: HIL's tx frames)
LOG_COMMAND: Final = -1
LOG_DIAG: Final = -2
#: ``ecu_kind`` of a tx frame: decoded into the ECU's inputs, the HIL status, ignored
ECU_DECODE, ECU_STATUS, ECU_IGNORE = range(3)
#: the number of Commands fields (and the slot of the alive counter in the decoded values)
N_CMD: Final = 5


class TxArrays(NamedTuple):
    """The HIL's transmit side: schedule, segment tables, counters, per-frame counts, payloads."""

    period_ns: np.ndarray  # int64[n]
    next_due_ns: np.ndarray  # int64[n], updated
    table_rows: np.ndarray  # int64[n + 1]: frame i packs with tables[rows[i]:rows[i+1]]
    tables: np.ndarray  # int64[r, N_COLS]
    counter: np.ndarray  # int64[n], the alive counters, updated
    modulus: np.ndarray  # int64[n]
    is_sensor: np.ndarray  # int64[n]: 1 for sensor and rest-bus frames, 0 for the status frame
    meas_mask: np.ndarray  # int64[n, N_M]: 1 where the frame carries measured value m
    counts: np.ndarray  # int64[n, 2]: due, sent (added to the transmitter's counters)
    payload: np.ndarray  # uint8[n, 8]: the latest bytes of each frame
    length: np.ndarray  # int64[n]
    noise: np.ndarray  # float64[rows, N_ADC]: the ADC dither, drawn beforehand
    adc_counts: np.ndarray  # int64[N_C] scratch
    measured: np.ndarray  # float64[N_M]: the last sample as the ECU decodes it
    status_raw: np.ndarray  # int64[5] scratch


class EcuArrays(NamedTuple):
    """The reference ECU: its receive decoders, controller arrays and command encoder."""

    kind: np.ndarray  # int64[n_tx]: ECU_* per HIL frame
    arrival_index: np.ndarray  # int64[n_tx]
    dec_rows: np.ndarray  # int64[n_tx + 1]
    dec_i: np.ndarray  # int64[r, 4]: shift, mask, sign bit, position in the inputs
    dec_f: np.ndarray  # float64[r, 2]: scale, offset
    arrival_s: np.ndarray  # float64[n_arr], updated
    arrived: np.ndarray  # int64[n_arr] scratch: received since the last ECU step
    fast: np.ndarray  # int64[:]: the arrival indices of the fast-frame group
    slow: np.ndarray  # int64[:]
    state: np.ndarray  # the controller's S_* state, calibration, inputs, outputs (its tables:
    cal: np.ndarray  # the diagnosis bundle's, hil.runner.fused_lockstep_diag)
    latest: np.ndarray
    out: np.ndarray
    cmd_slots: np.ndarray  # int64[m, 2]: value index, output field
    cmd_limits: np.ndarray  # float64[m, 2]: DBC range in the command's unit
    enc_i: np.ndarray  # int64[k, 3]: shift, mask, position in the values
    enc_f: np.ndarray  # float64[k, 2]: scale, offset
    values: np.ndarray  # float64[k] scratch
    base: int  # the other signals' payload (little-endian, two's complement)
    has_counter: int
    modulus: int
    length: int
    payload: np.ndarray  # uint8[8]: the latest command frame


class RxArrays(NamedTuple):
    """The HIL's command input: decoder, alive rule, limits, actuator tables, fail-safe values."""

    dec_i: np.ndarray  # int64[r, 4]
    dec_f: np.ndarray  # float64[r, 2]
    values: np.ndarray  # float64[N_CMD + 1]: the open-loop fill, then written by the decoder
    has_counter: int
    modulus: int
    limits: np.ndarray  # float64[N_CMD, 2]
    clamped: np.ndarray  # int64[N_CMD], added to the actuator model's counts
    latest: np.ndarray  # float64[N_CMD]: the latest accepted command
    act_tables: np.ndarray  # the injector (table 0) and IAC (table 1) tables, ECU packing
    act_offsets: np.ndarray
    act_scalars: np.ndarray  # float64[2]: injector flow scale, IAC full travel in counts
    egr_area_m2: np.ndarray  # float64[n_codes]
    ol_slots: np.ndarray  # int64[:] plant inputs of the commands the map does not carry
    ol_values: np.ndarray  # float64[:]
    fs_slots: np.ndarray  # int64[:] plant inputs the fail-safe writes
    fs_values: np.ndarray  # float64[:]
    cmd_columns: np.ndarray  # the record's cmd_* and fail_safe columns (a view of ``extra``)
    meas_columns: np.ndarray  # the record's meas_* columns (a view of ``extra``)


class LogArrays(NamedTuple):
    """Frames on the bus, in order (filled when ``ls[L_RECORD_FRAMES]``), and the events."""

    step: np.ndarray  # int64[cap]
    frame: np.ndarray  # int64[cap]: tx frame index or LOG_COMMAND
    data: np.ndarray  # uint8[cap, 8]
    events: np.ndarray  # int64[cap_ev, 3]: kind, step, DTC index
    stall_time_s: np.ndarray  # float64[1]


# numba compiles an njit callee once per combination of *literal* arguments (a module constant
# or a number written at the call site is a literal): the loop's helpers take their kinds and
# flags as np.int64(...) or as arrays, so each compiles once (a cold compile of the loop costs
# seconds per extra specialisation).


@njit(cache=True, inline="always")
def log_frame(log: LogArrays, ls: np.ndarray, step: int, index: int | np.int64,
              payload: np.ndarray, n: int) -> None:
    """Append a frame (``index``: a tx frame, ``LOG_COMMAND`` or ``LOG_DIAG``) to the bus log
    when one is kept (``ls[L_RECORD_FRAMES]``); the front sized it for the run."""
    if ls[L_RECORD_FRAMES] == 0:
        return
    j = ls[L_N_LOG]
    log.step[j] = step
    log.frame[j] = index
    for b in range(n):  # a loop, not a slice copy: no shape-mismatch error path to compile
        log.data[j, b] = payload[b]
    ls[L_N_LOG] = j + 1


@njit(cache=True, inline="always")
def add_event(log: LogArrays, ls: np.ndarray, kind: int | np.int64, step: int,
              arg: int | np.int64) -> None:
    """Append an event (counted beyond the capacity, which the front sizes for the run)."""
    j = ls[L_N_EVENTS]
    if j < log.events.shape[0]:
        log.events[j, 0] = kind
        log.events[j, 1] = step
        log.events[j, 2] = arg
    ls[L_N_EVENTS] = j + 1


@njit(cache=True, inline="always")
def plan(k: int, tx: TxArrays, ls: np.ndarray) -> tuple[int, int]:
    """``(stop, snapshot step or -1)`` from step ``k``: ``_Lockstep._plan``."""
    dt_ns = ls[L_DT_NS]
    every = ls[L_ECU_EVERY]
    stop = (k // every + 1) * every
    after_ns = k * dt_ns
    before_ns = stop * dt_ns
    first = -1
    second = -1
    for i in range(tx.period_ns.shape[0]):
        period = tx.period_ns[i]
        if period <= 0:
            continue
        t_ns = tx.next_due_ns[i]
        if t_ns <= after_ns:
            t_ns += ((after_ns - t_ns) // period + 1) * period
        while t_ns < before_ns:
            s = -(-t_ns // dt_ns)
            if k < s < stop:
                if first < 0 or s < first:
                    if first >= 0:
                        second = first
                    first = s
                elif s != first and (second < 0 or s < second):
                    second = s
            t_ns += period
    if second >= 0:
        stop = second
    return stop, first
