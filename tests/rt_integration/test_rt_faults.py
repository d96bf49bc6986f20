"""Faults and E2E under the real-time clock, in one 1 s run with the reference ECU in a thread,
both on the E2E contract (configs/examples/e2e.yaml): the scheduled windows appear in the
deadline report's events (in time order, stamped with their scheduled times), the log gets the
fault columns, a bus fault on the command frames acts on the target's receive side (the gateway),
and both sides' E2E checks run and are counted."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import can

from hil.can.settings import load_can
from hil.config import load_config
from hil.ecu.calibration import calibration_from_config
from hil.ecu.node import EcuNode
from hil.resources import resource_path

from .conftest import (
    RING_OVERRIDE,
    SWITCH_INTERVAL_S,
    EcuThread,
    StampingBus,
    new_channel,
    options,
    read_log,
    run_target_in_thread_context,
)

FAULTS = (
    {"at_s": 0.3, "until_s": 0.6, "target": "sensors.map", "kind": "short_to_ground"},
    {"at_s": 0.5, "until_s": 0.7, "target": "can.ECU_Command", "kind": "wrong_crc"},
)


class E2eEcuThread(EcuThread):
    """The reference ECU on the configuration's own DBC and signal map (E2E included)."""

    def start(self) -> EcuThread:
        """Open the ECU's bus and start the loop (as the base class, with the configured map)."""
        node = self.node = EcuNode(load_can(self.cfg.tree), calibration_from_config(self.cfg.tree))
        self._raw = can.Bus(interface="virtual", channel=self.channel)
        bus = self.bus = StampingBus(self._raw)
        self.stop.clear()

        def body() -> None:
            self.stats = node.run_realtime(bus, self.stop)  # type: ignore[arg-type]

        self._thread = threading.Thread(target=body, name="hil-ecu-e2e", daemon=True)
        self._thread.start()
        return self


def test_faults_and_e2e_in_real_time(tmp_path: Path) -> None:
    cfg = load_config([resource_path("configs/examples/e2e.yaml")],
                      overrides=[RING_OVERRIDE, "ecu.fuel_mode=ams"])
    channel = new_channel("faults")
    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    ecu = E2eEcuThread(channel, cfg).start()
    try:
        report = run_target_in_thread_context(
            cfg, channel, options(tmp_path, "paper_tipin", 1.0, faults=FAULTS))
    finally:
        ecu.kill()
        sys.setswitchinterval(previous)
    events = [e for e in report["events"] if str(e["kind"]).startswith("fault_")]
    assert [(e["kind"], e["t_s"]) for e in events] == [
        ("fault_started", 0.3), ("fault_started", 0.5), ("fault_ended", 0.6), ("fault_ended", 0.7)]
    acted = report["faults"]["bus"]["acted"]["can.ECU_Command wrong_crc"]
    e2e = report["can"]["e2e"]["ECU_Command"]
    # every frame the gateway spoiled failed its CRC at the target (a busy host may add none)
    assert acted > 0 and e2e["status_counts"]["ERROR"] == acted
    assert e2e["protection"] == "P11 (CRC + counter)" and e2e["accepted"] > 0
    # 200 ms of wrong CRCs: one ERROR check per 10 ms timeout ends VALID within a few periods,
    # and no frame is accepted before the window ends: fail-safe throughout (whatever episodes
    # a busy host adds elsewhere)
    log = read_log(tmp_path / "log.csv")
    t = log["time_s"]
    assert (log["fail_safe"][(t > 0.56) & (t < 0.7)] == 1.0).all()
    assert e2e["transitions"].get("VALID->INVALID", 0) >= 1
    assert ecu.node is not None and ecu.node.e2e is not None
    assert ecu.node.e2e.summary()["HIL_Engine1"]["accepted"] > 0  # the ECU checked the HIL
    map_code = log["fault_sensors_map"]
    assert (map_code[(t > 0.31) & (t < 0.59)] == 2).all() and not map_code[t < 0.29].any()
