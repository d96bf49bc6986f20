"""AUTOSAR E2E in the runs: the small fuzz (issue 10's acceptance, scaled down) and bus faults
against E2E-protected frames in lockstep, with the statuses the report counts."""

from __future__ import annotations

from typing import Any

import pytest

from hil.config import Config, load_config
from hil.resources import resource_path
from hil.runner.offline import simulate
from hil.scenario import parse_scenario
from hil.testing.fuzz import run_fuzz


@pytest.fixture(scope="module")
def e2e_cfg() -> Config:
    return load_config([resource_path("configs/examples/e2e.yaml")])


def test_small_fuzz_applies_no_random_frame(e2e_cfg: Config, cfg: Config) -> None:
    """1 000 random frames at 4 000/s (the full 20 000: scripts/fuzz_commands.py)."""
    r = run_fuzz(e2e_cfg, frames=1000, seed=1)
    assert r.e2e and r.frames == 1000
    assert (r.random_applied, r.clamped_commands, r.fail_safe_entries) == (0, 0, 0)
    assert r.ecu_accepted_pct >= 90.0
    status = r.can["e2e"]["ECU_Command"]["status_counts"]
    rx = r.can["rx"]["ECU_Command"]
    # every frame on the command id was checked; the rejected ones by length or by E2E
    assert sum(status.values()) == rx["received"] == rx["accepted"] + rx["bad_length"] + rx["e2e_rejected"]
    # the same fuzz on the alive counter alone: random frames get applied (the finding)
    plain = run_fuzz(cfg, frames=500, seed=1)
    assert not plain.e2e and plain.random_applied > 0 and plain.fail_safe_entries > 0


SCEN = {
    "duration_s": 1.0,
    "inputs": {"throttle_deg": 8.0},
    "faults": [
        {"at_s": 0.3, "until_s": 0.4, "target": "can.ECU_Command", "kind": "wrong_crc"},
        {"at_s": 0.6, "until_s": 0.7, "target": "can.ECU_Command", "kind": "counter_freeze",
         "recompute_crc": True},
        {"at_s": 0.8, "until_s": 0.85, "target": "can.HIL_Engine1", "kind": "corrupt", "bits": 3},
    ],
}


@pytest.fixture(scope="module")
def faulted(e2e_cfg: Config) -> Any:
    return simulate(e2e_cfg, parse_scenario(SCEN), ecu="ams", seed=0)


def test_bus_faults_against_e2e(faulted: Any) -> None:
    e2e = faulted.info["can"]["e2e"]["ECU_Command"]
    counts = e2e["status_counts"]
    assert counts["ERROR"] == 20  # 100 ms of wrong CRCs, 5 ms frames
    assert counts["REPEATED"] >= 19  # the frozen counter (the CRC recomputed: only it is wrong)
    assert e2e["transitions"]["VALID->INVALID"] == 2 and e2e["state"] == "VALID"
    entered = [e["t_s"] for e in faulted.event_records if e["kind"] == "fail_safe_entered"]
    assert len(entered) == 2
    assert 0.3 < entered[0] < 0.35 and 0.6 < entered[1] < 0.65
    assert faulted.info["can"]["fail_safe_entries"] == 2
    # the reference ECU's checks of the HIL's frames: the corrupted HIL_Engine1 frames are ERROR
    ecu = faulted.info["ecu_e2e"]["HIL_Engine1"]
    assert ecu["protection"] == "P11 (CRC + counter)" and ecu["status_counts"]["ERROR"] == 10
    assert faulted.info["ecu_e2e"]["HIL_Status"]["protection"] == "counter only"


KINDS = [
    {"at_s": 0.2, "until_s": 0.25, "target": "can.ECU_Command", "kind": "duplicate"},
    {"at_s": 0.3, "until_s": 0.35, "target": "can.ECU_Command", "kind": "wrong_dlc", "dlc": 6},
    {"at_s": 0.4, "until_s": 0.45, "target": "can.ECU_Command", "kind": "counter_jump", "by": 3,
     "recompute_crc": True},
    {"at_s": 0.5, "until_s": 0.55, "target": "can.ECU_Command", "kind": "delay", "delay_s": 0.002},
    {"at_s": 0.6, "until_s": 0.62, "target": "can.ECU_Command", "kind": "burst", "n": 3,
     "random": True},
    {"at_s": 0.7, "until_s": 0.72, "target": "can.ECU_Command", "kind": "error_frame"},
    {"at_s": 0.8, "until_s": 0.85, "target": "can.HIL_Engine2", "kind": "drop"},
    {"at_s": 0.9, "until_s": 0.95, "target": "can.HIL_Engine1", "kind": "counter_repeat",
     "times": 2, "recompute_crc": True},
]


def test_each_bus_kind_reaches_the_receiver_as_documented(e2e_cfg: Config) -> None:
    """docs/e2e.md, *Bus faults*: what the receiving side sees, kind by kind (lockstep: exact)."""
    r = simulate(e2e_cfg, parse_scenario({"duration_s": 1.0, "inputs": {"throttle_deg": 8.0},
                                          "faults": KINDS}), ecu="ams", seed=0)
    can_info = r.info["can"]
    acted = r.info["faults"]["bus"]["acted"]
    assert acted == {"can.ECU_Command burst": 4, "can.ECU_Command counter_jump": 10,
                     "can.ECU_Command delay": 10, "can.ECU_Command duplicate": 10,
                     "can.ECU_Command error_frame": 4, "can.ECU_Command wrong_dlc": 10,
                     "can.HIL_Engine1 counter_repeat": 2, "can.HIL_Engine2 drop": 5}
    counts = can_info["e2e"]["ECU_Command"]["status_counts"]
    assert counts["REPEATED"] == 10  # one per copy
    assert can_info["rx"]["ECU_Command"]["bad_length"] == 10  # wrong DLC: ERROR by length
    assert counts["ERROR"] == 10 + 3 * 4  # wrong DLC + the random burst frames
    assert counts["WRONGSEQUENCE"] >= 2  # the jump in and the jump back
    assert can_info["rx_error_frames"] == 4
    # the ECU's side: the dropped HIL_Engine2 frames time out, the repeated counters are seen
    ecu = r.info["ecu_e2e"]
    assert ecu["HIL_Engine2"]["status_counts"]["NONEWDATA"] >= 1
    assert ecu["HIL_Engine1"]["status_counts"]["REPEATED"] == 2
    # a copy of every frame keeps the window at 2-3 OKs of 5 (below min_ok_state_valid part of
    # the time), a wrong DLC on every frame leaves no valid command: both end in fail-safe
    entered = [e["t_s"] for e in r.event_records if e["kind"] == "fail_safe_entered"]
    assert len(entered) == 2 and 0.2 < entered[0] < 0.25 and 0.3 < entered[1] < 0.35
