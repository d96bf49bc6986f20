"""The fused lockstep loop against the Python data path (the reference): every log column, the
events, the CAN counts and the bus log byte-identical (issue 12, item 2), for both fuelling
modes with the ECU's on-board diagnosis on (the default: ``ECU_Diag`` every 100 ms, the
``dtc_*`` columns) and off. DTCs that set and clear: ``test_fused_lockstep_diag.py``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.config import Config, load_config
from hil.runner import fused_lockstep
from hil.runner.offline import simulate
from hil.runner.recorder import SimResult
from hil.scenario import load_scenario

#: long enough for the tip-in at 1 s (a transient, fuel-film compensation, EGO trim active)
DURATION_S = 1.3


def _run(cfg: Config, ecu: str | None, fused: bool, bus_log: Path | None = None,
         scenario: str = "paper_tipin") -> SimResult:
    saved = fused_lockstep.ENABLED
    fused_lockstep.ENABLED = fused
    try:
        return simulate(cfg, load_scenario(scenario), ecu=ecu, duration_s=DURATION_S, seed=3,
                        bus_log=bus_log)
    finally:
        fused_lockstep.ENABLED = saved


#: the runs compared: ECU mode and whether its diagnosis is on
MODES = {"plant": (None, True), "ams": ("ams", True), "speed-density": ("speed-density", True),
         "ams-nodiag": ("ams", False), "speed-density-nodiag": ("speed-density", False)}


@pytest.fixture(scope="module")
def pairs(cfg: Config, tmp_path_factory: pytest.TempPathFactory
          ) -> dict[str, tuple[SimResult, ...]]:
    """(Python path, fused path) per mode; AMS (with its diagnosis) with bus logs."""
    no_diag = load_config(overrides=["ecu.diagnosis.enabled=false"])
    out: dict[str, tuple[SimResult, ...]] = {}
    logs = tmp_path_factory.mktemp("buslogs")
    for key, (ecu, diag) in MODES.items():
        c = cfg if diag else no_diag
        if key == "ams":
            out[key] = (_run(c, ecu, False, logs / "python.asc"),
                        _run(c, ecu, True, logs / "fused.asc"))
        else:
            out[key] = (_run(c, ecu, False), _run(c, ecu, True))
    return out


@pytest.mark.parametrize("mode", list(MODES))
def test_every_log_column_is_byte_identical(pairs: dict[str, tuple[SimResult, ...]],
                                            mode: str) -> None:
    slow, fast = pairs[mode]
    assert fast.info["lockstep_path"] == (None if mode == "plant" else "fused")
    assert slow.info["lockstep_path"] == (None if mode == "plant" else "fused lockstep disabled")
    assert ("dtc_P0107" in fast.columns) == (mode != "plant")  # NaN columns without diagnosis
    assert fast.columns == slow.columns
    assert fast.data.shape == slow.data.shape
    differing = [c for j, c in enumerate(slow.columns)
                 if fast.data[:, j].tobytes() != slow.data[:, j].tobytes()]
    assert differing == []
    assert fast.event_records == slow.event_records
    assert fast.info["can"] == slow.info["can"]


def test_the_run_used_the_ecu(pairs: dict[str, tuple[SimResult, ...]]) -> None:
    fast = pairs["ams"][1]
    rx = fast.info["can"]["rx"]["ECU_Command"]
    tx = fast.info["can"]["tx"]
    n_ecu = round(DURATION_S / 0.005)
    assert rx["received"] == rx["accepted"] == n_ecu
    assert tx["HIL_Engine1"]["sent"] == n_ecu  # 5 ms, from t = 0
    assert tx["HIL_Engine2"]["sent"] == n_ecu // 2  # 10 ms, from t = 2.5 ms
    assert fast.events == ["first valid ECU command at t = 0.0000 s"]
    # ECU_Diag at t = 0, 0.1, ..., 1.2 s, no code set: the columns 0 from the first frame
    assert fast.info["can"]["rx"]["ECU_Diag"] == {"received": 13, "accepted": 13,
                                                  "bad_length": 0}
    assert fast.info["can"]["dtcs_set"] == {}
    assert (fast["dtc_P0107"][1:] == 0.0).all()
    assert np.isnan(pairs["ams-nodiag"][1]["dtc_P0107"]).all()  # no ECU_Diag: never said


def test_bus_log_is_the_same(pairs: dict[str, tuple[SimResult, ...]],
                             tmp_path_factory: pytest.TempPathFactory) -> None:
    logs = tmp_path_factory.getbasetemp() / "buslogs0"
    python_lines = (logs / "python.asc").read_text().splitlines()
    fused_lines = (logs / "fused.asc").read_text().splitlines()
    # the header carries the wall-clock date of the writer
    assert [s for s in fused_lines if not s.startswith("date")] == [
        s for s in python_lines if not s.startswith("date")]
    n_frames = sum(1 for s in fused_lines if " Rx " in s or " Tx " in s)
    assert n_frames > 500
    assert sum(1 for s in fused_lines if " 202 " in s) == 13  # ECU_Diag (0x202)


def test_scenario_actuator_inputs_take_the_python_path(cfg: Config, tmp_path: Path) -> None:
    path = tmp_path / "iac_step.yaml"
    path.write_text("duration_s: 0.02\ninitial: steady\ninputs:\n  throttle_deg: 5.0\n"
                    "  iac_pct: [[0.0, 30.0], [0.01, 40.0]]\n")
    r = simulate(cfg, load_scenario(str(path)), ecu="ams")
    assert r.info["lockstep_path"] == "the scenario drives actuators directly"


def test_one_frame_per_drain_takes_the_python_path() -> None:
    # the command and ECU_Diag arrive in the same ECU step: the fused loop reads both
    cfg = load_config(overrides=["io.max_rx_frames_per_tick=1"])
    r = simulate(cfg, load_scenario("paper_tipin"), ecu="ams", duration_s=0.05)
    assert r.info["lockstep_path"] == ("io.max_rx_frames_per_tick < 2 (the command and ECU_Diag "
                                       "arrive in one step)")
