"""Faults under the real-time clock: the scheduled windows appear in the deadline report's events
(in time order, stamped with their scheduled times), the log gets the fault columns, and a bus
fault on the command frames acts on the target's receive side (the gateway) as in lockstep."""

from __future__ import annotations

import sys
from pathlib import Path

from .conftest import (
    SWITCH_INTERVAL_S,
    EcuThread,
    new_channel,
    options,
    read_log,
    rt_config,
    run_target_in_thread_context,
)

FAULTS = (
    {"at_s": 0.3, "until_s": 0.6, "target": "sensors.map", "kind": "short_to_ground"},
    {"at_s": 0.5, "until_s": 0.7, "target": "can.ECU_Command", "kind": "stop"},
)


def test_faults_in_real_time(tmp_path: Path) -> None:
    cfg = rt_config("ecu.fuel_mode=ams")
    channel = new_channel("faults")
    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    ecu = EcuThread(channel, cfg).start()
    try:
        report = run_target_in_thread_context(
            cfg, channel, options(tmp_path, "paper_tipin", 1.0, faults=FAULTS))
    finally:
        ecu.kill()
        sys.setswitchinterval(previous)
    events = [e for e in report["events"] if str(e["kind"]).startswith("fault_")]
    assert [(e["kind"], e["t_s"]) for e in events] == [
        ("fault_started", 0.3), ("fault_started", 0.5), ("fault_ended", 0.6), ("fault_ended", 0.7)]
    assert report["faults"]["bus"]["acted"]["can.ECU_Command stop"] > 0
    # the stop makes the target enter fail-safe after its command timeout (a busy host may add
    # episodes of its own elsewhere: only the one inside the window is asserted)
    timeout_s = float(cfg.get("io.command_timeout_s"))
    entered = [e["t_s"] for e in report["events"] if e["kind"] == "fail_safe_entered"]
    assert any(0.5 <= t <= 0.5 + 2 * timeout_s + 0.05 for t in entered), entered
    log = read_log(tmp_path / "log.csv")
    t, map_code = log["time_s"], log["fault_sensors_map"]
    assert (map_code[(t > 0.31) & (t < 0.59)] == 2).all() and not map_code[t < 0.29].any()
