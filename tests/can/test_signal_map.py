"""The signal map against a DBC: the default map, the example's, subsets, and one error per
mistake naming the file, frame, signal and what is wrong."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from hil.can.dbc import Dbc, load_dbc
from hil.can.settings import CanSettings, load_can
from hil.can.signal_map import COMMANDS, DEFAULT_MAP, resolve
from hil.config import load_config
from hil.errors import ConfigError, DbcError, UnitError
from hil.resources import resource_path

EMS_CONFIG = resource_path("configs/examples/generic_ems.yaml")


@pytest.fixture(scope="module")
def dbc() -> Dbc:
    return load_dbc()


@pytest.fixture(scope="module")
def ems() -> Dbc:
    return load_dbc(resource_path("dbc/examples/generic_ems.dbc"))


def ems_map() -> dict[str, Any]:
    return copy.deepcopy(yaml.safe_load(EMS_CONFIG.read_text())["can"]["signal_map"])


def test_the_default_map(dbc: Dbc) -> None:
    cmap = resolve(dbc)
    assert [f.layout.name for f in cmap.sensor_frames] == ["HIL_Engine1", "HIL_Engine2"]
    assert [f.period_ns for f in cmap.sensor_frames] == [5_000_000, 10_000_000]
    assert cmap.status_frame is not None and cmap.status_frame.layout.name == "HIL_Status"
    assert cmap.command_frame is not None and cmap.command_frame.counter is not None
    assert cmap.command_frame.counter.name == "AliveCounter"
    assert (cmap.hil_node, cmap.ecu_node) == ("HIL", "ECU")
    assert cmap.open_loop_commands == () and cmap.unsent_sensors == ()
    assert all((ms.gain, ms.bias) == (1.0, 0.0) for ms in cmap.sensors.values())
    assert tuple(cmap.commands) == tuple(COMMANDS)


def test_the_example_map(ems: Dbc) -> None:
    cmap = resolve(ems, ems_map())
    frames = {f.layout.name: f for f in cmap.sensor_frames}
    assert frames["EngSensors2"].period_ns == 10_000_000  # from the map: no GenMsgCycleTime
    assert cmap.sensors["map_kpa"].factor == pytest.approx(0.41394335511983)  # hPa -> kPa
    assert cmap.sensors["coolant_temp_degc"].offset == pytest.approx(-40.0)  # K -> degC
    assert cmap.sensors["maf_g_s"].factor == pytest.approx(0.01)  # kg/h -> g/s
    assert cmap.commands["pulse_width_ms"].factor == pytest.approx(1e-3)  # us -> ms
    assert (cmap.hil_node, cmap.ecu_node) == ("TestRig", "EMS")
    rest = resolve(ems, ems_map(), rest_bus=True).rest_frames
    assert [(f.layout.name, f.pages) for f in rest] == [("EngSensors3", (0, 1, 2)), ("RigInfo", ())]


def test_a_subset_map(dbc: Dbc) -> None:
    smap = copy.deepcopy(DEFAULT_MAP)
    del smap["commands"]["egr_pct"], smap["commands"]["iac_pct"], smap["sensors"]["maf_v"]
    cmap = resolve(dbc, smap)
    assert cmap.open_loop_commands == ("egr_pct", "iac_pct")
    assert cmap.unsent_sensors == ("maf_v",)


def error_of(dbc: Dbc, smap: dict[str, Any], where: str = "can.signal_map") -> str:
    with pytest.raises(DbcError) as err:
        resolve(dbc, smap, where=where)
    return str(err.value)


def test_the_ego_travels_as_the_map_says(ems: Dbc) -> None:
    smap = ems_map()
    del smap["sensors"]["ego_v"]
    smap["sensors"]["ego_lambda"] = {"signal": "EngSensors2.LambdaSensVolt", "unit": "lambda"}
    cmap = resolve(ems, smap)
    assert cmap.sensors["ego_lambda"].unit == "lambda" and "ego_v" not in cmap.unsent_sensors
    smap["sensors"]["ego_v"] = "EngSensors2.OilPress"
    assert error_of(ems, smap) == (
        "can.signal_map: sensors: one EGO quantity at most (the narrowband voltage ego_v, or the "
        "wideband ego_lambda or ego_afr), got ego_v, ego_lambda")
    del smap["sensors"]["ego_v"]
    smap["sensors"]["ego_afr"] = "EngSensors3.AirFuelRatio"
    assert error_of(ems, smap, where="generic_ems.yaml") == (
        "generic_ems.yaml: sensors: one EGO quantity at most (the narrowband voltage ego_v, or the "
        "wideband ego_lambda or ego_afr), got ego_lambda, ego_afr")


def test_a_quantity_on_a_page_of_a_multiplexed_frame(ems: Dbc) -> None:
    smap = ems_map()
    smap["sensors"]["ego_lambda"] = smap["sensors"].pop("ego_v")
    smap["sensors"]["ego_lambda"] = "EngSensors3.LambdaAct"
    cmap = resolve(ems, smap)
    mf = next(f for f in cmap.sensor_frames if f.layout.name == "EngSensors3")
    assert mf.pages == (0, 1, 2) and cmap.sensors["ego_lambda"].pages == (0,)
    assert [ms.quantity for ms in mf.page_signals(0)] == ["ego_lambda"]
    assert mf.page_signals(1) == () and mf.period_ns == 10_000_000
    # a page the signal is not on, a page of a plain frame, the selector itself
    smap["sensors"]["ego_lambda"] = {"signal": "EngSensors3.LambdaAct", "page": 3}
    assert error_of(ems, smap) == (
        f'{ems.path}: signal "LambdaAct" of message "EngSensors3" (0x3a1) is on page(s) 0 of '
        'selector "EngSens3Page": sensors.ego_lambda.page = 3 does not exist there')
    smap["sensors"]["ego_lambda"] = {"signal": "EngSensors2.LambdaSensVolt", "page": 0,
                                     "unit": "lambda"}
    assert error_of(ems, smap) == (
        f'{ems.path}: signal "LambdaSensVolt" of message "EngSensors2" (0x3a0): '
        "sensors.ego_lambda.page = 0, but the message is not multiplexed")
    smap["sensors"]["ego_lambda"] = {"signal": "EngSensors3.EngSens3Page", "unit": "lambda"}
    assert error_of(ems, smap) == (
        f'{ems.path}: signal "EngSens3Page" of message "EngSensors3" (0x3a1) is the multiplexer '
        "selector: it cannot carry sensors.ego_lambda (the HIL sets it to the page it sends)")
    smap["sensors"]["ego_lambda"] = {"signal": "EngSensors3.LambdaAct", "page": "zero"}
    assert error_of(ems, smap) == ("can.signal_map: sensors.ego_lambda.page: expected a selector "
                                   "value (an integer >= 0), got 'zero'")





def test_missing_frame_and_signal(ems: Dbc) -> None:
    smap = ems_map()
    smap["sensors"]["map_kpa"] = "EngSensors9.ManAbsPress"
    assert error_of(ems, smap) == (
        f'{ems.path}: no message "EngSensors9" (signal map key sensors.map_kpa); the DBC has '
        "EngSensors1, EngSensors2, EngSensors3, RigStatus, RigInfo, EMS_Actuators, TCU_Status")
    smap["sensors"]["map_kpa"] = "EngSensors1.Boost"
    assert error_of(ems, smap) == (
        f'{ems.path}: message "EngSensors1" (0x18fef100) has no signal "Boost" (signal map key '
        "sensors.map_kpa); it has EngSpeed, ManAbsPress, AirMassFlow, ThrPos, AirMassSensVolt, "
        "EngSensors1Cnt")


def test_wrong_unit(ems: Dbc) -> None:
    smap = ems_map()
    smap["sensors"]["map_kpa"] = "EngSensors1.EngSpeed"
    smap["sensors"]["speed_rpm"] = "EngSensors1.ManAbsPress"
    with pytest.raises(UnitError) as err:
        resolve(ems, smap)
    assert str(err.value) == (
        f'{ems.path}: signal "ManAbsPress" of message "EngSensors1" (0x18fef100) has unit "hPa", '
        "expected a speed unit (rpm, rad/s) for sensors.speed_rpm: unit \"hPa\" (pressure) "
        'cannot be converted to "rpm" (speed); speed units: rpm, rad/s')


def test_missing_period(ems: Dbc) -> None:
    smap = ems_map()
    del smap["frames"]["EngSensors2"]["period_ms"]
    assert error_of(ems, smap) == (
        f'{ems.path}: message "EngSensors2" (0x3a0) (sensor frame) has no period: no '
        "GenMsgCycleTime in the DBC and no signal map frames.EngSensors2.period_ms")


def test_an_id_sent_by_both_hil_and_ecu(ems: Dbc) -> None:
    smap = ems_map()
    smap["sensors"]["throttle_deg"] = {"signal": "EMS_Actuators.FuelPumpReq", "unit": "deg"}
    assert error_of(ems, smap) == (
        'can.signal_map: message "EMS_Actuators" (0x0a0) carries sensors (HIL) and commands '
        "(ECU): a frame has one sender")
    smap = ems_map()
    smap["sensors"]["throttle_deg"] = {"signal": "TCU_Status.TorqueReduction", "unit": "deg"}
    text = error_of(ems, {**smap, "nodes": {"hil": "TestRig", "ecu": "TCU"}})
    assert text.startswith(f'{ems.path}: message "TCU_Status" (0x1f0) is sent by TCU: the map '
                           "makes the HIL (TestRig) send it, but TCU sends it too")


def test_commands_in_one_frame_and_no_double_use(dbc: Dbc) -> None:
    smap = copy.deepcopy(DEFAULT_MAP)
    smap["sensors"]["maf_v"] = {"signal": "HIL_Engine1.EngineSpeed", "unit": "V"}
    assert error_of(dbc, smap) == ('can.signal_map: sensors.maf_v and sensors.speed_rpm both name'
                                   ' signal "EngineSpeed" of message "HIL_Engine1" (0x100)')


def test_unknown_keys_and_forms(dbc: Dbc) -> None:
    assert error_of(dbc, {"sensor": {}}) == (
        "can.signal_map: unknown key 'sensor' (known: commands, diagnosis, frames, nodes, sensors, status)")
    assert error_of(dbc, {"sensors": {"rpm": "A.B"}}) == (
        "can.signal_map: sensors.rpm: unknown quantity (known: speed_rpm, map_kpa, maf_g_s, maf_v,"
        " throttle_deg, ego_v, ego_lambda, ego_afr, manifold_temp_degc, coolant_temp_degc, "
        "ambient_temp_degc, baro_kpa)")
    assert error_of(dbc, {"sensors": {"speed_rpm": "EngineSpeed"}}) == (
        "can.signal_map: sensors.speed_rpm: expected FRAME.SIGNAL, got 'EngineSpeed'")
    assert error_of(dbc, {"frames": {"HIL_Engine1": {"period_ms": -5}}}) == (
        "can.signal_map: frames.HIL_Engine1.period_ms: expected a number in (0, 65535] ms, "
        "got -5")


def test_the_config_section(tmp_path: Path) -> None:
    cfg = load_config([EMS_CONFIG])
    settings = CanSettings.from_config(cfg.tree)
    assert settings.dbc_path == resource_path("dbc/examples/generic_ems.dbc").resolve()
    assert load_can(cfg.tree).ecu_node == "EMS"
    # a relative path is resolved against the file that sets it
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "my.dbc").write_text(resource_path("dbc/hil_engine.dbc").read_text())
    conf = tmp_path / "my.yaml"
    conf.write_text("can:\n  dbc: sub/my.dbc\n")
    assert load_config([conf]).tree["can"]["dbc"] == str((tmp_path / "sub" / "my.dbc").resolve())
    conf.write_text("can:\n  dbc: nowhere.dbc\n")
    with pytest.raises(ConfigError) as err:
        load_config([conf])
    assert str(err.value) == f"{conf}: can.dbc: no DBC file 'nowhere.dbc' (relative to {tmp_path})"
    conf.write_text("can:\n  dbc: sub/my.dbc\n")
    with pytest.raises(DbcError, match="a DBC other than the shipped one needs a signal map"):
        load_can(load_config([conf]).tree)
    conf.write_text("can:\n  signal_map: {sensors: {rpm: X.Y}}\n")
    with pytest.raises(ConfigError, match=r"my.yaml: can.signal_map: sensors.rpm: unknown quantity"):
        load_config([conf])
