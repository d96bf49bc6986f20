"""Faults wired into the runs: each kind reaches the frames or the plant inputs as docs/faults.md
says, the log and the events carry them, and a seed replays a run exactly.

Sensor kinds are checked on the frames the data path sends (decoded by cantools, as the ECU
would); actuator kinds on the plant inputs ``u`` after each command service (writer 5, which
must not compound while a command is held); bus kinds in one short lockstep run with the ECU.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hil.config import Config, load_config
from hil.engine import layout as lay
from hil.errors import ConfigError
from hil.runner.datapath import DataPath
from hil.runner.offline import simulate
from hil.scenario import parse_scenario

SCEN = parse_scenario({"duration_s": 1.0, "inputs": {"throttle_deg": 8.0}})


def _datapath(cfg: Config, faults: list[dict[str, Any]], *, with_ecu: bool = False,
              seed: int = 0) -> DataPath:
    dp = DataPath(cfg, SCEN, dt_s=5e-4, record_period_s=1e-3, seed=seed, with_ecu=with_ecu,
                  faults=faults)
    dp.initialise()
    return dp


def _frames(dp: DataPath, t_end_s: float) -> list[tuple[float, str, dict[str, float]]]:
    """Run the plant open loop to ``t_end_s``, sending every due frame; decoded frames out."""
    db = dp.codec.db.db
    out = []
    while dp.step_index * dp.dt_s < t_end_s - 1e-12:
        dp.service_commands(None, 0)
        for msg in dp.encode_due_frames(dp.step_index * dp.dt_ns, dp.step_index, 0):
            m = db.get_message_by_frame_id(msg.arbitration_id)
            out.append((dp.step_index * dp.dt_s, m.name, m.decode(bytes(msg.data))))
        dp.advance(1)
    return out


def _signal(frames: list[tuple[float, str, dict[str, float]]], name: str, lo: float,
            hi: float) -> np.ndarray:
    return np.array([float(v[name]) for t, _, v in frames if lo <= t < hi and name in v])


@pytest.mark.parametrize(("target", "kind", "params", "signal", "expect"), [
    ("sensors.map", "short_to_ground", {}, "ManifoldPressure", 4.7222),        # code 0
    ("sensors.map", "short_to_supply", {}, "ManifoldPressure", 110.2778),      # code 255
    ("sensors.map", "open_circuit", {}, "ManifoldPressure", 4.7222),           # pull-down
    ("sensors.maf", "short_to_ground", {}, "MafSensorVoltage", 0.0),
    ("sensors.tps", "short_to_supply", {}, "ThrottlePosition", 101.25),
    ("sensors.ego", "stuck_at", {"value_v": 0.45}, "EgoVoltage", 0.451),
    ("sensors.coolant", "open_circuit", {}, "CoolantTemp", -40.0),             # NTC pull-up
    ("sensors.coolant", "short_to_ground", {}, "CoolantTemp", 215.0),
    ("sensors.manifold_air", "short_to_supply", {}, "ManifoldTemp", -40.0),
    ("sensors.baro", "short_to_ground", {}, "BaroPressure", 4.7222),
    ("sensors.speed", "lost", {}, "EngineSpeed", 0.0),
])
def test_sensor_kind_reaches_the_frame(cfg: Config, target: str, kind: str,
                                       params: dict[str, Any], signal: str, expect: float) -> None:
    dp = _datapath(cfg, [{"at_s": 0.05, "until_s": 0.1, "target": target, "kind": kind, **params}])
    frames = _frames(dp, 0.15)
    during = _signal(frames, signal, 0.05, 0.1)
    before, after = _signal(frames, signal, 0.0, 0.05), _signal(frames, signal, 0.1, 0.15)
    assert during.size and np.allclose(during, expect, atol=0.02), (during, expect)
    # healthy before, and again right after the window (the lags kept the true values)
    assert not np.allclose(before, expect, atol=0.02) and not np.allclose(after, expect, atol=0.02)


def test_sensor_offset_gain_and_stuck(cfg: Config) -> None:
    dp = _datapath(cfg, [
        {"at_s": 0.02, "until_s": 0.06, "target": "sensors.tps", "kind": "offset", "offset_v": 0.4},
        {"at_s": 0.06, "until_s": 0.1, "target": "sensors.speed", "kind": "erratic",
         "sigma_rpm": 800, "probability": 1.0},
    ])
    frames = _frames(dp, 0.12)
    healthy = _signal(frames, "ThrottlePosition", 0.0, 0.02).mean()
    shifted = _signal(frames, "ThrottlePosition", 0.02, 0.06).mean()
    assert shifted - healthy == pytest.approx(0.4 * 90.0 / 4.0, abs=0.3)  # 0.4 V on 4 V / 90 deg
    speed = _signal(frames, "EngineSpeed", 0.06, 0.1)
    assert np.std(np.diff(speed)) > 300.0  # jumps of ~800 rpm, every sample


def test_sensor_dynamic_kinds(cfg: Config) -> None:
    """stuck, gain, drift, noise, slow and intermittent on the MAF voltage, one window each."""
    windows = [(0.02, 0.04, "stuck", {}), (0.04, 0.06, "gain", {"gain": 0.5}),
               (0.06, 0.08, "drift", {"rate_v_per_s": 20.0}),
               (0.08, 0.13, "noise", {"sigma_v": 0.5}),
               (0.13, 0.15, "intermittent", {"inner": "short_to_ground", "duty": 0.5,
                                             "period_s": 0.01})]
    dp = _datapath(cfg, [{"at_s": a, "until_s": b, "target": "sensors.maf", "kind": k, **p}
                         for a, b, k, p in windows])
    frames = _frames(dp, 0.16)
    v = {k: _signal(frames, "MafSensorVoltage", a, b) for a, b, k, _ in windows}
    healthy = _signal(frames, "MafSensorVoltage", 0.0, 0.02).mean()
    assert np.ptp(v["stuck"]) == 0.0
    assert v["gain"].mean() == pytest.approx(0.5 * healthy, abs=0.03)
    assert v["drift"][-1] - v["drift"][0] == pytest.approx(20.0 * 0.015, abs=0.05)
    assert np.std(v["noise"]) > 0.25  # sigma 0.5 V on 10 samples
    assert (v["intermittent"] == 0.0).sum() == pytest.approx(v["intermittent"].size / 2, abs=1)
    assert _signal(frames, "MafSensorVoltage", 0.15, 0.16).mean() == pytest.approx(healthy, abs=0.05)


def test_slow_lags_the_voltage(cfg: Config) -> None:
    """slow (extra lag) on TPS during a throttle step: the faulted reading trails the healthy one."""
    scen = parse_scenario({"duration_s": 1.0, "inputs": {"throttle_deg": [[0, 5], [0.05, 5],
                                                                           [0.051, 30], [1, 30]]}})
    readings = []
    for faults in ([], [{"at_s": 0.0, "target": "sensors.tps", "kind": "slow", "tau_s": 0.05}]):
        dp = DataPath(cfg, scen, dt_s=5e-4, record_period_s=1e-3, seed=0, with_ecu=False,
                      faults=faults)
        dp.initialise()
        readings.append(_signal(_frames(dp, 0.12), "ThrottlePosition", 0.06, 0.07))
    healthy, slow = readings
    assert healthy.mean() > 29.0 and slow.mean() < healthy.mean() - 5.0


def _u_after_services(dp: DataPath, times_s: list[float]) -> list[np.ndarray]:
    out = []
    for t in times_s:
        n = round(t / dp.dt_s) - dp.step_index
        if n > 0:
            dp.advance(n)
        dp.service_commands(None, 0)
        out.append(dp.u.copy())
    return out


def test_actuator_kinds_reach_u_without_compounding(cfg: Config) -> None:
    dp = _datapath(cfg, [
        {"at_s": 0.1, "until_s": 0.2, "target": "actuators.injector", "kind": "flow_error",
         "fraction": 0.2},
        {"at_s": 0.2, "until_s": 0.3, "target": "engine.vacuum_leak", "kind": "step",
         "area_m2": 2e-5},
        {"at_s": 0.3, "until_s": 0.4, "target": "actuators.spark", "kind": "cut"},
        {"at_s": 0.4, "until_s": 0.5, "target": "actuators.egr", "kind": "stuck", "value_pct": 40},
        {"at_s": 0.4, "until_s": 0.5, "target": "actuators.iac", "kind": "stuck"},
    ])
    times = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
    u = _u_after_services(dp, times)
    fuel = lay.U_FUEL_PER_PULSE_KG
    base_fuel, base_leak = u[0][fuel], u[0][lay.U_LEAK_AREA_M2]
    # held for several services, scaled once (not 1.2**n)
    assert u[1][fuel] == pytest.approx(1.2 * base_fuel) and u[2][fuel] == pytest.approx(1.2 * base_fuel)
    assert u[3][lay.U_LEAK_AREA_M2] == pytest.approx(base_leak + 2e-5)
    assert u[4][lay.U_LEAK_AREA_M2] == pytest.approx(base_leak + 2e-5)
    assert u[5][fuel] == 0.0 and u[5][lay.U_PW_S] == 0.0 and u[6][lay.U_IDEAL_AF] == 0.0
    assert u[7][lay.U_EGR_CDA_M2] == pytest.approx(dp.actuators.egr_cda_m2(40.0))
    assert u[8][lay.U_IAC_FLOW_STD_KG_S] == u[7][lay.U_IAC_FLOW_STD_KG_S] == u[6][lay.U_IAC_FLOW_STD_KG_S]
    # the healthy values come back at the service after each window
    assert u[9][fuel] == pytest.approx(base_fuel)
    assert u[9][lay.U_LEAK_AREA_M2] == pytest.approx(base_leak)
    assert u[9][lay.U_EGR_CDA_M2] == pytest.approx(u[0][lay.U_EGR_CDA_M2])


def test_no_faults_no_columns_and_bad_entry_named(cfg: Config) -> None:
    dp = _datapath(cfg, [])
    assert dp.faults is None and not dp.needs_python_path
    assert not any(c.startswith("fault_") for c in dp.result({}).columns)
    with pytest.raises(ConfigError, match=r"^faults\[0\]: key 'gain' = -1: expected a number >= 0$"):
        _datapath(cfg, [{"at_s": 0, "target": "sensors.map", "kind": "gain", "gain": -1}])
    with pytest.raises(ConfigError, match=r"^faults\[1\]: key 'target' = 'can.Nope': expected one of"):
        simulate(cfg, SCEN, ecu="ams", duration_s=0.01, faults=[
            {"at_s": 0, "target": "sensors.map", "kind": "stuck"},
            {"at_s": 0, "target": "can.Nope", "kind": "stop"}])


FAULTS_YAML = {
    "duration_s": 1.2,
    "inputs": {"throttle_deg": 8.0},
    "faults": [
        {"at_s": 0.3, "until_s": 0.6, "target": "sensors.map", "kind": "noise", "sigma_v": 0.3},
        {"at_s": 0.4, "until_s": 0.5, "target": "can.ECU_Command", "kind": "stop"},
        {"at_s": 0.7, "until_s": 0.9, "target": "can.HIL_Engine1", "kind": "drop", "probability": 0.5},
        {"at_s": 0.8, "target": "actuators.injector", "kind": "flow_error", "fraction": 0.1},
    ],
}


@pytest.fixture(scope="module")
def faulted(cfg: Config) -> Any:
    scen = parse_scenario(FAULTS_YAML)
    return simulate(cfg, scen, ecu="ams", seed=3), simulate(cfg, scen, ecu="ams", seed=3)


def test_lockstep_log_events_and_replay(faulted: Any) -> None:
    a, b = faulted
    assert a.columns == b.columns and np.array_equal(a.data, b.data, equal_nan=True)  # replay
    t = a["time_s"]
    active = a["fault_active"]
    assert not active[t < 0.3].any() and active[(t >= 0.31) & (t < 0.59)].all()
    assert (a["fault_sensors_map"][(t > 0.31) & (t < 0.59)] == 9).all()  # noise
    assert (a["fault_can_ECU_Command"][(t > 0.41) & (t < 0.49)] == 1).all()  # stop
    assert (a["fault_actuators_injector"][t > 0.81] == 14).all()
    kinds = [(e["kind"], e.get("target")) for e in a.event_records if e["kind"].startswith("fault_")]
    assert kinds == [("fault_started", "sensors.map"), ("fault_started", "can.ECU_Command"),
                     ("fault_ended", "can.ECU_Command"), ("fault_ended", "sensors.map"),
                     ("fault_started", "can.HIL_Engine1"), ("fault_started", "actuators.injector"),
                     ("fault_ended", "can.HIL_Engine1")]
    # 100 ms without commands: fail-safe after the receiver's timeout, left after the window
    fs = [e for e in a.event_records if e["kind"] in ("fail_safe_entered", "fail_safe_left")]
    assert fs[0]["kind"] == "fail_safe_entered" and 0.4 < fs[0]["t_s"] <= 0.43
    assert any(e["kind"] == "fail_safe_left" and 0.5 <= e["t_s"] < 0.52 for e in fs)
    acted = a.info["faults"]["bus"]["acted"]
    assert acted["can.ECU_Command stop"] == 20  # 100 ms of a 5 ms frame
    assert 10 < acted["can.HIL_Engine1 drop"] < 30  # half of 40 frames


def test_needs_python_path_predicate(cfg: Config) -> None:
    """One answer before and after the data path is built: faults or E2E need the Python path."""
    from hil.resources import resource_path
    from hil.runner.faults import needs_python_path

    fault = [{"at_s": 0.1, "target": "sensors.map", "kind": "stuck"}]
    assert not needs_python_path(cfg, SCEN) and not _datapath(cfg, []).needs_python_path
    assert needs_python_path(cfg, SCEN, fault) and _datapath(cfg, fault).needs_python_path
    e2e = load_config([resource_path("configs/examples/e2e.yaml")])
    assert needs_python_path(e2e, SCEN) and _datapath(e2e, []).needs_python_path
