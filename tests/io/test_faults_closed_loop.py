"""The fault chain closed around the plant, without the runner: plant -> sensors -> fault injector
-> ADC -> (decoded values) -> diagnosis -> reference ECU -> actuators -> actuator faults -> plant.

This is the wiring docs/faults.md asks the lead to make, built by hand in lockstep (ECU every
5 ms, plant every 0.5 ms, one sensor sample per ECU step, frame ages 0), so the issue's acceptance
case holds before it is wired into the runner: a MAP short to ground at 1.5 s (the YAML form) sets
P0107 within 0.5 s, the code stays while the fault does, and the engine keeps running with the port
A/F within 12-17 after 2.5 s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml

from hil.can.bus_faults_schedule import parse_can_faults
from hil.config import load_config
from hil.ecu import ReferenceEcu, calibration_from_config
from hil.ecu import layout as el
from hil.ecu.diagnosis import LIMP_MAP_MODEL, Diagnosis, DiagnosisCalibration
from hil.engine import layout as lay
from hil.engine.model import EngineModel, default_inputs
from hil.engine.params import params_from_config
from hil.io import sensor_kernel as sk
from hil.io.actuators import ActuatorModel, Commands
from hil.io.faults import injector_from_scenario
from hil.io.sensors import SensorModel

_INPUT_SIGNALS = (  # EcuInputs order: the DBC signal each input is decoded from
    (el.I_SPEED_RPM, "EngineSpeed"), (el.I_MAP_KPA, "ManifoldPressure"),
    (el.I_MAF_G_S, "MassAirFlow"), (el.I_THROTTLE_DEG, "ThrottlePosition"),
    (el.I_MAF_V, "MafSensorVoltage"), (el.I_EGO_V, "EgoVoltage"),
    (el.I_MANIFOLD_TEMP_DEGC, "ManifoldTemp"), (el.I_COOLANT_TEMP_DEGC, "CoolantTemp"),
    (el.I_AMBIENT_TEMP_DEGC, "AmbientTemp"), (el.I_BARO_KPA, "BaroPressure"),
)


def closed_loop(faults_yaml: str, t_end_s: float, throttle_deg: float = 8.0) -> dict[str, Any]:
    tree = load_config().tree
    cal = calibration_from_config(tree)
    plant = EngineModel(params_from_config(tree))
    plant.u[:] = default_inputs(tree)
    plant.u[lay.U_THROTTLE_DEG] = throttle_deg
    plant.trim()
    y = plant.step()
    act = ActuatorModel(tree)
    sensors = SensorModel(tree, seed=1)
    sensors.reset(y)
    _, others = parse_can_faults(yaml.safe_load(faults_yaml))
    faults = injector_from_scenario(others, seed=2, tree=tree, actuators=act)
    ecu, diag = ReferenceEcu(cal), Diagnosis(DiagnosisCalibration(), cal)
    counts = np.zeros(sk.N_C, dtype=np.int64)
    inputs = np.zeros(el.N_IN)
    rec: dict[str, list[float]] = {"t": [], "af_port": [], "speed_rpm": [], "map_in": [],
                                   "map_sub": [], "p0107": [], "limp": []}
    for k in range(round(t_end_s / 0.005)):
        t = k * 0.005
        sensors.sample(counts, faults.apply_sensors(t, sensors.state))
        values = sensors.values()
        for slot, name in _INPUT_SIGNALS:
            inputs[slot] = values[name]
        sub = diag.step(inputs, t)
        out = ecu.step_into(sub, t)
        act.apply(Commands(out[el.O_PULSE_WIDTH_MS], out[el.O_SOI_TO_IVC_DEG],
                           out[el.O_SPARK_ADV_DEG], out[el.O_EGR_PCT], out[el.O_IAC_PCT]), plant.u)
        faults.apply_actuators(t, plant.u)  # the last writer
        for _ in range(10):
            y = plant.step()
            sensors.step(y, plant.dt_s)
        for key, value in (("t", t), ("af_port", y[lay.Y_AF_PORT]),
                           ("speed_rpm", y[lay.Y_SPEED_RPM]), ("map_in", inputs[el.I_MAP_KPA]),
                           ("map_sub", sub[el.I_MAP_KPA]), ("p0107", diag.is_active("P0107")),
                           ("limp", diag.limp)):
            rec[key].append(float(value))
    result: dict[str, Any] = {k: np.array(v) for k, v in rec.items()}
    result["events"] = faults.events()
    result["history"] = diag.history()
    return result


@pytest.mark.slow
def test_map_short_to_ground_sets_p0107_and_the_engine_runs_on() -> None:
    r = closed_loop("[{at_s: 1.5, until_s: 4.0, target: sensors.map, kind: short_to_ground}]",
                    t_end_s=4.0)
    t = r["t"]
    assert r["history"] == ["P0107"]  # and no false positive before or beside it
    assert np.all(r["map_in"][t >= 1.5] == pytest.approx(4.7222, abs=1e-3))
    set_s = float(t[r["p0107"] > 0][0])
    assert 1.5 < set_s <= 2.0
    assert np.all(r["p0107"][t >= set_s] == 1.0)  # stays while the fault does
    assert np.all(r["limp"][t >= set_s].astype(int) & LIMP_MAP_MODEL)
    assert np.all(r["map_sub"][t >= set_s] > 20.0)  # the estimate, not 4.7 kPa
    late = t > 2.5
    assert r["af_port"][late].min() >= 12.0 and r["af_port"][late].max() <= 17.0
    assert r["speed_rpm"][late].min() > 500.0
    assert [(e.t_s, e.event) for e in r["events"]] == [(1.5, "fault_started")]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("fault", "code"),
    [
        ("{at_s: 1.0, target: sensors.maf, kind: short_to_ground}", "P0102"),
        ("{at_s: 1.0, target: sensors.coolant, kind: open_circuit}", "P0118"),
        ("{at_s: 1.0, target: sensors.ego, kind: short_to_supply}", "P0132"),
    ],
    ids=["maf_short", "coolant_open", "ego_short_to_supply"],
)
def test_sensor_fault_sets_its_code_and_limp_home_keeps_the_engine_running(
        fault: str, code: str) -> None:
    r = closed_loop(f"[{fault}]", t_end_s=3.0)
    t = r["t"]
    assert r["history"] == [code]
    # the substitute takes over at the first faulty sample (within a frame period), the code
    # after its debounce
    assert 1.0 <= float(t[np.asarray(r["limp"]) > 0][0]) <= 1.0 + 0.011
    late = t > 2.0
    assert r["af_port"][late].min() >= 12.0 and r["af_port"][late].max() <= 17.0
    assert r["speed_rpm"][late].min() > 500.0
