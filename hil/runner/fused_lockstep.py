"""Lockstep at plant speed: the whole lockstep run in one njit call, when nothing needs Python.

:func:`unsupported` is the predicate of the fast path: it names the first thing of a run that
needs the Python data path (:class:`hil.runner.offline._Lockstep`, the reference), or returns
None. :func:`run_fused` then builds the bundles of :mod:`hil.runner.fused_lockstep_kernel` from
the run's own objects (the data path, the ECU node, the codec, the actuator model), runs the
kernel once, and writes everything back: the record, the plant and sensor state, the schedule
and counters of both sides, the events, and the bus log (python-can's writers, from the frames
the kernel kept in arrays, stamped in virtual time). The ECU's Python-level behaviour stays the
reference: ``tests/runner/test_fused_lockstep.py`` compares every log column of both paths.

The fast path covers the shipped contract and any DBC like it: classic-CAN frames of Intel
integer signals (up to 63 bits) for what the ECU decodes and encodes, one command frame, every
HIL frame with a period, and no scenario actuator inputs (writer 3 of
:mod:`hil.io.command_input`). It runs the ECU's on-board diagnosis (on by default) and its
``ECU_Diag`` frame with the target's ``dtc_*`` columns and events
(:mod:`hil.runner.fused_lockstep_diag`), and a narrowband or wideband EGO alike (the wideband
lambda is a sensor-kernel signal; the ECU's decoder folds an AFR into lambda). Faults, bus
faults, E2E protection and multiplexed sensor frames take the Python path.
"""

from __future__ import annotations

from typing import Any

import can
import numpy as np

from hil.can.dtc import DTC_CODES
from hil.can.layout_kernel import N_COLS
from hil.can.scaled import PagedCodec
from hil.ecu import layout as elay
from hil.ecu.node import EcuNode
from hil.io import sensor_kernel as sk
from hil.io.actuators import Commands
from hil.io.diag_rx import DiagReceiver
from hil.runner import fused_lockstep_bundles as fb
from hil.runner import fused_lockstep_diag as fd
from hil.runner import fused_lockstep_kernel as fk
from hil.runner.datapath import N_EXTRA, DataPath
from hil.runner.fused import C_ROW, C_STEP, PlantArrays

#: False sends every lockstep run through the Python data path (the reference; for tests)
ENABLED = True


def _scaled_rows(codec: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """The (int, float) decode rows of a :class:`~hil.can.scaled.ScaledCodec`, None when it is
    not all Intel integer signals of a classic frame (or a mask does not fit int64)."""
    if codec._any_be or codec._float or codec.length > 8:
        return None
    rows_i, rows_f = [], []
    for shift, mask, sign_bit, scale, offset, position in codec._le_slots:
        if mask >= 1 << 63 or shift + mask.bit_length() > 64:
            return None
        rows_i.append((shift, mask, sign_bit, position))
        rows_f.append((scale, offset))
    return (np.array(rows_i, dtype=np.int64).reshape(-1, 4),
            np.array(rows_f, dtype=np.float64).reshape(-1, 2))


def unsupported(dp: DataPath, node: EcuNode) -> str | None:
    """Why this lockstep run needs the Python data path, or None for the fused one.

    :param dp: the run's data path, initialised, before its first step.
    :param node: the run's ECU node.
    """
    if not ENABLED:
        return "fused lockstep disabled"
    if dp.has_actuator_inputs:
        return "the scenario drives actuators directly"
    if dp.needs_python_path:
        return "faults or E2E configured"
    diag = fd.unsupported(node, dp.receiver.diag, dp.io.max_rx_frames_per_tick)
    if diag is not None:
        return diag
    codec = dp.codec
    if len(codec.command_frames) != 1:
        return "not exactly one command frame"
    if dp.receiver.latest is not None or dp.io.max_rx_frames_per_tick < 1:
        return "the command input is not fresh"
    if any(p <= 0 for p in dp.transmitter.period_ns):
        return "a HIL frame without a period"
    if any(f.dbc.length > 8 for f in codec.tx_frames):
        return "a CAN FD frame"
    rx = next(iter(codec.command_frames.values()))
    if rx.length > 8 or _scaled_rows(rx.packer) is None:
        return f"command frame {rx.name}: not Intel integer signals"
    if node._command.length > 8 or _scaled_rows(node._cmd_packer) is None:
        return "the ECU's command encoder: not Intel integer signals"
    for layout, dec, _first in node._sensor_frames:
        if isinstance(dec, PagedCodec) or _scaled_rows(dec) is None:
            return f"sensor frame {layout.name}: not Intel integer signals"
    if node._cmd_base >= 1 << 64:
        return "command frame base payload"
    return None


def _rows(parts: list[np.ndarray], width: int, dtype: Any) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate row blocks; return them and the start of each block (plus the end)."""
    starts = np.zeros(len(parts) + 1, dtype=np.int64)
    for i, p in enumerate(parts):
        starts[i + 1] = starts[i] + p.shape[0]
    data = np.concatenate(parts) if parts else np.zeros((0, width), dtype=dtype)
    return np.ascontiguousarray(data.reshape(-1, width).astype(dtype)), starts


def _noise(dp: DataPath, rows: int) -> np.ndarray:
    """The next ``rows`` ADC dither rows of the sensor model, in its generator's order."""
    sens = dp.sensors
    out = np.zeros((rows, sk.N_ADC))
    if not sens.noise_on:
        return out
    block = sens._noise_block
    left = block[sens._noise_row:]  # the rest of a block drawn already
    n = min(rows, left.shape[0])
    out[:n] = left[:n]
    if rows > n:
        # whole blocks, as the model draws them (the doubles do not depend on the block size)
        n_blocks = -(-(rows - n) // block.shape[0])
        fresh = np.empty((n_blocks * block.shape[0], sk.N_ADC))
        sens._rng.random(out=fresh)
        fresh -= 0.5
        out[n:] = fresh[: rows - n]
    return out


def _pack_tables(*tables: Any) -> tuple[np.ndarray, np.ndarray]:
    """1-D lookups (``x``, ``y`` tuples) packed as :mod:`hil.ecu.tables` reads them (T 0, 1, ...)."""
    flat: list[float] = []
    offsets = np.full(elay.N_TABLES * elay.TB_STRIDE, -1, dtype=np.int64)
    for t, table in enumerate(tables):
        base = t * elay.TB_STRIDE
        offsets[base + elay.TB_X] = len(flat)
        offsets[base + elay.TB_NX] = len(table.x)
        flat.extend(table.x)
        offsets[base + elay.TB_Y] = len(flat)
        offsets[base + elay.TB_NY] = len(table.y)
        flat.extend(table.y)
    return np.array(flat, dtype=np.float64), offsets


def _u_writes(write: Any, n_u: int) -> tuple[np.ndarray, np.ndarray]:
    """The slots and values a writer of ``u`` sets (it is run on a NaN-filled copy)."""
    u = np.full(n_u, np.nan)
    write(u)
    slots = np.flatnonzero(~np.isnan(u)).astype(np.int64)
    return slots, u[slots].copy()


def run_fused(dp: DataPath, node: EcuNode, n_total: int, ecu_every: int,
              writer: can.Listener | None) -> None:
    """Run the lockstep loop to global step ``n_total`` in one njit call; write everything back.

    :param dp: the run's data path, initialised (:func:`unsupported` returned None).
    :param node: the run's ECU node.
    :param n_total: the global step to stop at.
    :param ecu_every: model steps per ECU step.
    :param writer: python-can writer of the bus log (None: no bus log).
    :raises ModelError: when the plant state becomes non-finite or leaves its pressure range.
    """
    codec, tr, cmd_in = dp.codec, dp.transmitter, dp.commands
    frames = codec.tx_frames
    n_tx = len(frames)
    span_ns = (n_total - dp.step_index) * dp.dt_ns
    due_cap = [span_ns // f.period_ns + 2 for f in frames]
    n_sensor = len(codec.sensor_frames)
    # ---- the HIL's transmit side
    tables, table_rows = _rows([f.table for f in frames], N_COLS, np.int64)
    meas_mask = np.zeros((n_tx, sk.N_M), dtype=np.int64)
    for i, pages in enumerate(dp.output._frame_meas):
        for m in pages[0]:  # a plain frame has one page (a multiplexed one: the Python path)
            meas_mask[i, m] = 1  # meas column = measured index (hil.io.sensor_output)
    if tr._next_due_ns is None:
        tr.start(dp.step_index * dp.dt_ns)
    assert tr._next_due_ns is not None
    tx = fb.TxArrays(
        np.array(tr.period_ns, dtype=np.int64), np.array(tr._next_due_ns, dtype=np.int64),
        table_rows, tables, np.array([f.counter_value for f in frames], dtype=np.int64),
        np.array([f.counter_modulus for f in frames], dtype=np.int64),
        np.array([1 if i < n_sensor else 0 for i in range(n_tx)], dtype=np.int64), meas_mask,
        np.zeros((n_tx, 2), dtype=np.int64), np.zeros((n_tx, 8), dtype=np.uint8),
        np.array([f.dbc.length for f in frames], dtype=np.int64),
        _noise(dp, sum(due_cap[:n_sensor]) + 2), np.zeros(sk.N_C, dtype=np.int64),
        dp.sensors.measured, np.zeros(5, dtype=np.int64),
    )
    # ---- the ECU
    kind = np.full(n_tx, fb.ECU_IGNORE, dtype=np.int64)
    arrival_index = np.zeros(n_tx, dtype=np.int64)
    dec_i_parts, dec_f_parts = [], []
    status = node._status
    for i, f in enumerate(frames):
        entry = node._rx.get(f.frame_id)
        rows = (np.zeros((0, 4), np.int64), np.zeros((0, 2)))
        if entry is not None and entry[0] == f.dbc.is_extended:
            kind[i], arrival_index[i] = fb.ECU_DECODE, entry[2]
            rows = _scaled_rows(entry[1]) or rows
        elif (status is not None and f.frame_id == status.frame_id
              and f.dbc.is_extended == status.is_extended):
            kind[i] = fb.ECU_STATUS
        dec_i_parts.append(rows[0])
        dec_f_parts.append(rows[1])
    dec_i, dec_rows = _rows(dec_i_parts, 4, np.int64)
    dec_f, _ = _rows(dec_f_parts, 2, np.float64)
    enc = _scaled_rows(node._cmd_packer)
    assert enc is not None
    base = node._cmd_base - (1 << 64) if node._cmd_base >= 1 << 63 else node._cmd_base
    ref = node.ecu
    arrival = np.array(node._arrival, dtype=np.float64)
    ecu = fb.EcuArrays(
        kind, arrival_index, dec_rows, dec_i, dec_f, arrival, np.zeros(len(arrival), np.int64),
        np.array(node._fast, dtype=np.int64), np.array(node._slow, dtype=np.int64),
        ref._state, ref._cal, node._latest, ref.out,
        np.array([(i, fld) for i, fld, _, _ in node._cmd_slots], np.int64).reshape(-1, 2),
        np.array([(lo, hi) for _, _, lo, hi in node._cmd_slots], np.float64).reshape(-1, 2),
        np.ascontiguousarray(enc[0][:, [0, 1, 3]]), enc[1],
        np.zeros(len(node._cmd_values), np.float64), int(base), int(node._has_counter),
        int(node._alive_modulus), int(node._command.length), np.zeros(8, dtype=np.uint8),
    )
    # ---- the HIL's command input
    rxf = next(iter(codec.command_frames.values()))
    rx_rows = _scaled_rows(rxf.packer)
    assert rx_rows is not None
    act = cmd_in.actuators
    act_tables, act_offsets = _pack_tables(act._injector, act._iac)
    n_u = dp.u.shape[0]
    fs_slots, fs_values = _u_writes(
        lambda u: act.apply_fail_safe(u, cmd_in._fail_safe_cfg), n_u)
    n_meas = len(sk.MEASURED_SIGNALS)
    rx = fb.RxArrays(
        rx_rows[0], rx_rows[1], np.array(rxf.values, dtype=np.float64),
        int(rxf.counter is not None), int(rxf.counter_modulus),
        np.array(list(act.limits.values()), dtype=np.float64),
        np.zeros(fb.N_CMD, dtype=np.int64), np.zeros(fb.N_CMD), act_tables, act_offsets,
        np.array([act._flow_scale, act._iac_full_counts]),
        np.array(act._egr_area_by_code, dtype=np.float64),
        cmd_in._ol_slots.astype(np.int64), cmd_in._u_open_loop[cmd_in._ol_slots].copy(),
        fs_slots, fs_values, dp.extra[n_meas:], dp.extra[:n_meas],
    )
    # ---- the run state, the frame log and the events
    ls = np.zeros(fb.N_LS, dtype=np.int64)
    ls[fb.L_N_TOTAL], ls[fb.L_ECU_EVERY], ls[fb.L_DT_NS] = n_total, ecu_every, dp.dt_ns
    ls[fb.L_STALLED] = int(dp.engine.stall_time_s is not None)
    ls[fb.L_FAIL_SAFE] = int(cmd_in.fail_safe)
    ls[fb.L_FS_ENTRIES] = cmd_in.fail_safe_entries
    ls[fb.L_LAST_VALID_NS] = ls[fb.L_HIL_ALIVE_LAST] = fb.NONE
    ls[fb.L_TIMEOUT_NS] = dp.receiver.timeout_ns
    ls[fb.L_ECU_ALIVE] = node._alive
    ls[fb.L_REJECTED] = dp.receiver.rejected_total()
    ls[fb.L_TICK_MASK] = codec._tick_mask
    ls[fb.L_RECORD_FRAMES] = int(writer is not None)
    n_ecu = (n_total - dp.step_index) // ecu_every + 2
    dg = fd.diag_arrays(node, dp.receiver.diag, dp.extra[N_EXTRA:N_EXTRA + len(dp.dtc_columns)])
    sends_diag = int(dg.ist[fd.G_SEND_ON])
    cap = sum(due_cap) + n_ecu * (1 + sends_diag) if writer is not None else 1
    # per ECU step: one command-input event, and up to 6 DTC changes (3 codes out, 3 in)
    n_events = n_ecu * (1 + 6 * sends_diag) + 4
    log = fb.LogArrays(np.zeros(cap, np.int64), np.zeros(cap, np.int64),
                       np.zeros((cap, 8), np.uint8), np.zeros((n_events, 3), np.int64),
                       np.zeros(1))
    # ---- the loop
    st = dp.engine.st
    plant = PlantArrays(st.x, st.hist, dp._pf, dp._pt, dp._pi, dp.u, dp.y, dp.dt_s)
    c = dp._counters
    c[C_STEP], c[C_ROW] = dp.step_index, dp.rec_row
    fk.run(plant, dp._sensor, dp._scen, dp._active, dp._record, c, tx, ecu, rx, dg, ls, log)
    dp.step_index, dp.rec_row = c.item(C_STEP), c.item(C_ROW)
    _write_back(dp, node, tx, ecu, rx, ls, log)
    fd.write_back(node, dp.receiver.diag, dg, dp.dt_s)
    if writer is not None:
        _write_bus_log(dp, node, writer, log, int(ls[fb.L_N_LOG]))
    if ls[fb.L_STOPPED_STATUS]:
        dp.engine.check(int(ls[fb.L_STOPPED_STATUS]))  # raises ModelError


_EVENT_TEXT = {
    fb.EV_ECU_ONLINE: ("ecu_online", "first valid ECU command at t = {:.4f} s"),
    fb.EV_FAIL_SAFE_ENTERED: ("fail_safe_entered",
                              "fail-safe entered at t = {:.4f} s (no valid ECU command)"),
    fb.EV_FAIL_SAFE_LEFT: ("fail_safe_left",
                           "fail-safe left at t = {:.4f} s (valid ECU commands again)"),
}


def _write_back(dp: DataPath, node: EcuNode, tx: fb.TxArrays, ecu: fb.EcuArrays,
                rx: fb.RxArrays, ls: np.ndarray, log: fb.LogArrays) -> None:
    """The kernel's counts and state into the Python objects (the run's report reads them)."""
    tr, cmd_in, rcv = dp.transmitter, dp.commands, dp.receiver
    tr._next_due_ns = tx.next_due_ns.tolist()
    for i, f in enumerate(dp.codec.tx_frames):
        f.counter_value = int(tx.counter[i])
        f.message.data[:] = tx.payload[i, : f.dbc.length].tobytes()
        cnt = tr.counters[f.name]
        cnt["due"] += int(tx.counts[i, 0])
        cnt["sent"] += int(tx.counts[i, 1])
    rxf = next(iter(dp.codec.command_frames.values()))
    rc = rcv.counters[rxf.name]
    rc["received"] += int(ls[fb.L_RX_RECEIVED])
    rc["accepted"] += int(ls[fb.L_RX_ACCEPTED])
    rc["stale_counter"] += int(ls[fb.L_RX_STALE])
    rc["out_of_range"] += int(ls[fb.L_RX_OOR])
    for name, n in zip(Commands._fields, rx.clamped.tolist(), strict=True):
        cmd_in.actuators.clamped[name] += n
    if ls[fb.L_HAVE_CMD]:
        rcv.latest = Commands(*rx.latest.tolist())
    if ls[fb.L_LAST_VALID_NS] != fb.NONE:
        rcv.last_valid_ns = int(ls[fb.L_LAST_VALID_NS])
    rcv.timeouts += int(ls[fb.L_TIMEOUTS])
    rcv._timed_out = bool(ls[fb.L_TIMED_OUT])
    alive = rcv._alive.get(rxf.frame_id)
    if alive is not None:
        last = int(ls[fb.L_HIL_ALIVE_LAST])
        alive.last = None if last == fb.NONE else last
    cmd_in.fail_safe = bool(ls[fb.L_FAIL_SAFE])
    cmd_in.fail_safe_entries = int(ls[fb.L_FS_ENTRIES])
    cmd_in._applied = rcv.latest if ls[fb.L_APPLIED] else None
    node._alive = int(ls[fb.L_ECU_ALIVE])
    node._arrival = ecu.arrival_s.tolist()
    node.counts["received"] += int(ls[fb.L_ECU_RECEIVED])
    node.counts["ignored"] += int(ls[fb.L_ECU_IGNORED])
    node.counts["sent"] += int(ls[fb.L_ECU_SENT])
    if ls[fb.L_ECU_SENT] > 0:
        node._stepped = True
        node._now_s = int(ls[fb.L_LAST_ECU_STEP]) * dp.dt_s
    node._frame.data = bytearray(ecu.payload[: node._command.length].tobytes())
    if ls[fb.L_STATUS_SENT] and node._status is not None:  # informative: the latest status
        i = int(ls[fb.L_STATUS_SENT]) - 1
        node.hil_status.update(node._status.decode(bytes(tx.payload[i, : tx.length[i]])))
    dp.sensors._counts[:] = tx.adc_counts
    dt_s = dp.dt_s
    n_events = int(ls[fb.L_N_EVENTS])
    assert n_events <= log.events.shape[0], "fused lockstep: event capacity"
    for kind, step, arg in log.events[:n_events].tolist():
        if kind in (fb.EV_DTC_SET, fb.EV_DTC_CLEARED):
            dp.events.append(DiagReceiver.event(step * dt_s, step, DTC_CODES[arg],
                                                kind == fb.EV_DTC_SET))
            continue
        if kind == fb.EV_ENGINE_STALLED:
            t = float(log.stall_time_s[0])
            dp.engine.stall_time_s = t
            dp.events.append({"t_s": t, "step": step, "kind": "engine_stalled",
                              "text": f"engine stalled at t = {t:.4f} s"})
            continue
        name, text = _EVENT_TEXT[kind]
        t_s = step * dt_s
        dp.events.append({"t_s": t_s, "step": step, "kind": name, "text": text.format(t_s)})


def _write_bus_log(dp: DataPath, node: EcuNode, writer: can.Listener, log: fb.LogArrays,
                   n: int) -> None:
    """Every frame of the run through the writer, in bus order, stamped in virtual time."""
    frames = dp.codec.tx_frames
    cmd = node._frame
    templates = [(f.message, f.dbc.length) for f in frames]
    by_index = {fb.LOG_COMMAND: (cmd, node._command.length)}
    if node._diag is not None:
        by_index[fb.LOG_DIAG] = (node._diag.msg, len(node._diag.msg.data))
    dt_s = dp.dt_s
    for step, index, data in zip(log.step[:n].tolist(), log.frame[:n].tolist(), log.data[:n],
                                 strict=True):
        tmpl, length = by_index[index] if index < 0 else templates[index]
        writer.on_message_received(can.Message(
            timestamp=step * dt_s, arbitration_id=tmpl.arbitration_id,
            is_extended_id=tmpl.is_extended_id, is_fd=tmpl.is_fd, dlc=tmpl.dlc,
            data=bytearray(data[:length].tobytes()), is_rx=tmpl.is_rx, check=False,
        ))


__all__ = ["ENABLED", "run_fused", "unsupported"]
