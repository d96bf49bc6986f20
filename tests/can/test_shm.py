"""hil_shm within one process: fields, own frames, filters, overrun, timeouts, cleanup, errors.

Several bus objects on one channel are separate nodes even in one process (each has its own
entry in the node table and its own lock file description), so most behaviour is tested here
without child processes; tests/can/test_shm_processes.py covers what needs real processes.
"""

from __future__ import annotations

import importlib.metadata
import logging
import os
import subprocess
import sys
import time

import can
import pytest

from hil.can.shm import ShmBus
from hil.can.shm_segment import W_GENERATION, W_WRITE_SEQ, list_channels, segment_path
from hil.can.shm_waiting import AUTO_ORDER

#: every test here runs with both kinds of writers (tests/can/conftest.py)
pytestmark = pytest.mark.usefixtures("writers")

FRAMES = [
    can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01\x02\x03"),
    can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(8)),
    can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=b"\xff" * 8),
    can.Message(arbitration_id=0x0, is_extended_id=False, data=b""),
    can.Message(arbitration_id=0x321, is_extended_id=False, is_remote_frame=True, dlc=4),
    can.Message(arbitration_id=0x4, is_extended_id=False, is_error_frame=True, dlc=8,
                data=bytes([0, 4, 0, 0, 0, 0, 0, 0])),
    can.Message(arbitration_id=0x18DAF110, is_extended_id=True, is_fd=True, bitrate_switch=True,
                data=bytes(range(64))),
    can.Message(arbitration_id=0x456, is_extended_id=False, is_fd=True, error_state_indicator=True,
                data=bytes(range(12))),
    can.Message(arbitration_id=0x457, is_extended_id=False, is_fd=True, data=b"\xaa"),
]

FIELDS = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
          "bitrate_switch", "error_state_indicator", "dlc", "data")


def test_round_trip_keeps_every_field(channel: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel) as rx:
        t0 = time.monotonic()
        for msg in FRAMES:
            tx.send(msg)
        got = [rx.recv(1.0) for _ in FRAMES]
        t1 = time.monotonic()
        assert rx.recv(0) is None
    for sent, rcvd in zip(FRAMES, got, strict=True):
        assert rcvd is not None
        for field in FIELDS:
            assert getattr(rcvd, field) == getattr(sent, field), field
        assert rcvd.channel == channel
        assert rcvd.is_rx
        assert t0 <= rcvd.timestamp <= t1  # CLOCK_MONOTONIC, the clock of time.monotonic()
    stamps = [m.timestamp for m in got if m is not None]
    assert stamps == sorted(stamps)
    assert tx.stats.frames_sent == len(FRAMES) and rx.stats.frames_received == len(FRAMES)


def test_every_other_node_receives_and_own_frames_only_on_request(channel: str) -> None:
    with ShmBus(channel) as a, ShmBus(channel, receive_own_messages=True) as b, ShmBus(channel) as c:
        a.send(can.Message(arbitration_id=1, data=b"a"))
        b.send(can.Message(arbitration_id=2, data=b"b"))
        assert [m.arbitration_id for m in iter(lambda: a.recv(0), None)] == [2]
        got_b = list(iter(lambda: b.recv(0), None))
        assert [(m.arbitration_id, m.is_rx) for m in got_b] == [(1, True), (2, False)]
        assert [m.arbitration_id for m in iter(lambda: c.recv(0), None)] == [1, 2]
        assert a.nodes_attached == 3


def test_filters_apply_in_software(channel: str) -> None:
    filters = [{"can_id": 0x100, "can_mask": 0x7F0, "extended": False}]
    with ShmBus(channel) as tx, ShmBus(channel, can_filters=filters) as rx:
        for arb in (0x100, 0x200, 0x10F, 0x110):
            tx.send(can.Message(arbitration_id=arb, is_extended_id=False))
        got = [m.arbitration_id for m in iter(lambda: rx.recv(0.05), None)]
    assert got == [0x100, 0x10F]


def test_lagging_reader_loses_the_oldest_frames_and_counts_them(
        channel: str, caplog: pytest.LogCaptureFixture) -> None:
    with ShmBus(channel, ring_size=8) as tx, ShmBus(channel) as rx:
        assert rx.channel_info.startswith(f"hil_shm channel {channel} (")
        for i in range(20):
            tx.send(can.Message(arbitration_id=i, is_extended_id=False))
        with caplog.at_level(logging.WARNING, logger="hil.can.shm"):
            got = [m.arbitration_id for m in iter(lambda: rx.recv(0), None)]
            for i in range(20, 40):
                tx.send(can.Message(arbitration_id=i, is_extended_id=False))
            got += [m.arbitration_id for m in iter(lambda: rx.recv(0), None)]
    assert got == [*range(12, 20), *range(32, 40)]
    assert rx.stats.frames_lost_overrun == 24
    assert rx.stats.frames_received + rx.stats.frames_lost_overrun == tx.stats.frames_sent == 40
    warnings = [r for r in caplog.records if "receiver overrun" in r.getMessage()]
    assert len(warnings) == 1


def test_recv_timeout_returns_none_after_the_timeout(channel: str) -> None:
    with ShmBus(channel) as bus:
        t0 = time.monotonic()
        assert bus.recv(timeout=0.05) is None
        assert time.monotonic() - t0 >= 0.049
        assert bus.recv(timeout=0) is None


@pytest.mark.parametrize("wait", ["auto", "pipe", "futex", "poll"])
def test_recv_waits_for_a_frame_sent_later(channel: str, wait: str) -> None:
    import threading

    with ShmBus(channel) as tx, ShmBus(channel, wait=wait) as rx:
        assert rx.wait_mode == (AUTO_ORDER[0] if wait == "auto" else wait)
        timer = threading.Timer(0.05, lambda: tx.send(can.Message(arbitration_id=7)))
        timer.start()
        msg = rx.recv(timeout=5.0)
        timer.join()
        assert rx._seg.waiting_nodes() == 0  # the sleeper withdrew its announcement
    assert msg is not None and msg.arbitration_id == 7


def test_wait_mode_is_checked(channel: str) -> None:
    with pytest.raises(ValueError) as err:
        ShmBus(channel, wait="spin")
    assert str(err.value) == "hil_shm wait 'spin': expected 'auto', 'pipe', 'futex' or 'poll'"
    for wait, need in (("futex", "Linux futexes"), ("pipe", "FIFOs and poll(2)")):
        with pytest.raises(ValueError) as err:
            ShmBus(channel, wait=wait, bitrate=500_000)
        assert str(err.value) == f"hil_shm wait={wait!r}: needs {need} and no bit-rate model"
    with ShmBus(channel, bitrate=500_000) as bus:
        assert bus.wait_mode == "poll"  # auto: the bit-rate model delivers by the clock


def test_last_shutdown_removes_the_segment_and_shutdown_is_idempotent(channel: str) -> None:
    a = ShmBus(channel)
    b = ShmBus(channel)
    assert segment_path(channel).exists()
    a.shutdown()
    a.shutdown()
    assert segment_path(channel).exists()
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.send(can.Message(arbitration_id=1))
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.recv(0)
    b.shutdown()
    assert not segment_path(channel).exists()
    b.shutdown()


def test_a_segment_left_by_a_dead_process_is_reinitialised(channel: str) -> None:
    # the child sends a frame and leaves without shutdown (os._exit skips every clean-up)
    code = ("import os, can\n"
            f"b = can.Bus(interface='hil_shm', channel={channel!r})\n"
            "b.send(can.Message(arbitration_id=0x55))\n"
            "os._exit(0)\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    assert channel in list_channels()
    with ShmBus(channel, ring_size=16) as bus:  # a dead segment takes the new geometry
        assert bus._u64[W_GENERATION] == 2
        assert bus._u64[W_WRITE_SEQ] == 0
        assert bus.nodes_attached == 1
        assert bus.recv(0) is None
    assert channel not in list_channels()


def test_shm_tool_lists_and_removes_dead_segments(channel: str, capsys: pytest.CaptureFixture[str],
                                                  writers: str) -> None:
    from hil.can.shm_tool import inspect_channel, main

    code = ("import os, can\n"
            f"b = can.Bus(interface='hil_shm', channel={channel!r}, ring_size=32)\n"
            "b.send(can.Message(arbitration_id=0x55))\n"
            "os._exit(0)\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    with ShmBus(f"{channel}-live"):
        assert inspect_channel(f"{channel}-live", clean=True)["removed"] is False
        main([])
        out = capsys.readouterr().out
        assert f"{channel}-live" in out
        assert any(ln.startswith(channel + " ") and "nodes 0/1 live, 32 slots, 1 frames" in ln
                   and f"{writers} writers" in ln for ln in out.splitlines())
        info = inspect_channel(channel, clean=True)
    assert info["removed"] is True and info["live_nodes"] == 0 and info["registered_nodes"] == 1
    assert not segment_path(channel).exists()


def test_joining_a_live_segment_with_another_ring_size_is_refused(channel: str) -> None:
    with ShmBus(channel, ring_size=16), ShmBus(channel) as joined:
        assert "16 slots, node 2, " in joined.channel_info
        with pytest.raises(can.CanInitializationError) as err:
            ShmBus(channel, ring_size=32)
    assert str(err.value) == (f"hil_shm channel {channel}: ring_size 32 asked for, but the live "
                              "segment has 16 slots (leave ring_size unset to join it)")


def test_frames_a_controller_would_refuse(channel: str) -> None:
    with ShmBus(channel, fd=False) as bus:
        with pytest.raises(can.CanOperationError) as err:
            bus.send(can.Message(arbitration_id=0x800, is_extended_id=False))
        assert str(err.value) == (f"hil_shm channel {channel}: cannot send: identifier 0x800 "
                                  "exceeds 11 bits")
        with pytest.raises(can.CanOperationError, match="FD frame on a bus opened with fd=False"):
            bus.send(can.Message(arbitration_id=1, is_fd=True, data=b"x"))
        with pytest.raises(can.CanOperationError, match="9 data bytes, at most 8"):
            bus.send(can.Message(arbitration_id=1, data=bytes(9), check=False))
        assert bus.stats.frames_sent == 0
        assert bus.protocol == can.CanProtocol.CAN_20
        assert bus.state == can.BusState.ACTIVE


@pytest.mark.parametrize("bad", ["", "a/b", "../x", "x" * 65, "-lead"])
def test_bad_channel_names(bad: str) -> None:
    with pytest.raises(ValueError, match="hil_shm channel"):
        ShmBus(bad)


def test_opens_through_python_cans_entry_point(channel: str) -> None:
    eps = importlib.metadata.entry_points(group="can.interface")
    assert {ep.name: ep.value for ep in eps}["hil_shm"] == "hil.can.shm:ShmBus"
    assert "hil_shm" in can.VALID_INTERFACES
    with can.Bus(interface="hil_shm", channel=channel) as a, \
            can.Bus(interface="hil_shm", channel=channel) as b:
        assert isinstance(a, ShmBus)
        a.send(can.Message(arbitration_id=0x42, data=b"hi"))
        msg = b.recv(1.0)
        assert msg is not None and bytes(msg.data) == b"hi"
        assert {"interface": "hil_shm", "channel": channel} in can.detect_available_configs("hil_shm")


def test_hil_cli_bus_options_take_hil_shm(channel: str) -> None:
    import argparse

    from hil.cli.busargs import add_bus_arguments, bus_config

    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    args = parser.parse_args(["-i", "hil_shm", "-c", channel])
    with can.Bus(**bus_config(args)) as bus:
        assert isinstance(bus, ShmBus) and bus.channel == channel


def test_segment_file_is_private_to_the_user(channel: str) -> None:
    with ShmBus(channel):
        assert os.stat(segment_path(channel)).st_mode & 0o077 == 0
