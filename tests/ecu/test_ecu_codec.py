"""The ECU's frame packer against cantools: same bytes for the same values, same values back."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hil.canpack import FramePacker
from hil.errors import DbcError

COMMAND = ["InjectorPulseWidth", "SparkAdvance", "SoiToIvc", "EgrValveCmd", "IacValveCmd",
           "AliveCounter"]


@pytest.mark.parametrize("name", ["HIL_Engine1", "HIL_Engine2", "HIL_Status", "ECU_Command"])
def test_decode_equals_cantools(db: Any, name: str) -> None:
    message = db.get_message_by_name(name)
    names = [s.name for s in message.signals]
    packer = FramePacker(message, names)
    rng = np.random.default_rng(7)
    for _ in range(200):
        data = rng.integers(0, 256, message.length, dtype=np.uint8).tobytes()
        out = [0.0] * len(names)
        assert packer.decode_into(data, out)
        expected = message.decode(data, decode_choices=False)
        assert out == [expected[n] for n in names], data.hex()


def test_encode_equals_cantools(db: Any) -> None:
    message = db.get_message_by_name("ECU_Command")
    packer = FramePacker(message, COMMAND)
    rng = np.random.default_rng(11)
    for k in range(300):
        values = [rng.uniform(0, 65.5), rng.uniform(-20, 107.5), rng.uniform(0, 1020),
                  rng.uniform(0, 127.5), rng.uniform(0, 127.5), k % 16]
        expected = message.encode(dict(zip(COMMAND, values, strict=True)), strict=False)
        assert bytes(packer.encode(values)) == expected, values
    # a known frame: 4.203 ms, 33.5 deg, 312 deg, 0 %, 32.5 %, counter 5
    golden = packer.encode([4.203, 33.5, 312.0, 0.0, 32.5, 5])
    assert bytes(golden) == bytes([0x6B, 0x10, 0x6B, 0x4E, 0x00, 0x41, 0x05, 0x00])


def test_short_frame_is_refused(db: Any) -> None:
    message = db.get_message_by_name("HIL_Engine1")
    out = [1.0, 2.0]
    assert not FramePacker(message, ["EngineSpeed", "MassAirFlow"]).decode_into(b"\x01\x02", out)
    assert out == [1.0, 2.0]


def test_missing_signal_is_a_dbc_error(db: Any) -> None:
    with pytest.raises(DbcError) as err:
        FramePacker(db.get_message_by_name("HIL_Engine1"), ["EngineSpeed", "Boost"])
    assert str(err.value) == "message 'HIL_Engine1' of the DBC lacks the signal 'Boost'"
