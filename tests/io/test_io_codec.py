"""The HIL codec on the shipped DBC: golden bytes, round trips, exact error messages, bus load.

The DBC and signal-map checks are in tests/can; the layouts against cantools in
tests/can/test_layout.py."""

from __future__ import annotations

from typing import Any

import can
import numpy as np
import pytest
from io_cases import make_y

from hil.config import load_config
from hil.errors import DbcError, DecodeError, EncodeError
from hil.io import sensor_kernel as sk
from hil.io.actuators import Commands
from hil.io.busload import bus_load, frame_bits
from hil.io.codec import Codec
from hil.io.sensors import SensorModel


@pytest.fixture(scope="module")
def codec(db: Any, tree: dict[str, Any]) -> Codec:
    return Codec(db, tree)


def counts_of(**raw: int) -> np.ndarray:
    counts = np.zeros(sk.N_C, dtype=np.int64)
    for name, v in raw.items():
        counts[sk.SIGNAL_NAMES.index(name)] = v
    return counts


def test_frames_and_periods(codec: Codec) -> None:
    assert [(f.name, f.frame_id, f.period_ns) for f in codec.tx_frames] == [
        ("HIL_Engine1", 0x100, 5_000_000),
        ("HIL_Engine2", 0x101, 10_000_000),
        ("HIL_Status", 0x110, 100_000_000),
    ]
    assert [(f.name, f.frame_id, f.length) for f in codec.command_frames.values()] == [
        ("ECU_Command", 0x200, 8)
    ]
    assert codec.command_period_ns == 5_000_000
    assert codec.can_filters == [{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}]


# (raw values of HIL_Engine1, its alive counter, the expected bytes, decoded values)
ENGINE1_CASES = [
    (
        {"EngineSpeed": 10065, "ManifoldPressure": 49, "MassAirFlow": 1502,
         "ThrottlePosition": 148, "MafSensorVoltage": 101},
        0,
        "51 27 31 de 05 94 94 01",
        {"EngineSpeed": 2516.25, "ManifoldPressure": 25.0054466, "MassAirFlow": 15.02,
         "ThrottlePosition": 5.0256598, "MafSensorVoltage": 1.9803922, "Engine1Counter": 0},
    ),
    (
        # every field at its largest raw value; the counter in the top nibble of byte 7
        {"EngineSpeed": 65535, "ManifoldPressure": 255, "MassAirFlow": 65535,
         "ThrottlePosition": 1023, "MafSensorVoltage": 255},
        15,
        "ff ff ff ff ff ff ff 3f",
        {"EngineSpeed": 16383.75, "ManifoldPressure": 110.2777778, "MassAirFlow": 655.35,
         "ThrottlePosition": 101.25, "MafSensorVoltage": 5.0, "Engine1Counter": 15},
    ),
]


@pytest.mark.parametrize(("raw", "counter", "hex_bytes", "decoded"), ENGINE1_CASES)
def test_engine1_golden_bytes(
    db: Any, tree: dict[str, Any], raw: dict[str, int], counter: int, hex_bytes: str,
    decoded: dict[str, float],
) -> None:
    codec = Codec(db, tree)
    codec.sensor_frames[0].counter_value = counter
    msg = codec.encode_sensor_frame(0, counts_of(**raw))
    assert (msg.arbitration_id, msg.dlc, msg.is_extended_id) == (0x100, 8, False)
    assert bytes(msg.data) == bytes.fromhex(hex_bytes)
    values = db.get_message_by_name("HIL_Engine1").decode(bytes(msg.data))
    assert values == pytest.approx(decoded, abs=1e-6)
    assert codec.sensor_frames[0].counter_value == (counter + 1) % 16


def test_engine2_golden_bytes(codec: Codec, db: Any) -> None:
    raw = counts_of(EgoVoltage=10, ManifoldTemp=67, CoolantTemp=130, AmbientTemp=65,
                    BaroPressure=233)
    codec.sensor_frames[1].counter_value = 2
    msg = codec.encode_sensor_frame(1, raw)
    assert bytes(msg.data) == bytes.fromhex("0a 43 82 41 e9 02 00 00")
    assert db.db.decode_message(0x101, bytes(msg.data)) == pytest.approx(
        {"EgoVoltage": 0.1960784, "ManifoldTemp": 27, "CoolantTemp": 90, "AmbientTemp": 25,
         "BaroPressure": 101.171024, "Engine2Counter": 2}, abs=1e-4)


def test_raw_values_beyond_the_signal_saturate(db: Any, tree: dict[str, Any]) -> None:
    codec = Codec(db, tree)
    msg = codec.encode_sensor_frame(0, counts_of(EngineSpeed=70000, ThrottlePosition=5000))
    assert bytes(msg.data)[:2] == b"\xff\xff"
    assert db.db.decode_message(0x100, bytes(msg.data))["ThrottlePosition"] == pytest.approx(101.25)


def test_status_golden_bytes(db: Any, tree: dict[str, Any]) -> None:
    codec = Codec(db, tree)
    msg = codec.encode_status(tick_count=1000, overrun_count=2, fail_safe=True, stalled=False,
                              rejected=3)
    assert bytes(msg.data) == bytes.fromhex("e8 03 00 00 02 00 0d 00")
    # the tick count wraps at 32 bits, the other counts saturate, the counter advances
    msg = codec.encode_status(2**32 + 5, 70000, False, True, 5000)
    assert bytes(msg.data) == bytes.fromhex("05 00 00 00 ff ff fe 1f")
    assert db.db.decode_message(0x110, bytes(msg.data)) == {
        "TickCount": 5, "OverrunCount": 65535, "FailSafeActive": 0, "EngineStalled": 1,
        "RejectedFrames": 1023, "StatusCounter": 1}


COMMAND_CASES = [
    (Commands(2.5, 312.0, 30.0, 0.0, 32.5), 5, "c4 09 64 4e 00 41 05 00"),
    (Commands(0.0, 0.0, -20.0, 100.0, 0.0), 15, "00 00 00 00 c8 00 0f 00"),
    (Commands(65.535, 1020.0, 107.5, 127.5, 127.5), 0, "ff ff ff ff ff ff 00 00"),
]


@pytest.mark.parametrize(("cmd", "counter", "hex_bytes"), COMMAND_CASES)
def test_command_golden_bytes_round_trip(
    codec: Codec, cmd: Commands, counter: int, hex_bytes: str
) -> None:
    msg = codec.encode_command(cmd, counter)
    assert bytes(msg.data) == bytes.fromhex(hex_bytes)
    decoded, got_counter = codec.decode_command_counter(
        can.Message(arbitration_id=0x200, data=bytes.fromhex(hex_bytes), is_extended_id=False)
    )
    assert decoded == pytest.approx(cmd, abs=1e-9)
    assert got_counter == counter
    assert codec.encode_command(decoded, got_counter).data == msg.data


def test_decode_errors(codec: Codec) -> None:
    with pytest.raises(DecodeError, match=r"^frame 0x123 is not a command frame$"):
        codec.decode_command(can.Message(arbitration_id=0x123, data=bytes(8),
                                         is_extended_id=False))
    with pytest.raises(DecodeError) as err:
        codec.decode_command(can.Message(arbitration_id=0x200, data=bytes(4),
                                         is_extended_id=False))
    assert str(err.value) == (
        "command frame ECU_Command (0x200): expected 8 data bytes, got 4 (DLC 4)"
    )
    with pytest.raises(EncodeError) as enc:
        codec.encode_command(Commands(70.0, 0.0, 0.0, 0.0, 0.0), 0)  # 70 ms > 65.535
    assert str(enc.value) == (
        'cannot encode command frame ECU_Command: Expected signal "InjectorPulseWidth" value '
        'smaller than or equal to 65.535 in message "ECU_Command", but got 70.0.')


def test_sensor_values_are_what_the_ecu_decodes(db: Any, tree: dict[str, Any]) -> None:
    sensors, codec = SensorModel(tree, 11), Codec(db, tree)
    sensors.reset(make_y(map_kpa=43.3, mdot_ai_kg_s=0.0662, speed_rad_s=675.3,
                         throttle_deg=20.0, af_exh=13.9))
    counts = np.zeros(sk.N_C, dtype=np.int64)
    sensors.sample(counts)
    expected = sensors.values()
    decoded: dict[str, float] = {}
    for i in range(len(codec.sensor_frames)):
        msg = codec.encode_sensor_frame(i, counts)
        decoded.update(db.db.decode_message(msg.arbitration_id, bytes(msg.data)))
    for name in sk.SIGNAL_NAMES:
        if name == "EgoWideband":  # the wideband raw value: no signal of the shipped DBC
            continue
        assert decoded[name] == pytest.approx(expected[name], abs=1e-9), name
    assert decoded["ManifoldPressure"] == pytest.approx(43.3, abs=0.414)
    assert decoded["MassAirFlow"] == pytest.approx(66.2, abs=1.5)  # 1 LSB near 66 g/s: ~1.2 g/s


def test_resolution_the_dbc_cannot_carry(db: Any) -> None:
    tree = load_config(overrides=("sensors.map.adc_bits=10",)).tree
    with pytest.raises(DbcError) as err:
        Codec(db, tree)
    assert str(err.value) == (
        'sensors.map.adc_bits = 10: DBC signal "ManifoldPressure" of message "HIL_Engine1" '
        "(0x100) (8 bits, factor 0.413943 kPa, offset 4.72222 kPa) cannot carry it; it needs at "
        "least 10 bits, factor 0.103182 kPa (one LSB) and offset 4.72222"
    )


def test_resolution_with_the_wrong_factor(db: Any) -> None:
    tree = load_config(overrides=("sensors.tps.adc_bits=8",)).tree  # 10-bit signal, 8-bit LSB
    with pytest.raises(DbcError, match=r'^sensors.tps.adc_bits = 8: DBC signal "ThrottlePosition" '
                       r'of message "HIL_Engine1" \(0x100\) \(10 bits, factor 0.109971 deg'):
        Codec(db, tree)
    tree = load_config(overrides=("sensors.speed.lsb_rpm=0.5",)).tree
    with pytest.raises(DbcError) as err:
        Codec(db, tree)
    assert str(err.value) == (
        'sensors.speed.lsb_rpm: DBC signal "EngineSpeed" of message "HIL_Engine1" (0x100) (16 '
        "bits, factor 0.25 rpm, offset 0 rpm) does not match the configured LSB 0.5 rpm and "
        "offset 0"
    )


def test_bus_load_below_40_percent(db: Any) -> None:
    assert frame_bits(8) == 135  # 44 + 64 + 24 stuff bits + 3 interframe
    load = bus_load(db.db, 500_000)
    assert load["HIL_Engine1"] == pytest.approx(135 * 200 / 500_000, rel=1e-12)
    # HIL_Engine1, HIL_Engine2, HIL_Status, ECU_Command, ECU_Diag (100 ms)
    assert load["total"] == pytest.approx(135 * (200 + 100 + 10 + 200 + 10) / 500_000, rel=1e-12)
    assert load["total"] < 0.40  # 14.0 %


def test_random_raw_values_pack_as_cantools_does(db: Any, tree: dict[str, Any]) -> None:
    """The packing kernel against cantools (scaling off) on 2000 random count vectors, negative
    and oversized values included: the same bytes once each value is saturated to its signal."""
    codec = Codec(db, tree)
    rng = np.random.default_rng(11)
    for _ in range(1000):
        counts = rng.integers(-300, 70_000, size=sk.N_C).astype(np.int64)
        for index, frame in enumerate(codec.sensor_frames):
            counter = frame.counter_value
            msg = codec.encode_sensor_frame(index, counts)
            expected = {s.name: 0 for s in frame.dbc.signals}
            for name, (_, i, hi) in zip(frame.dbc_signals, frame.signals, strict=True):
                expected[name] = min(max(int(counts[i]), 0), hi)
            assert frame.counter is not None
            expected[frame.counter] = counter
            want = db.db.get_message_by_name(frame.name).encode(expected, scaling=False,
                                                                strict=True)
            assert bytes(msg.data) == want, (frame.name, counts.tolist())
