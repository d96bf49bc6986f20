"""Opening buses: python-can errors become BusError with a hint; vcan detection."""

from __future__ import annotations

import pytest

from hil.errors import BusError
from hil.io.bus import open_bus, vcan_available


def test_open_virtual_bus() -> None:
    bus = open_bus(interface="virtual", channel="hil-io-bus-test")
    try:
        assert bus.channel_info.startswith("Virtual bus channel")
    finally:
        bus.shutdown()


def test_missing_socketcan_device_names_the_fix() -> None:
    with pytest.raises(BusError) as err:
        open_bus(interface="socketcan", channel="hilnodev0")
    text = str(err.value)
    assert text.startswith("cannot open the CAN bus (interface='socketcan', channel='hilnodev0'): ")
    assert text.endswith("; no such device hilnodev0: run scripts/setup_vcan.sh (or ip link add)")
    assert isinstance(err.value, OSError)


def test_unknown_interface() -> None:
    with pytest.raises(BusError, match=r"interface='nosuchcan'.*not available here"):
        open_bus(interface="nosuchcan", channel="x")


def test_vcan_available_is_false_without_the_device() -> None:
    assert vcan_available("hilnodev0") is False
