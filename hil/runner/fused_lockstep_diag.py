"""The ECU's on-board diagnosis in the fused lockstep loop: the step, ``ECU_Diag`` and its decode.

Three pieces of :mod:`hil.runner.fused_lockstep_kernel`'s loop, each the njit twin of the Python
path's object, with the same float operations in the same order (``tests/runner/
test_fused_lockstep_diag.py`` compares every log column, the events and the bus log):

- the controller step with the diagnosis in front (:func:`ecu_controller_step`): the ECU's own
  :func:`hil.ecu.diagnosis_kernel.ecu_diag_step` (checks, debounce, substitutes, limp home
  feeding the controller) on the :class:`~hil.ecu.diagnosis.Diagnosis` object's own arrays, so
  its codes, timers and history are the run's after the call; without diagnosis the same call
  with the diagnosis disabled (the controller alone, as
  :meth:`hil.ecu.controller.ReferenceEcu.step_into` runs it);
- the ECU's sender (:func:`diag_send`, :meth:`hil.ecu.diag_sender.DiagSender.due` with
  :meth:`hil.ecu.diagnosis.Diagnosis.frame`): due at its period or at once when the active codes
  change, the first ``mil_codes`` active codes in the order they were set, packed with the
  frame's segment table by :func:`hil.can.layout_kernel.pack`;
- the target's receiver (:func:`diag_take`, :meth:`hil.io.diag_rx.DiagReceiver.take`): the frame
  unpacked by :func:`hil.can.layout_kernel.unpack` into the ``dtc_<code>`` row, each change a
  ``dtc_set`` / ``dtc_cleared`` event at the step that read it, after that step's fail-safe
  events (the data path appends them after the command input's service).

The fast path takes a diagnosis frame whose signals are raw integers (factor 1, offset 0: the
shipped ``ECU_Diag``), not multiplexed, in a classic frame; :func:`unsupported` names anything
else, and the Python path runs it.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
from numba import njit

from hil.can.dtc import DIAGNOSIS, DTC_CODES, DTC_SLOTS, dtc_number
from hil.can.layout import FrameLayout
from hil.can.layout_kernel import N_COLS, pack, unpack
from hil.ecu import diagnosis_kernel as dk
from hil.ecu.diagnosis_kernel import R_ON, R_SEQ, X_LIMP, X_SEQ, ecu_diag_step
from hil.ecu.node import EcuNode
from hil.io.diag_rx import DiagReceiver
from hil.runner.fused_lockstep_bundles import (
    EV_DTC_CLEARED,
    EV_DTC_SET,
    LOG_DIAG,
    LogArrays,
    add_event,
    log_frame,
)

N_DTC: Final = len(DTC_CODES)
#: the value slots of the diagnosis frame (``raw[Q_*]``): the DIAGNOSIS quantities in order
Q_COUNT, Q_MIL, Q_LIMP, Q_DTC1 = 0, 1, 2, 3
N_Q: Final = len(DIAGNOSIS)
assert tuple(DIAGNOSIS)[Q_DTC1:] == DTC_SLOTS and tuple(DIAGNOSIS)[Q_COUNT] == "dtc_count"
#: ``ist[G_*]``, the int64 state of the diagnosis bundle
(G_DIAG_ON, G_SEND_ON, G_RECV_ON, G_INVALID, G_MIL_CODES, G_COUNT_MAX, G_SIG_SET, G_SIG_SEQ,
 G_SIG_ON, G_ALIVE, G_MODULUS, G_LENGTH, G_SENT, G_LAST_SENT, G_QUEUED, G_RX_RECEIVED,
 G_RX_ACCEPTED, G_DTC_COUNT, G_MIL, G_HIDDEN_MAX) = range(20)
N_G: Final = 20
#: ``fs[F_*]``: the sender's period and next due time, s
F_PERIOD_S, F_DUE_S = 0, 1


class DiagArrays(NamedTuple):
    """The ECU's diagnosis arrays, its ``ECU_Diag`` sender and the target's DTC receiver."""

    # the Diagnosis object's own arrays (hil.ecu.diagnosis_kernel): calibration, state, codes,
    # condition scratch, speed-density calibration, tables (the controller's + the MAP model)
    dc: np.ndarray
    st: np.ndarray
    codes: np.ndarray
    cond: np.ndarray
    sd_cal: np.ndarray
    tables: np.ndarray
    offsets: np.ndarray
    sub: np.ndarray  # float64[N_IN]: the substituted inputs of the latest step
    numbers: np.ndarray  # int64[N_DTC]: the J2012 number of each code, DTC_CODES order
    tx_table: np.ndarray  # int64[r, N_COLS]: ECU_Diag's segment table, sources raw[Q_*]
    raw: np.ndarray  # int64[N_Q]: the frame's raw values (scratch)
    payload: np.ndarray  # uint8[8]: the latest ECU_Diag
    fs: np.ndarray  # float64[2]: F_*
    rx_table: np.ndarray  # int64[r, N_COLS]: the receiver's table of the mapped quantities
    rx_raw: np.ndarray  # int64[N_Q]
    has_q: np.ndarray  # int64[N_Q]: 1 where the map names the quantity
    row: np.ndarray  # float64[N_DTC]: the receiver's row (NaN before the first frame)
    columns: np.ndarray  # the record's dtc_* columns (a view of ``extra``; empty: none)
    active: np.ndarray  # int64[N_DTC] scratch
    ist: np.ndarray  # int64[N_G]: G_*


def _raw_signals(layout: FrameLayout, names: list[str]) -> bool:
    sigs = [layout.signal(n) for n in names]
    return all(s.scale == 1.0 and s.offset == 0.0 and not s.is_float for s in sigs)


def unsupported(node: EcuNode, receiver_diag: DiagReceiver | None, max_rx: int) -> str | None:
    """Why the run's diagnosis needs the Python data path, or None.

    :param node: the run's ECU node.
    :param receiver_diag: the target's diagnosis receiver (None: the map has no ECU_Diag).
    :param max_rx: ``io.max_rx_frames_per_tick``.
    """
    sender = node._diag
    if sender is None:
        return None
    mf = node.map.diag_frame
    assert mf is not None and receiver_diag is not None
    layout = mf.layout
    if layout.length > 8 or layout.selector is not None:
        return f"diagnosis frame {layout.name}: CAN FD or multiplexed"
    names = [ms.signal.name for ms in mf.signals] + ([mf.counter.name] if mf.counter else [])
    if not _raw_signals(layout, names):
        return f"diagnosis frame {layout.name}: a signal with a factor or offset"
    n_codes = node.ecu.diagnosis.cal.mil_codes if node.ecu.diagnosis is not None else 0
    if any(DTC_SLOTS.index(q) >= n_codes for q in sender.quantities if q in DTC_SLOTS):
        return "ecu.diagnosis.mil_codes: fewer codes than the diagnosis frame's code slots"
    if max_rx < 2:
        return "io.max_rx_frames_per_tick < 2 (the command and ECU_Diag arrive in one step)"
    if receiver_diag._pending:
        return "DTC transitions not yet taken"
    return None


def diag_arrays(node: EcuNode, receiver_diag: DiagReceiver | None,
                columns: np.ndarray) -> DiagArrays:
    """The bundle of a run: the node's diagnosis and sender, the target's receiver.

    :param node: the run's ECU node (:func:`unsupported` returned None).
    :param receiver_diag: the target's diagnosis receiver, or None.
    :param columns: the record's ``dtc_*`` columns (a view of the data path's ``extra``).
    """
    diag = node.ecu.diagnosis
    sender = node._diag
    ist = np.zeros(N_G, dtype=np.int64)
    fs = np.zeros(2)
    if diag is not None:
        dc, st, codes, cond = diag._dc, diag._st, diag._codes, diag._cond
        sd_cal, tables, offsets, sub = diag._sd_cal, diag._tables, diag._offsets, diag.substituted
        ist[G_DIAG_ON], ist[G_INVALID] = 1, node.ecu.invalid_frames
        ist[G_MIL_CODES] = diag.cal.mil_codes
    else:  # the diagnosis step disabled (dc[D_ENABLED] = 0: the inputs pass through), on the
        # controller's own tables: one compiled loop and one controller call site for both
        dc, st, codes, cond = np.zeros(dk.N_DCAL), np.zeros(dk.N_X), np.zeros((dk.N_R, N_DTC)), \
            np.zeros(N_DTC)
        sd_cal, tables, offsets = np.zeros(1), node.ecu._tables, node.ecu._offsets
        sub = np.zeros(len(node._latest))
    tx_table = rx_table = np.zeros((0, N_COLS), dtype=np.int64)
    has_q = np.zeros(N_Q, dtype=np.int64)
    mf = node.map.diag_frame
    if sender is not None and mf is not None:
        by_q = {ms.quantity: ms.signal.name for ms in mf.signals}
        q_index = {q: i for i, q in enumerate(DIAGNOSIS)}
        sources = {by_q[q]: q_index[q] for q in sender.quantities}
        counter = mf.counter.name if mf.counter is not None else None
        # no saturation: the bit mask wraps, as ScaledCodec.encode's does
        i64 = np.iinfo(np.int64)
        wide = {name: (int(i64.min), int(i64.max)) for name in sources}
        tx_table = mf.layout.table(sources, counter=counter, saturate=wide)
        ist[G_SEND_ON] = 1
        ist[G_COUNT_MAX] = int(sender._count_max)
        ist[G_SIG_SET] = int(sender._signature is not None)
        ist[G_SIG_SEQ], ist[G_SIG_ON] = sender._signature or (-1, -1)
        ist[G_ALIVE], ist[G_MODULUS] = sender._alive, sender._modulus
        ist[G_LENGTH] = mf.layout.length
        fs[:] = sender.period_s, sender._due_s
    if receiver_diag is not None and sender is not None and mf is not None:
        by_q = {ms.quantity: ms.signal.name for ms in mf.signals}
        mapped = {by_q[q]: i for i, q in enumerate(DIAGNOSIS) if q in by_q}
        rx_table = mf.layout.table(mapped)
        for i, q in enumerate(DIAGNOSIS):
            has_q[i] = int(q in by_q)
        ist[G_RECV_ON] = 1
        ist[G_DTC_COUNT], ist[G_MIL] = receiver_diag.dtc_count, int(receiver_diag.mil)
        ist[G_HIDDEN_MAX] = receiver_diag.hidden_max
    row = receiver_diag.row if receiver_diag is not None else np.full(N_DTC, np.nan)
    return DiagArrays(
        dc, st, codes, cond, sd_cal, tables, offsets, sub,
        np.array([dtc_number(c) for c in DTC_CODES], dtype=np.int64), tx_table,
        np.zeros(N_Q, dtype=np.int64), np.zeros(8, dtype=np.uint8), fs, rx_table,
        np.zeros(N_Q, dtype=np.int64), has_q, row, columns, np.zeros(N_DTC, dtype=np.int64), ist)


def write_back(node: EcuNode, receiver_diag: DiagReceiver | None, dg: DiagArrays,
               dt_s: float) -> None:
    """The sender's and receiver's state and counts into their Python objects (the diagnosis
    arrays, the receiver's row and the record columns were updated in place)."""
    sender = node._diag
    ist = dg.ist
    if sender is None:
        return
    n_sent = int(ist[G_SENT])
    node.counts["diag_sent"] += n_sent
    sender._alive = int(ist[G_ALIVE])
    sender._due_s = float(dg.fs[F_DUE_S])
    if ist[G_SIG_SET]:
        sender._signature = (int(ist[G_SIG_SEQ]), int(ist[G_SIG_ON]))
    if n_sent:
        sender.msg.data = bytearray(dg.payload[: int(ist[G_LENGTH])].tobytes())
        sender.msg.timestamp = int(ist[G_LAST_SENT]) * dt_s
    if receiver_diag is not None:
        c = receiver_diag.counters
        c["received"] += int(ist[G_RX_RECEIVED])
        c["accepted"] += int(ist[G_RX_ACCEPTED])
        receiver_diag.dtc_count = int(ist[G_DTC_COUNT])
        receiver_diag.mil = bool(ist[G_MIL])
        receiver_diag.hidden_max = int(ist[G_HIDDEN_MAX])


@njit(cache=True, inline="always")
def ecu_controller_step(state: np.ndarray, cal: np.ndarray, inputs: np.ndarray, out: np.ndarray,
                        t_s: float, dg: DiagArrays) -> None:
    """:meth:`hil.ecu.controller.ReferenceEcu.step_into`: the controller behind the diagnosis
    (on the diagnosis' tables: the controller's with the MAP model). With the diagnosis off its
    step is disabled and passes the inputs through bit for bit, so the controller sees what
    :func:`hil.ecu.kernel.ecu_step` alone would."""
    ecu_diag_step(state, cal, inputs, out, t_s, dg.dc, dg.st, dg.codes, dg.cond, dg.sd_cal,
                  dg.tables, dg.offsets, dg.sub, dg.ist[G_INVALID])


@njit(cache=True, inline="always")
def diag_send(k: int, t_s: float, dg: DiagArrays, ls: np.ndarray, log: LogArrays) -> None:
    """``ECU_Diag`` after the ECU's step at step ``k``, when due (:meth:`DiagSender.due`)."""
    ist = dg.ist
    if ist[G_SEND_ON] == 0:
        return
    codes = dg.codes
    seq = np.int64(dg.st[X_SEQ])
    n_on = 0
    for c in range(N_DTC):
        if codes[R_ON, c] != 0.0:
            n_on += 1
    changed = ist[G_SIG_SET] == 0 or seq != ist[G_SIG_SEQ] or n_on != ist[G_SIG_ON]
    if t_s < dg.fs[F_DUE_S] - 1e-9 and not changed:
        return
    ist[G_SIG_SET] = 1
    ist[G_SIG_SEQ] = seq
    ist[G_SIG_ON] = n_on
    dg.fs[F_DUE_S] = t_s + dg.fs[F_PERIOD_S]
    raw = dg.raw
    raw[Q_COUNT] = min(n_on, ist[G_COUNT_MAX])
    raw[Q_MIL] = 1 if n_on > 0 else 0
    raw[Q_LIMP] = 1 if dg.st[X_LIMP] != 0.0 else 0
    # the first mil_codes active codes in the order they were set (Diagnosis.frame), 0 = none
    last = -np.inf
    for j in range(N_Q - Q_DTC1):
        raw[Q_DTC1 + j] = 0
        if j >= ist[G_MIL_CODES]:
            continue
        best = -1
        for c in range(N_DTC):
            if codes[R_ON, c] != 0.0 and codes[R_SEQ, c] > last and (
                    best < 0 or codes[R_SEQ, c] < codes[R_SEQ, best]):
                best = c
        if best >= 0:
            raw[Q_DTC1 + j] = dg.numbers[best]
            last = codes[R_SEQ, best]
    n = ist[G_LENGTH]
    pack(raw, dg.tx_table, ist[G_ALIVE], dg.payload[:n])
    if ist[G_MODULUS] != 0:
        ist[G_ALIVE] = (ist[G_ALIVE] + 1) % ist[G_MODULUS]
    ist[G_SENT] += 1
    ist[G_LAST_SENT] = k
    ist[G_QUEUED] = 1  # the target reads it in this step's drain, after the command
    log_frame(log, ls, k, np.int64(LOG_DIAG), dg.payload, n)


@njit(cache=True, inline="always")
def diag_take(k: int, dg: DiagArrays, ls: np.ndarray, log: LogArrays) -> None:
    """The target's decode of the queued ``ECU_Diag`` (:meth:`DiagReceiver.take`), its DTC
    transitions as events at step ``k``, and the record's ``dtc_*`` columns."""
    ist = dg.ist
    if ist[G_QUEUED] == 0:
        return
    ist[G_QUEUED] = 0
    if ist[G_RECV_ON] == 0:
        return
    ist[G_RX_RECEIVED] += 1
    ist[G_RX_ACCEPTED] += 1  # the ECU's own frame: always the layout's length
    raw = dg.rx_raw
    unpack(dg.payload[: ist[G_LENGTH]], dg.rx_table, raw)
    active = dg.active
    for c in range(N_DTC):
        active[c] = 0
    n_active = 0
    for j in range(Q_DTC1, N_Q):
        number = raw[j] if dg.has_q[j] != 0 else 0
        if number == 0:
            continue
        for c in range(N_DTC):
            if dg.numbers[c] == number:
                if active[c] == 0:
                    n_active += 1
                active[c] = 1
                break
    ist[G_DTC_COUNT] = raw[Q_COUNT] if dg.has_q[Q_COUNT] != 0 else n_active
    ist[G_MIL] = (1 if raw[Q_MIL] != 0 else 0) if dg.has_q[Q_MIL] != 0 else (
        1 if n_active > 0 else 0)
    ist[G_HIDDEN_MAX] = max(ist[G_HIDDEN_MAX], ist[G_DTC_COUNT] - (N_Q - Q_DTC1))
    row = dg.row
    for c in range(N_DTC):
        on = active[c] != 0
        if on != (row[c] == 1.0):
            add_event(log, ls, np.int64(EV_DTC_SET if on else EV_DTC_CLEARED), k, c)
        row[c] = 1.0 if on else 0.0
    cols = dg.columns
    for c in range(cols.shape[0]):
        cols[c] = row[c]
