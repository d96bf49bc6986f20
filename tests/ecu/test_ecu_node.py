"""EcuNode on python-can's virtual bus: sensor frames in (encoded with cantools), ECU_Command out."""

from __future__ import annotations

import threading
import uuid
from typing import Any

import can
import pytest

from hil.ecu import EcuCalibration, EcuNode

ENGINE1 = {"EngineSpeed": 2500.0, "ManifoldPressure": 25.0, "MassAirFlow": 15.2,
           "ThrottlePosition": 5.0, "MafSensorVoltage": 2.0, "Engine1Counter": 0}
ENGINE2 = {"EgoVoltage": 0.45, "ManifoldTemp": 27.0, "CoolantTemp": 90.0, "AmbientTemp": 25.0,
           "BaroPressure": 101.3, "Engine2Counter": 0}


def frame(db: Any, name: str, values: dict[str, float]) -> can.Message:
    message = db.get_message_by_name(name)
    return can.Message(arbitration_id=message.frame_id, is_extended_id=False,
                       data=message.encode(values))


@pytest.fixture
def buses() -> Any:
    channel = f"ecu-test-{uuid.uuid4().hex}"
    with can.Bus(interface="virtual", channel=channel) as hil_bus, \
            can.Bus(interface="virtual", channel=channel) as ecu_bus:
        yield hil_bus, ecu_bus


def test_round_trip_on_virtual_bus(db: Any, cal: EcuCalibration, buses: Any) -> None:
    hil_bus, ecu_bus = buses
    node = EcuNode(db, cal)
    hil_bus.send(frame(db, "HIL_Engine1", ENGINE1))
    hil_bus.send(frame(db, "HIL_Engine2", ENGINE2))
    for _ in range(2):
        msg = ecu_bus.recv(timeout=1.0)
        assert msg is not None
        node.on_frame(msg)
    ecu_bus.send(node.step(0.0))
    reply = hil_bus.recv(timeout=1.0)
    assert reply is not None and reply.arbitration_id == 0x200 and reply.dlc == 8
    cmd = db.get_message_by_name("ECU_Command").decode(reply.data)
    assert node.last_outputs is not None and node.last_outputs.faults == 0
    # MAP 25.0 kPa travels as count 49 (25.005 kPa), MAF 15.2 g/s exactly (0.01 g/s LSB)
    assert cmd["InjectorPulseWidth"] == pytest.approx(4.203, abs=1e-9)  # 1 us resolution
    assert cmd["SparkAdvance"] == pytest.approx(33.5, abs=1e-9)  # MBT(2500, 25) on a 0.5 deg LSB
    assert cmd["SoiToIvc"] == 312 and cmd["EgrValveCmd"] == 0 and cmd["AliveCounter"] == 0
    assert cmd["IacValveCmd"] == pytest.approx(32.5, abs=1e-9)
    assert node.counts == {"received": 2, "ignored": 0, "rejected": 0, "sent": 1, "diag_sent": 0}


def test_alive_counter_increments_mod_16(db: Any, cal: EcuCalibration) -> None:
    node = EcuNode(db, cal)
    command = db.get_message_by_name("ECU_Command")
    counters = [command.decode(node.step(0.005 * k).data)["AliveCounter"] for k in range(35)]
    assert counters == [k % 16 for k in range(35)]


def test_unknown_and_bad_frames(db: Any, cal: EcuCalibration) -> None:
    node = EcuNode(db, cal)
    node.on_frame(can.Message(arbitration_id=0x7FF, data=b"\x00" * 8, is_extended_id=False))
    node.on_frame(can.Message(arbitration_id=0x100, data=b"\x00" * 8, is_extended_id=True))
    node.on_frame(can.Message(arbitration_id=0x100, is_remote_frame=True, is_extended_id=False))
    node.on_frame(can.Message(arbitration_id=0x100, data=b"\x10\x27", is_extended_id=False))
    assert node.counts == {"received": 0, "ignored": 3, "rejected": 1, "sent": 0,
                           "diag_sent": 0}
    node.step(0.0)
    assert node.last_outputs is not None
    assert node.last_outputs.fuel_cut and node.last_outputs.pulse_width_ms == 0.0  # no speed yet
    node.on_frame(frame(db, "HIL_Status", {"TickCount": 1234, "OverrunCount": 2,
                                           "FailSafeActive": 0, "EngineStalled": 0,
                                           "RejectedFrames": 0, "StatusCounter": 3}))
    assert node.hil_status["TickCount"] == 1234.0


def test_frame_age_makes_inputs_stale(db: Any, cal: EcuCalibration) -> None:
    node = EcuNode(db, cal)
    node.on_frame(frame(db, "HIL_Engine1", ENGINE1), t_s=0.0)
    node.on_frame(frame(db, "HIL_Engine2", ENGINE2), t_s=0.0)
    node.step(0.05)
    assert node.last_outputs is not None and node.last_outputs.faults == 0
    assert node.inputs(0.05).engine1_age_s == pytest.approx(0.05, abs=1e-12)
    node.step(0.055)
    assert node.last_outputs.faults == 0b11 and node.last_outputs.pulse_width_ms == 0.0


def test_outputs_clamped_to_dbc_range(db: Any, tree: dict[str, Any]) -> None:
    from hil.ecu import calibration_from_config

    tree["ecu"]["spark"]["min_advance_deg"] = -20.0
    tree["ecu"]["spark"]["mbt_spark"]["values"] = [[-20.0] * 13] * 15
    node = EcuNode(db, calibration_from_config(tree))
    node.on_frame(frame(db, "HIL_Engine1", ENGINE1))
    cmd = db.get_message_by_name("ECU_Command").decode(node.step(0.0).data)
    assert cmd["SparkAdvance"] == pytest.approx(-20.0, abs=1e-9)


def test_run_realtime_answers_sensor_frames(db: Any, cal: EcuCalibration, buses: Any) -> None:
    hil_bus, ecu_bus = buses
    node = EcuNode(db, cal)
    stop = threading.Event()
    result: dict[str, Any] = {}
    thread = threading.Thread(target=lambda: result.update(stats=node.run_realtime(ecu_bus, stop)))
    thread.start()
    try:
        replies = []
        for _ in range(20):
            hil_bus.send(frame(db, "HIL_Engine1", ENGINE1))
            hil_bus.send(frame(db, "HIL_Engine2", ENGINE2))
            # a hang detector: on a fresh clone the loop's recorder compiles before the first
            # step, and a busy host may hold the thread off for seconds
            msg = hil_bus.recv(timeout=300.0)
            assert msg is not None
            if msg.arbitration_id == 0x200:  # ECU_Diag goes out too, every 100 ms
                replies.append(msg)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    assert not thread.is_alive()
    stats = result["stats"]
    while (msg := hil_bus.recv(timeout=0.0)) is not None:
        if msg.arbitration_id == 0x200:
            replies.append(msg)
    command = db.get_message_by_name("ECU_Command")
    decoded = [command.decode(m.data) for m in replies]
    assert len(replies) == stats.frames_sent == stats.cycles
    assert stats.rx_errors == 0 and stats.tx_errors == 0
    assert [d["AliveCounter"] for d in decoded] == [k % 16 for k in range(len(decoded))]
    assert decoded[-1]["InjectorPulseWidth"] == pytest.approx(4.203, abs=1e-9)


class _BrokenBus:
    """A bus whose every call fails, as a bus-off controller would."""

    def recv(self, timeout: float | None = None) -> can.Message | None:
        raise can.CanOperationError("bus off")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("bus off")


def test_run_realtime_counts_bus_errors(db: Any, cal: EcuCalibration) -> None:
    node = EcuNode(db, cal)
    stats = node.run_realtime(_BrokenBus(), 0.05)  # type: ignore[arg-type]
    assert stats.cycles >= 1
    assert stats.tx_errors == stats.cycles and stats.frames_sent == 0
    assert stats.rx_errors >= stats.cycles
    # nothing left: the next frame still carries counter 0
    command = db.get_message_by_name("ECU_Command")
    assert command.decode(node.step(1.0).data)["AliveCounter"] == 0


def test_ecu_process_on_virtual_bus(db: Any) -> None:
    from hil.config import load_config
    from hil.ecu.process import run_ecu_process

    channel = f"ecu-proc-{uuid.uuid4().hex}"
    with can.Bus(interface="virtual", channel=channel) as hil_bus:
        stats = run_ecu_process(load_config(), {"interface": "virtual", "channel": channel},
                                duration_s=0.05)
        replies = []
        while (msg := hil_bus.recv(timeout=0.0)) is not None:
            if msg.arbitration_id == 0x200:  # not ECU_Diag
                replies.append(msg)
    assert stats.cycles >= 1 and stats.frames_sent == stats.cycles == len(replies)
    assert all(m.arbitration_id == 0x200 for m in replies)
    assert "cycles" in str(stats)


def test_ecu_process_bad_bus_is_a_bus_error() -> None:
    from hil.config import load_config
    from hil.ecu.process import run_ecu_process
    from hil.errors import BusError

    with pytest.raises(BusError, match="cannot open the CAN bus"):
        run_ecu_process(load_config(), {"interface": "no-such-interface", "channel": "x"},
                        duration_s=0.01)


# The frame trigger's timing (steps on HIL_Engine1, on the clock without it) is tested on a fake
# clock in test_ecu_triggers.py: on a busy host a 4 ms sleep of this thread can become 8 ms,
# and then the ECU rightly steps on its clock first.
