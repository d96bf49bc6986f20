"""The fused lockstep loop: plant, sensors, frames, reference ECU and command input in one njit call.

:func:`run` does, for a whole lockstep run, what :class:`hil.runner.offline._Lockstep` does from
Python one chunk at a time, in the same order and with the same float operations, so the signal
log is byte-identical (``tests/runner/test_fused_lockstep.py`` compares every column):

1. at the start of a chunk (an ECU step, or the second frame due time between two): the frames
   due at the chunk's snapshot step, sampled from the sensor state kept then; the frames due now
   (one ADC sample per send with a sensor frame, the seeded noise drawn beforehand in Python in
   the generator's own order); each frame packed with its DBC segment table
   (:func:`hil.can.layout_kernel.pack`) and decoded by the ECU's scaled codec into its latest
   inputs, as the ECU's receive queue would at its next step;
2. at an ECU step: the arrival times of the frames received, the frame ages, the controller step
   (:func:`hil.ecu.kernel.ecu_step`, behind the on-board diagnosis when it is on), its clamp to
   the DBC ranges, the alive counter and the command frame's bytes, then ``ECU_Diag`` when due
   (:mod:`hil.runner.fused_lockstep_diag`); the HIL decodes the command, checks the alive
   counter, clamps to the actuator limits and writes the plant inputs (injector and IAC tables,
   the EGR valve code), or the fail-safe values while no valid command is held, and then
   decodes ``ECU_Diag`` into its DTC columns and events;
3. the plant, sensor and record steps up to the next stop (:func:`hil.runner.fused.advance`).

Every frame (step, which frame, bytes) is kept in preallocated arrays when a bus log is asked
for; the Python front (:mod:`hil.runner.fused_lockstep`) writes them through python-can's
writers afterwards. Status codes, not exceptions: a non-finite plant state ends the run early
and the front raises. The bundles are NamedTuples of arrays (the ``*_`` index constants below
name their integer state slots).

Every function the loop calls with bundles (here, in :mod:`hil.runner.fused_lockstep_diag` and
:mod:`hil.runner.fused_lockstep_bundles`) is inlined into :func:`run` by Numba
(``inline="always"``): a call hands over each array of its bundles as a dozen words, and
``diag_send`` alone cost 0.46 µs per ECU step as a call against 0.14 µs inlined. The loop runs
at 0.66 of the plant-only speed instead of 0.50 (``scripts/bench_offline.py``, CPU time), for
1.6 s more of its first compile.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hil.can.layout_kernel import pack
from hil.ecu.layout import I_ENGINE1_AGE_S, I_ENGINE2_AGE_S
from hil.ecu.tables import lookup1d
from hil.engine.kernel import X_TIME_S
from hil.engine.layout import (
    STATUS_NONFINITE,
    STATUS_STALLED,
    U_EGR_CDA_M2,
    U_FUEL_PER_PULSE_KG,
    U_IAC_FLOW_STD_KG_S,
    U_IDEAL_AF,
    U_PW_S,
    U_SOI_IVC_DEG,
    U_SPARK_DEG,
    U_SPARK_MBT,
)
from hil.io.sensor_kernel import N_M, adc_sample_packed
from hil.runner.fused import C_N_STEPS, C_SNAP_STEP, C_STEP, PlantArrays, RecordArrays, SensorArrays
from hil.runner.fused import advance as fused_advance
from hil.runner.fused_lockstep_bundles import (
    ECU_DECODE,
    ECU_STATUS,
    EV_ECU_ONLINE,
    EV_ENGINE_STALLED,
    EV_FAIL_SAFE_ENTERED,
    EV_FAIL_SAFE_LEFT,
    L_APPLIED,
    L_DT_NS,
    L_ECU_ALIVE,
    L_ECU_EVERY,
    L_ECU_IGNORED,
    L_ECU_QUEUED,
    L_ECU_QUEUED_IGNORED,
    L_ECU_RECEIVED,
    L_ECU_SENT,
    L_FAIL_SAFE,
    L_FS_ENTRIES,
    L_HAVE_CMD,
    L_HIL_ALIVE_LAST,
    L_LAST_ECU_STEP,
    L_LAST_VALID_NS,
    L_N_TOTAL,
    L_NOISE_ROW,
    L_REJECTED,
    L_RX_ACCEPTED,
    L_RX_OOR,
    L_RX_RECEIVED,
    L_RX_STALE,
    L_STALLED,
    L_STATUS_SENT,
    L_STOPPED_STATUS,
    L_TICK_MASK,
    L_TIMED_OUT,
    L_TIMEOUT_NS,
    L_TIMEOUTS,
    LOG_COMMAND,
    N_CMD,
    NONE,
    EcuArrays,
    LogArrays,
    RxArrays,
    TxArrays,
    add_event,
    log_frame,
    plan,
)
from hil.runner.fused_lockstep_diag import DiagArrays, diag_send, diag_take, ecu_controller_step
from hil.scenario.sampler import ActiveInputs, ScenarioArrays


@njit(cache=True, inline="always")
def _unpack_le(payload: np.ndarray, length: int) -> np.int64:
    raw = np.int64(0)
    for b in range(length):
        raw |= np.int64(payload[b]) << np.int64(8 * b)
    return raw


@njit(cache=True, inline="always")
def _decode(raw: np.int64, dec_i: np.ndarray, dec_f: np.ndarray, r0: int | np.int64, r1: int,
            out: np.ndarray) -> None:
    """:meth:`hil.can.scaled.ScaledCodec.decode_into` (Intel integer signals): rows r0..r1."""
    for r in range(r0, r1):
        value = (raw >> dec_i[r, 0]) & dec_i[r, 1]
        sign_bit = dec_i[r, 2]
        if sign_bit != 0 and (value & sign_bit) != 0:
            value -= sign_bit << 1
        out[dec_i[r, 3]] = float(value) * dec_f[r, 0] + dec_f[r, 1]


@njit(cache=True, inline="always")
def _send_due(step: int, state: np.ndarray, sensor: SensorArrays, tx: TxArrays, ecu: EcuArrays,
              rx: RxArrays, ls: np.ndarray, log: LogArrays) -> None:
    """The frames due at ``step``: sample ``state`` (the sensor state, or its snapshot), pack,
    log, and hand them to the ECU's decoders."""
    now_ns = step * ls[L_DT_NS]
    sampled = False
    for i in range(tx.period_ns.shape[0]):
        t_ns = tx.next_due_ns[i]
        if now_ns < t_ns:
            continue
        period = tx.period_ns[i]
        missed = (now_ns - t_ns) // period
        tx.next_due_ns[i] = t_ns + (missed + 1) * period
        tx.counts[i, 0] += 1
        n = tx.length[i]
        out = tx.payload[i, :n]
        table = tx.tables[tx.table_rows[i]:tx.table_rows[i + 1]]
        if tx.is_sensor[i] != 0:
            if not sampled:
                row = ls[L_NOISE_ROW]
                ls[L_NOISE_ROW] = row + 1
                adc_sample_packed(state, sensor.params, tx.noise[row], tx.adc_counts,
                                  tx.measured)
                sampled = True
            for m in range(N_M):
                if tx.meas_mask[i, m] != 0:
                    rx.meas_columns[m] = tx.measured[m]
            pack(tx.adc_counts, table, tx.counter[i], out)
        else:
            raw = tx.status_raw
            raw[0] = step & ls[L_TICK_MASK]
            raw[1] = 0
            raw[2] = 1 if ls[L_FAIL_SAFE] != 0 else 0
            raw[3] = 1 if ls[L_STALLED] != 0 else 0
            raw[4] = ls[L_REJECTED]
            pack(raw, table, tx.counter[i], out)
        tx.counter[i] = (tx.counter[i] + 1) % tx.modulus[i]
        tx.counts[i, 1] += 1
        log_frame(log, ls, step, i, tx.payload[i], n)
        # the ECU's receive queue, read at its next step: decoding now gives the same inputs
        kind = ecu.kind[i]
        if kind == ECU_DECODE:
            _decode(_unpack_le(tx.payload[i], n), ecu.dec_i, ecu.dec_f, ecu.dec_rows[i],
                    ecu.dec_rows[i + 1], ecu.latest)
            ecu.arrived[ecu.arrival_index[i]] = 1
            ls[L_ECU_QUEUED] += 1
        elif kind == ECU_STATUS:
            ls[L_ECU_QUEUED] += 1
            ls[L_STATUS_SENT] = i + 1  # the ECU keeps the latest status (EcuNode.hil_status)
        else:
            ls[L_ECU_QUEUED_IGNORED] += 1


@njit(cache=True, inline="always")
def _age(t_s: float, arrival_s: np.ndarray, group: np.ndarray) -> float:
    """``t_s`` minus the oldest arrival of the group (0 for an empty group), as ``EcuNode._ages``."""
    if group.shape[0] == 0:
        return 0.0
    oldest = arrival_s[group[0]]
    for g in range(1, group.shape[0]):
        if arrival_s[group[g]] < oldest:
            oldest = arrival_s[group[g]]
    return t_s - oldest


@njit(cache=True, inline="always")
def _ecu_step(k: int, t_s: float, ecu: EcuArrays, dg: DiagArrays, ls: np.ndarray,
              log: LogArrays) -> None:
    """The ECU's drain and step at step ``k``: :meth:`hil.ecu.node.EcuNode.step`, then its
    ``ECU_Diag`` when due (:meth:`~hil.ecu.node.EcuNode.diag_message`)."""
    # the frames in the ECU's queue are counted as it reads them (EcuNode.on_frame)
    ls[L_ECU_RECEIVED] += ls[L_ECU_QUEUED]
    ls[L_ECU_IGNORED] += ls[L_ECU_QUEUED_IGNORED]
    ls[L_ECU_QUEUED] = 0
    ls[L_ECU_QUEUED_IGNORED] = 0
    ls[L_LAST_ECU_STEP] = k
    for a in range(ecu.arrived.shape[0]):
        if ecu.arrived[a] != 0:
            ecu.arrival_s[a] = t_s
            ecu.arrived[a] = 0
    latest = ecu.latest
    latest[I_ENGINE1_AGE_S] = _age(t_s, ecu.arrival_s, ecu.fast)
    latest[I_ENGINE2_AGE_S] = _age(t_s, ecu.arrival_s, ecu.slow)
    ecu_controller_step(ecu.state, ecu.cal, latest, ecu.out, t_s, dg)
    values = ecu.values
    for c in range(ecu.cmd_slots.shape[0]):
        value = ecu.out[ecu.cmd_slots[c, 1]]
        lo = ecu.cmd_limits[c, 0]
        hi = ecu.cmd_limits[c, 1]
        values[ecu.cmd_slots[c, 0]] = lo if not value >= lo else (hi if value > hi else value)
    if ecu.has_counter != 0:
        values[values.shape[0] - 1] = float(ls[L_ECU_ALIVE])
        ls[L_ECU_ALIVE] = (ls[L_ECU_ALIVE] + 1) % ecu.modulus
    raw = np.int64(ecu.base)
    for r in range(ecu.enc_i.shape[0]):
        code = np.int64(np.rint((values[ecu.enc_i[r, 2]] - ecu.enc_f[r, 1]) / ecu.enc_f[r, 0]))
        raw |= (code & ecu.enc_i[r, 1]) << ecu.enc_i[r, 0]
    for b in range(ecu.length):
        ecu.payload[b] = np.uint8((raw >> np.int64(8 * b)) & 0xFF)
    ls[L_ECU_SENT] += 1
    log_frame(log, ls, k, np.int64(LOG_COMMAND), ecu.payload, ecu.length)
    diag_send(k, t_s, dg, ls, log)


@njit(cache=True, inline="always")
def _timed_out(ls: np.ndarray, now_ns: int) -> bool:
    """:meth:`hil.io.rx.CommandReceiver._check_timeout`."""
    if ls[L_LAST_VALID_NS] == NONE:
        return True
    if now_ns - ls[L_LAST_VALID_NS] > ls[L_TIMEOUT_NS]:
        if ls[L_TIMED_OUT] == 0:
            ls[L_TIMED_OUT] = 1
            ls[L_TIMEOUTS] += 1
            ls[L_HIL_ALIVE_LAST] = NONE
        return True
    return False


@njit(cache=True, inline="always")
def _receive(now_ns: int, ecu: EcuArrays, rx: RxArrays, ls: np.ndarray) -> None:
    """:meth:`hil.io.rx.CommandReceiver._handle` for the ECU's command frame."""
    ls[L_RX_RECEIVED] += 1
    vals = rx.values
    raw = _unpack_le(ecu.payload, ecu.length)
    _decode(raw, rx.dec_i, rx.dec_f, np.int64(0), rx.dec_i.shape[0], vals)
    if rx.has_counter != 0:
        counter = np.int64(vals[N_CMD])
        if ls[L_LAST_VALID_NS] != NONE and now_ns - ls[L_LAST_VALID_NS] > ls[L_TIMEOUT_NS]:
            ls[L_HIL_ALIVE_LAST] = NONE
        last = ls[L_HIL_ALIVE_LAST]
        ls[L_HIL_ALIVE_LAST] = counter
        if last != NONE and counter != (last + 1) % rx.modulus:
            ls[L_RX_STALE] += 1
            ls[L_REJECTED] += 1
            return
    n_clamped = 0
    for f in range(N_CMD):
        v = vals[f]
        lo = rx.limits[f, 0]
        hi = rx.limits[f, 1]
        if not lo <= v <= hi:
            v = hi if v > hi else lo
            rx.clamped[f] += 1
            n_clamped += 1
        rx.latest[f] = v
    if n_clamped:
        ls[L_RX_OOR] += 1
    ls[L_RX_ACCEPTED] += 1
    ls[L_HAVE_CMD] = 1
    ls[L_APPLIED] = 0
    ls[L_LAST_VALID_NS] = now_ns
    ls[L_TIMED_OUT] = 0


@njit(cache=True, inline="always")
def _apply_command(u: np.ndarray, rx: RxArrays) -> None:
    """:meth:`hil.io.actuators.ActuatorModel.apply` of the latest command, the open-loop slots,
    and the ``cmd_*`` columns."""
    cmd = rx.latest
    pw_ms = cmd[0]  # Commands order: pulse width, SOI, spark, EGR, IAC
    soi = cmd[1]
    spark = cmd[2]
    egr_pct = cmd[3]
    iac_pct = cmd[4]
    n_codes = rx.egr_area_m2.shape[0]
    code = min(max(np.floor(egr_pct / 100.0 * (n_codes - 1) + 0.5), 0.0), float(n_codes - 1))
    u[U_FUEL_PER_PULSE_KG] = lookup1d(rx.act_tables, rx.act_offsets, 0, pw_ms) * rx.act_scalars[0]
    u[U_PW_S] = pw_ms * 1e-3
    u[U_SOI_IVC_DEG] = soi
    u[U_SPARK_DEG] = spark
    u[U_SPARK_MBT] = 0.0
    u[U_EGR_CDA_M2] = rx.egr_area_m2[int(code)]
    u[U_IAC_FLOW_STD_KG_S] = lookup1d(rx.act_tables, rx.act_offsets, 1,
                                      iac_pct / 100.0 * rx.act_scalars[1])
    u[U_IDEAL_AF] = 0.0
    for j in range(rx.ol_slots.shape[0]):
        u[rx.ol_slots[j]] = rx.ol_values[j]
    c = rx.cmd_columns  # CMD_COLUMNS order: pulse width, spark, SOI, EGR, IAC
    c[0] = pw_ms
    c[1] = spark
    c[2] = soi
    c[3] = egr_pct
    c[4] = iac_pct


@njit(cache=True, inline="always")
def _service(k: int, u: np.ndarray, ecu: EcuArrays, rx: RxArrays, ls: np.ndarray,
             log: LogArrays) -> None:
    """:meth:`hil.io.command_input.CommandInput.service` right after the ECU's frame went out."""
    now_ns = k * ls[L_DT_NS]
    _receive(now_ns, ecu, rx, ls)  # the one frame in the queue (max_rx_frames >= 1)
    _timed_out(ls, now_ns)
    if ls[L_HAVE_CMD] == 0 or _timed_out(ls, now_ns):
        if ls[L_FAIL_SAFE] == 0 and ls[L_HAVE_CMD] != 0:
            ls[L_FAIL_SAFE] = 1
            ls[L_FS_ENTRIES] += 1
            rx.cmd_columns[5] = 1.0
            add_event(log, ls, np.int64(EV_FAIL_SAFE_ENTERED), k, np.int64(0))
        for j in range(rx.fs_slots.shape[0]):
            u[rx.fs_slots[j]] = rx.fs_values[j]
        ls[L_APPLIED] = 0
        return
    if ls[L_FAIL_SAFE] != 0:
        ls[L_FAIL_SAFE] = 0
        rx.cmd_columns[5] = 0.0
        kind = EV_FAIL_SAFE_LEFT if ls[L_FS_ENTRIES] else EV_ECU_ONLINE
        add_event(log, ls, np.int64(kind), k, np.int64(0))
    if ls[L_APPLIED] != 0:
        return
    _apply_command(u, rx)
    ls[L_APPLIED] = 1


@njit(cache=True)
def run(plant: PlantArrays, sensor: SensorArrays, scen: ScenarioArrays, active: ActiveInputs,
        record: RecordArrays, counters: np.ndarray, tx: TxArrays, ecu: EcuArrays, rx: RxArrays,
        dg: DiagArrays, ls: np.ndarray, log: LogArrays) -> int:
    """Run the lockstep loop from ``counters[C_STEP]`` to step ``ls[L_N_TOTAL]``.

    :returns: the worst plant status; ``STATUS_NONFINITE`` or worse ended the run early (the
        counters hold the last good step).
    """
    n_total = ls[L_N_TOTAL]
    every = ls[L_ECU_EVERY]
    dt_s = plant.dt_s
    # np.int64: not a numba literal (a literal -1 compiles _send_due once more); int(): for mypy
    pending = int(np.int64(-1))
    worst = 0
    while counters[C_STEP] < n_total:
        k = counters[C_STEP]
        if pending >= 0:
            _send_due(pending, sensor.snap, sensor, tx, ecu, rx, ls, log)
            pending = int(np.int64(-1))
        _send_due(k, sensor.state, sensor, tx, ecu, rx, ls, log)
        if k % every == 0:
            _ecu_step(k, k * dt_s, ecu, dg, ls, log)
            _service(k, plant.u, ecu, rx, ls, log)
            diag_take(k, dg, ls, log)  # its events follow the service's (DataPath order)
        stop, pending = plan(k, tx, ls)
        if stop > n_total:
            stop = n_total
            if pending >= n_total:
                pending = int(np.int64(-1))
        counters[C_N_STEPS] = stop - k
        counters[C_SNAP_STEP] = pending
        status = fused_advance(plant, sensor, scen, active, record, counters)
        if status > worst:
            worst = status
        if status >= STATUS_NONFINITE:
            ls[L_STOPPED_STATUS] = status
            return worst
        if status == STATUS_STALLED and ls[L_STALLED] == 0:
            ls[L_STALLED] = 1
            log.stall_time_s[0] = plant.x[X_TIME_S]
            add_event(log, ls, np.int64(EV_ENGINE_STALLED), counters[C_STEP], np.int64(0))
    if pending >= 0 and counters[C_STEP] >= pending:
        _send_due(pending, sensor.snap, sensor, tx, ecu, rx, ls, log)
    return worst
