"""CAN FD on a vcan with mtu 72, and the kernel's receive filters as the ECU process sets them.

CAN FD (``$HIL_VCAN_FD_CHANNEL``, default vcan1, created with ``ip link set vcan1 mtu 72``): FD
frames of 64 bytes with bit-rate switch reach FD sockets only (the kernel never hands an FD frame
to a classic socket); an interface of mtu 16 refuses them. The target on an FD bus is
``test_vcan_link``'s (its run has an FD frame of the command's id among its acts).

Receive filters: ``hil ecu`` asks python-can for filters on the frames it reads; on SocketCAN they
must sit in the kernel (``CAN_RAW_FILTER``), so frames of other ids never wake the ECU's process.
The target sets none: it counts every foreign frame (see ``test_vcan_demo``).
"""

from __future__ import annotations

import socket
import struct
from pathlib import Path

import can
import pytest

from .conftest import FD_CHANNEL, FRAME_ID, need

pytestmark = [pytest.mark.vcan]

#: what ``hil ecu`` reads (hil/ecu/process.py): everything else is filtered in the kernel
ECU_LISTENS_TO = ("HIL_Engine1", "HIL_Engine2", "HIL_Status")


def _mtu(channel: str) -> int:
    path = Path("/sys/class/net") / channel / "mtu"
    return int(path.read_text()) if path.exists() else 0


@pytest.fixture
def fd_channel() -> str:
    """The CAN FD vcan (mtu 72)."""
    need(_mtu(FD_CHANNEL) == 72, f"no CAN FD vcan {FD_CHANNEL} (ip link add {FD_CHANNEL} type "
         f"vcan && ip link set {FD_CHANNEL} mtu 72 up)")
    return FD_CHANNEL


def _recv_all(bus: can.BusABC, timeout_s: float = 1.0) -> list[can.Message]:
    out = []
    while (msg := bus.recv(timeout_s)) is not None:
        out.append(msg)
        timeout_s = 0.2
    return out


@pytest.mark.timeout(120)
def test_fd_frames_reach_fd_sockets_only(fd_channel: str, vcan0: str) -> None:
    payload = bytes(range(64))
    with can.Bus(interface="socketcan", channel=fd_channel, fd=True) as tx, \
            can.Bus(interface="socketcan", channel=fd_channel, fd=True) as rx_fd, \
            can.Bus(interface="socketcan", channel=fd_channel) as rx_classic:
        tx.send(can.Message(arbitration_id=0x123, is_extended_id=False, is_fd=True,
                            bitrate_switch=True, data=payload))
        tx.send(can.Message(arbitration_id=0x124, is_extended_id=False, data=b"\x01\x02"))
        got_fd = _recv_all(rx_fd)
        got_classic = _recv_all(rx_classic)
    assert [(m.arbitration_id, m.is_fd, m.bitrate_switch, bytes(m.data)) for m in got_fd] == [
        (0x123, True, True, payload), (0x124, False, False, b"\x01\x02")]
    assert [(m.arbitration_id, m.is_fd) for m in got_classic] == [(0x124, False)]
    # a classic interface (mtu 16) refuses an FD frame
    with can.Bus(interface="socketcan", channel=vcan0, fd=True) as classic_if, \
            pytest.raises(can.CanError):
        classic_if.send(can.Message(arbitration_id=0x123, is_fd=True, data=payload))


def _kernel_filters(sock: socket.socket) -> list[tuple[int, int]]:
    """The ``CAN_RAW_FILTER`` list the kernel holds for ``sock``: ``(can_id, can_mask)`` pairs."""
    sol_can_raw, can_raw_filter = socket.SOL_CAN_BASE + socket.CAN_RAW, 1
    raw = sock.getsockopt(sol_can_raw, can_raw_filter, 8 * 64)
    return [struct.unpack_from("=II", raw, i) for i in range(0, len(raw), 8)]


@pytest.mark.timeout(120)
def test_ecu_style_filters_sit_in_the_kernel(vcan0: str) -> None:
    ids = [FRAME_ID[name] for name in ECU_LISTENS_TO]
    filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
    with can.Bus(interface="socketcan", channel=vcan0) as listener, \
            can.Bus(interface="socketcan", channel=vcan0) as sender:
        listener.set_filters(filters)  # type: ignore[arg-type]
        in_kernel = _kernel_filters(listener.socket)  # type: ignore[attr-defined]
        # standard ids: the kernel's mask also checks the EFF and RTR flags (python-can sets them)
        assert sorted(i for i, _ in in_kernel) == sorted(ids)
        assert all(mask & 0x7FF == 0x7FF for _, mask in in_kernel)
        for frame_id in (0x7A5, 0x001, FRAME_ID["ECU_Command"], ids[0], 0x7A6, ids[1]):
            sender.send(can.Message(arbitration_id=frame_id, is_extended_id=False,
                                    data=bytes(8)))
        got = _recv_all(listener)
    assert [m.arbitration_id for m in got] == [ids[0], ids[1]]
