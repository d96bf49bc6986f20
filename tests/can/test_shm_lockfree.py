"""hil_shm's lock-free ring (hil/can/_shm_ring.c): writers that die or stall mid-frame, the
choice of writers per segment, and what a process without the compiled ring may join.

A dead or stalled writer is simulated by writing its traces into the segment directly (a claimed
sequence number, a slot's busy mark naming a free node-table entry): a real SIGKILL inside the
few nanoseconds between claim and publish cannot be aimed at. tests/can/test_shm_processes.py
kills real senders.
"""

from __future__ import annotations

import logging
import threading

import can
import pytest

from hil.can.shm import ShmBus
from hil.can.shm_segment import (
    HELPER_ENV,
    SLOT_BUSY,
    SLOT_BYTES,
    W_PUBLISHED,
    W_WRITE_SEQ,
    W_WRITERS,
    WRITERS_FLOCK,
    WRITERS_LOCK_FREE,
    helper_status,
    lock_free_helper,
)

pytestmark = pytest.mark.skipif(lock_free_helper() is None, reason=f"no lock-free ring: {helper_status()}")

FREE_INDEX = 63  # a node-table entry no test attaches that many nodes to reach: "dead"


def _msg(i: int) -> can.Message:
    return can.Message(arbitration_id=0x100 + i, is_extended_id=False, data=bytes([i]))


def _slot_seq_index(bus: ShmBus, k: int) -> int:
    """u64 index of frame k's slot seq word."""
    return (bus._seg.slots_off + ((k - 1) % bus._seg.n_slots) * SLOT_BYTES) // 8


def test_a_new_segment_gets_lock_free_writers(channel: str) -> None:
    with ShmBus(channel) as bus:
        assert bus._seg.u64[W_WRITERS] == WRITERS_LOCK_FREE
        assert bus.channel_info.endswith("lock-free writers)")


def test_a_frame_claimed_by_a_writer_that_died_before_marking_its_slot_is_skipped(
        channel: str, caplog: pytest.LogCaptureFixture) -> None:
    with ShmBus(channel) as tx, ShmBus(channel, stall_timeout_s=0.05) as rx:
        tx.send(_msg(1))
        tx._seg.u64[W_WRITE_SEQ] += 1  # frame 2: claimed by a writer killed right after the claim
        tx.send(_msg(3))
        with caplog.at_level(logging.WARNING, logger="hil.can.shm"):
            got = [rx.recv(5.0) for _ in range(2)]
        assert [m.arbitration_id for m in got if m is not None] == [0x101, 0x103]
        assert rx.stats.frames_lost_stalled == 1 and rx.stats.frames_received == 2
        assert "frame 2 skipped: its writer has not published it for" in caplog.text


def test_a_frame_whose_writer_died_mid_write_is_skipped_without_waiting_for_the_timeout(
        channel: str, caplog: pytest.LogCaptureFixture) -> None:
    # stall_timeout_s of a minute: only the dead writer's busy mark can make rx skip in time
    with ShmBus(channel) as tx, ShmBus(channel, stall_timeout_s=60) as rx:
        k = tx._seg.u64[W_WRITE_SEQ] + 1
        tx._seg.u64[W_WRITE_SEQ] = k  # claimed ...
        tx._seg.u64[_slot_seq_index(tx, k)] = SLOT_BUSY | FREE_INDEX << 48 | k  # ... and marked
        tx.send(_msg(2))
        with caplog.at_level(logging.WARNING, logger="hil.can.shm"):
            got = rx.recv(30.0)
        assert got is not None and got.arbitration_id == 0x102
        assert rx.stats.frames_lost_stalled == 1
        assert f"frame {k} skipped: its writer died before publishing it" in caplog.text


def test_a_sender_takes_over_a_slot_whose_older_writer_died_in_it(channel: str) -> None:
    with ShmBus(channel, ring_size=4) as tx, ShmBus(channel) as rx:
        for i in range(4):  # one lap
            tx.send(_msg(i))
        assert [rx.recv(5.0) is not None for _ in range(4)] == [True] * 4
        k = tx._seg.u64[W_WRITE_SEQ] + 1
        # the slot of frame k is held by the writer of frame k - 4, a lap older, now dead
        tx._seg.u64[_slot_seq_index(tx, k)] = SLOT_BUSY | FREE_INDEX << 48 | (k - 4)
        tx.send(_msg(5))
        got = rx.recv(5.0)
        assert got is not None and got.arbitration_id == 0x105
        assert tx.stats.frames_sent == 5 and rx.stats.frames_lost_stalled == 0


def test_a_sender_behind_a_live_writer_a_lap_older_gives_up_after_the_stall_timeout(channel: str) -> None:
    with ShmBus(channel, ring_size=4, stall_timeout_s=0.02) as tx:
        for i in range(4):
            tx.send(_msg(i))
        k = tx._seg.u64[W_WRITE_SEQ] + 1
        # held by a writer that lives (this very node) and never finishes
        tx._seg.u64[_slot_seq_index(tx, k)] = SLOT_BUSY | tx._seg.node_index << 48 | (k - 4)
        with pytest.raises(can.CanOperationError, match=(
                rf"hil_shm channel {channel}: frame {k} not sent: its slot is still held by node "
                rf"index {tx._seg.node_index}, a writer one ring lap \(4 frames\) older, after "
                r"stall_timeout_s=0.02 s")):
            tx.send(_msg(1))


def test_concurrent_senders_in_threads_keep_one_order_and_rising_stamps(channel: str) -> None:
    n_threads, n_frames = 4, 300
    with ShmBus(channel, receive_own_messages=True) as rx:
        buses = [ShmBus(channel) for _ in range(n_threads)]
        try:
            def run(i: int) -> None:
                for j in range(n_frames):
                    buses[i].send(can.Message(arbitration_id=0x200 + i, is_extended_id=False,
                                              data=j.to_bytes(2, "little")))

            threads = [threading.Thread(target=run, args=(i,)) for i in range(n_threads)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            got = []
            while (m := rx.recv(0)) is not None:
                got.append(m)
            published = rx._seg.u64[W_PUBLISHED]
        finally:
            for b in buses:
                b.shutdown()
    assert len(got) == n_threads * n_frames and rx.stats.frames_lost_overrun == 0
    assert [m.timestamp for m in got] == sorted(m.timestamp for m in got)
    for i in range(n_threads):
        assert [int.from_bytes(m.data, "little") for m in got if m.arbitration_id == 0x200 + i] == \
            list(range(n_frames))
    assert published == n_threads * n_frames


def test_a_process_without_the_ring_cannot_join_lock_free_writers(
        channel: str, monkeypatch: pytest.MonkeyPatch) -> None:
    with ShmBus(channel):
        monkeypatch.setenv(HELPER_ENV, "0")
        with pytest.raises(can.CanInitializationError, match=(
                rf"hil_shm channel {channel}: the live segment has lock-free writers, but this "
                rf"process cannot write that way \(flock writers: {HELPER_ENV}=0\); reinstall hil "
                rf"where a C compiler is present \(pip install -e \.\), or set {HELPER_ENV}=0 for "
                "every node of the channel")):
            ShmBus(channel)


def test_a_process_with_the_ring_joins_flock_writers_as_one_of_them(
        channel: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(HELPER_ENV, "0")
    with ShmBus(channel) as fallback:
        monkeypatch.delenv(HELPER_ENV)
        with ShmBus(channel) as joined:
            assert joined._seg.u64[W_WRITERS] == WRITERS_FLOCK and joined._ring is None
            assert joined.channel_info.endswith("flock writers)")
            joined.send(_msg(1))
            fallback.send(_msg(2))
            got = fallback.recv(5.0)
            assert got is not None and got.arbitration_id == 0x101
            got = joined.recv(5.0)
            assert got is not None and got.arbitration_id == 0x102


def test_the_ring_checks_its_geometry_and_refuses_use_after_release(channel: str) -> None:
    helper = lock_free_helper()
    with ShmBus(channel) as bus:
        seg = bus._seg
        with pytest.raises(ValueError, match="hil_shm ring: geometry does not fit the mapping"):
            helper.Ring(seg.mm, seg.n_slots + 1000, seg.slots_off, seg.flags_off, 64, 0, 1)
        ring = helper.Ring(seg.mm, seg.n_slots, seg.slots_off, seg.flags_off, 64, 0, 1)
        ring.release()
        with pytest.raises(ValueError, match=r"hil_shm ring released \(bus shut down\)"):
            ring.send(1, 0, 0, b"", 0)
