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
    """2 000 random frames at 4 000/s (the full 20 000: scripts/fuzz_commands.py)."""
    r = run_fuzz(e2e_cfg, frames=2000, seed=1)
    assert r.e2e and r.frames == 2000
    assert (r.random_applied, r.clamped_commands, r.fail_safe_entries) == (0, 0, 0)
    assert r.ecu_accepted_pct >= 90.0
    status = r.can["e2e"]["ECU_Command"]["status_counts"]
    rx = r.can["rx"]["ECU_Command"]
    # every frame on the command id was checked; the rejected ones by length or by E2E
    assert sum(status.values()) == rx["received"] == rx["accepted"] + rx["bad_length"] + rx["e2e_rejected"]
    # the same fuzz on the alive counter alone: random frames get applied (the finding)
    plain = run_fuzz(cfg, frames=2000, seed=1)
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
