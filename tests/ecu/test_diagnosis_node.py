"""Diagnosis wired into EcuNode: faulty frames in, the code set after its debounce, the ECU_Diag
frame out (cyclic and on change), and the HIL's decoder (hil.io.diag_rx) reading it back."""

from __future__ import annotations

import copy
from typing import Any

import can
import numpy as np
import pytest

from hil.can.dbc import load_dbc
from hil.can.dtc import DTC_CODES, with_default_diagnosis
from hil.can.signal_map import DEFAULT_MAP, resolve
from hil.ecu import EcuCalibration, EcuNode
from hil.ecu import layout as lay
from hil.ecu.controller import ReferenceEcu
from hil.errors import DbcError
from hil.io.diag_rx import DiagReceiver

ENGINE1 = {"EngineSpeed": 2500.0, "ManifoldPressure": 25.0, "MassAirFlow": 15.2,
           "ThrottlePosition": 5.0, "MafSensorVoltage": 2.0, "Engine1Counter": 0}
ENGINE2 = {"EgoVoltage": 0.45, "ManifoldTemp": 27.0, "CoolantTemp": 90.0, "AmbientTemp": 25.0,
           "BaroPressure": 101.3, "Engine2Counter": 0}


def _frame(db: Any, name: str, values: dict[str, float]) -> can.Message:
    message = db.get_message_by_name(name)
    return can.Message(arbitration_id=message.frame_id, is_extended_id=False,
                       data=message.encode(values))


def _drive(node: EcuNode, db: Any, steps: int, map_kpa: Any) -> list[tuple[float, dict[str, Any]]]:
    """Feed both frames every 5 ms step (MAP from ``map_kpa(t)``); the decoded ECU_Diag frames."""
    diag = db.get_message_by_name("ECU_Diag")
    out = []
    for k in range(steps):
        t = 0.005 * k
        node.on_frame(_frame(db, "HIL_Engine1", {**ENGINE1, "ManifoldPressure": map_kpa(t)}), t)
        node.on_frame(_frame(db, "HIL_Engine2", ENGINE2), t)
        node.step(t)
        msg = node.diag_message(t)
        if msg is not None:
            assert msg.arbitration_id == 0x202 and msg.dlc == 8
            out.append((t, diag.decode(bytes(msg.data))))
    return out


def _short_from(t0: float) -> Any:
    return lambda t: 4.7222222 if t >= t0 - 1e-9 else 25.0  # code 0: a MAP short to ground


def test_map_short_sets_p0107_after_the_debounce_and_the_frame_says_so(
        db: Any, cal: EcuCalibration) -> None:
    node = EcuNode(db, cal)
    frames = _drive(node, db, 120, _short_from(0.2))
    assert node.ecu.diagnosis is not None
    times = [t for t, _ in frames]
    # cyclic every 100 ms from the first step; P0107 sets at 0.2 + 0.1 s, with a cyclic one
    assert times == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    first, at_set = frames[0][1], frames[3][1]
    assert (first["DtcCount"], first["Mil"], first["LimpHome"], first["Dtc1"]) == (0, 0, 0, 0)
    assert (at_set["DtcCount"], at_set["Mil"], at_set["LimpHome"]) == (1, 1, 1)
    assert (at_set["Dtc1"], at_set["Dtc2"], at_set["Dtc3"]) == (0x0107, 0, 0)
    assert [f["DiagCounter"] for _, f in frames] == list(range(6))
    assert node.ecu.diagnosis.active_codes() == ["P0107"]
    assert node.counts["diag_sent"] == 6


def test_the_substitute_replaces_the_map_before_the_code_sets(db: Any, cal: EcuCalibration) -> None:
    node, plain = EcuNode(db, cal), ReferenceEcu(cal)
    _drive(node, db, 41, _short_from(0.2))  # to 0.2 s: the first faulty sample, no code yet
    diag = node.ecu.diagnosis
    assert diag is not None and diag.active_codes() == []
    sub = diag.substituted
    assert sub[lay.I_MAP_KPA] == pytest.approx(diag.map_estimate_kpa(2500.0, 5.0, 101.3), abs=0.3)
    inputs = node.inputs(0.2)
    assert inputs.map_kpa == pytest.approx(4.722, abs=1e-3)  # what came in
    plain.step_into(np.array(inputs, dtype=np.float64), 0.2)
    assert plain.out[lay.O_FAULTS] != 0.0  # the plain controller flags it; the node's does not
    assert node.ecu.out[lay.O_FAULTS] == 0.0


def test_healthy_frames_give_the_plain_controllers_outputs(db: Any, cal: EcuCalibration) -> None:
    node, plain = EcuNode(db, cal), ReferenceEcu(cal)
    for k in range(60):
        t = 0.005 * k
        node.on_frame(_frame(db, "HIL_Engine1", ENGINE1), t)
        node.on_frame(_frame(db, "HIL_Engine2", ENGINE2), t)
        node.step(t)
        plain.step_into(np.array(node.inputs(t), dtype=np.float64), t)
        assert node.ecu.out.tobytes() == plain.out.tobytes()


def test_diagnosis_disabled_sends_no_frame(db: Any, cal: EcuCalibration) -> None:
    from dataclasses import replace

    off = replace(cal, diagnosis=replace(cal.diagnosis, enabled=False))
    node = EcuNode(db, off)
    node.step(0.0)
    assert node.ecu.diagnosis is None and node.diag_message(0.0) is None


def test_the_hil_decodes_the_frame_into_dtc_columns(db: Any, cal: EcuCalibration) -> None:
    cmap = resolve(load_dbc())
    rx = DiagReceiver(cmap)
    node = EcuNode(db, cal)
    diag_msg = db.get_message_by_name("ECU_Diag")
    for k in range(81):
        t = 0.005 * k
        node.on_frame(_frame(db, "HIL_Engine1", {**ENGINE1, "ManifoldPressure":
                                                 _short_from(0.2)(t)}), t)
        node.on_frame(_frame(db, "HIL_Engine2", ENGINE2), t)
        node.step(t)
        msg = node.diag_message(t)
        if msg is not None:
            assert rx.matches(msg)
            rx.take(msg, round(t * 1e9))
        if k == 0:
            assert not rx.row.any()  # the first frame: no code
    assert rx.row[DTC_CODES.index("P0107")] == 1.0 and rx.row.sum() == 1.0
    assert rx.take_transitions() == [(300_000_000, "P0107", True)]
    assert rx.mil and rx.dtc_count == 1 and rx.counters == {"received": 5, "accepted": 5,
                                                            "bad_length": 0}
    rx.take(can.Message(arbitration_id=diag_msg.frame_id, data=b"\x00" * 4,
                        is_extended_id=False), 0)
    assert rx.counters["bad_length"] == 1
    event = DiagReceiver.event(0.3, 600, "P0107", True)
    assert event["kind"] == "dtc_set" and event["text"] == (
        "DTC P0107 set at t = 0.3000 s (MAP circuit low)")


def test_a_map_without_diagnosis_works(db: Any, cal: EcuCalibration) -> None:
    cmap = resolve(load_dbc(), DEFAULT_MAP)  # the shipped map as given: no diagnosis section
    assert cmap.diag_frame is None and cmap.diagnosis == {}
    node = EcuNode(cmap, cal)
    node.step(0.0)
    assert node.ecu.diagnosis is not None  # the ECU still diagnoses, it only cannot say so
    assert node.diag_message(0.0) is None
    with pytest.raises(ValueError, match="no diagnosis frame"):
        DiagReceiver(cmap)


def test_diagnosis_must_have_a_frame_of_its_own() -> None:
    smap = copy.deepcopy(with_default_diagnosis(DEFAULT_MAP, ("ECU_Diag",)))
    smap["diagnosis"]["dtc_1"] = "ECU_Command.AliveCounter"
    del smap["frames"]["ECU_Command"]
    with pytest.raises(DbcError, match="the diagnosis signals must travel in one ECU frame of "
                                       "their own, found them in ECU_Command, ECU_Diag"):
        resolve(load_dbc(), smap)


def test_ecu_diagnosis_config_section() -> None:
    from hil.config import load_config
    from hil.ecu import calibration_from_config
    from hil.errors import ConfigError

    cfg = load_config(overrides=["ecu.diagnosis.enabled=false", "ecu.diagnosis.debounce_s=0.2"])
    diag = calibration_from_config(cfg.tree).diagnosis
    assert (diag.enabled, diag.debounce_s, diag.heal_s) == (False, 0.2, 1.0)
    with pytest.raises(ConfigError, match=r"ecu\.diagnosis\.nope: unknown key"):
        load_config(overrides=["ecu.diagnosis.nope=1"])
    with pytest.raises(ConfigError, match=r"ecu\.diagnosis\.debounce_s = -1(\.0)?: expected a "
                                          r"number >= 0"):
        load_config(overrides=["ecu.diagnosis.debounce_s=-1"])
