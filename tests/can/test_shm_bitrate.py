"""hil_shm's optional bit-rate model: wire time per frame, serialised frames, load, a full queue."""

from __future__ import annotations

import itertools
import time

import can
import pytest

from hil.can.shm import ShmBus
from hil.can.shm_segment import W_BUS_BUSY_NS
from hil.can.shm_wire import classic_bits, fd_bits, wire_time_ns
from hil.io.busload import frame_bits


@pytest.mark.parametrize("extended", [False, True])
def test_classic_bits_agree_with_the_dbc_bus_load(extended: bool) -> None:
    for n in range(9):
        assert classic_bits(n, extended) == frame_bits(n, extended)
    assert classic_bits(8) == 135 and classic_bits(8, True) == 160


def test_fd_wire_time() -> None:
    assert fd_bits(64) == (34, 678)
    slow = wire_time_ns(64, False, True, False, False, 500_000, 2_000_000)
    fast = wire_time_ns(64, False, True, True, False, 500_000, 2_000_000)
    assert fast == 34 * 2000 + 678 * 500 and slow == (34 + 678) * 2000
    assert wire_time_ns(64, False, True, True, False, 500_000, 500_000) == slow
    assert wire_time_ns(8, False, False, False, True, 500_000, 500_000) == classic_bits(0) * 2000


@pytest.mark.usefixtures("writers")
def test_frames_take_their_wire_time_one_after_another(channel: str) -> None:
    wire_s = classic_bits(8) / 500_000  # 270 µs
    with ShmBus(channel, bitrate=500_000) as tx, ShmBus(channel) as rx:
        assert rx.channel_info == tx.channel_info.replace("node 1", "node 2")
        for i in range(10):
            tx.send(can.Message(arbitration_id=i, is_extended_id=False, data=bytes(8)))
        assert tx._u64[W_BUS_BUSY_NS] == 10 * classic_bits(8) * 2000
        got = []
        while len(got) < 10:
            msg = rx.recv(1.0)
            assert msg is not None
            assert msg.timestamp <= time.monotonic()  # delivered only once it left the wire
            got.append(msg)
        assert 0.0 < tx.bus_load()
    gaps = [b.timestamp - a.timestamp for a, b in itertools.pairwise(got)]
    assert min(gaps) >= wire_s - 1e-7
    assert [m.arbitration_id for m in got] == list(range(10))


@pytest.mark.usefixtures("writers")
def test_a_full_transmit_queue_raises_after_the_timeout(channel: str) -> None:
    with ShmBus(channel, bitrate=100, tx_queue_s=0.02) as bus:  # 1.35 s per frame
        bus.send(can.Message(arbitration_id=1, is_extended_id=False, data=bytes(8)), timeout=0)
        with pytest.raises(can.CanOperationError, match=r"transmit queue full: the bus is busy for "
                           r"[0-9.]+ ms more \(limit tx_queue_s=0.02 s\)"):
            bus.send(can.Message(arbitration_id=2, is_extended_id=False, data=bytes(8)), timeout=0)
        assert bus.stats.frames_sent == 1


@pytest.mark.usefixtures("writers")
def test_joining_with_another_bitrate_is_refused(channel: str) -> None:
    with ShmBus(channel, bitrate=500_000), ShmBus(channel) as joined:
        assert joined._bitrate == 500_000
        with pytest.raises(can.CanInitializationError) as err:
            ShmBus(channel, bitrate=250_000)
    assert str(err.value) == (f"hil_shm channel {channel}: bitrate 250000, data_bitrate None asked "
                              "for, but the live segment runs at 500000, 500000 (0 = no bit-rate "
                              "model; leave them unset to join it)")
