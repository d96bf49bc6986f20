"""The fused lockstep loop against the Python data path (the reference): every log column, the
events, the CAN counts and the bus log byte-identical (issue 12, item 2).

The fused loop does not run the ECU's on-board diagnosis (nor the ``ECU_Diag`` frame), so these
runs switch it off; with it on (the default) a run takes the Python path and says why."""

from __future__ import annotations

from pathlib import Path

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


@pytest.fixture(scope="module")
def pairs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[SimResult, ...]]:
    """(Python path, fused path) per ECU mode; AMS with bus logs."""
    cfg = load_config(overrides=["ecu.diagnosis.enabled=false"])
    out: dict[str, tuple[SimResult, ...]] = {}
    logs = tmp_path_factory.mktemp("buslogs")
    for ecu in (None, "ams", "speed-density"):
        key = ecu or "plant"
        if ecu == "ams":
            out[key] = (_run(cfg, ecu, False, logs / "python.asc"),
                        _run(cfg, ecu, True, logs / "fused.asc"))
        else:
            out[key] = (_run(cfg, ecu, False), _run(cfg, ecu, True))
    return out


@pytest.mark.parametrize("mode", ["plant", "ams", "speed-density"])
def test_every_log_column_is_byte_identical(pairs: dict[str, tuple[SimResult, ...]],
                                            mode: str) -> None:
    slow, fast = pairs[mode]
    assert fast.info["lockstep_path"] == (None if mode == "plant" else "fused")
    assert slow.info["lockstep_path"] == (None if mode == "plant" else "fused lockstep disabled")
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


def test_scenario_actuator_inputs_take_the_python_path(cfg: Config, tmp_path: Path) -> None:
    path = tmp_path / "iac_step.yaml"
    path.write_text("duration_s: 0.02\ninitial: steady\ninputs:\n  throttle_deg: 5.0\n"
                    "  iac_pct: [[0.0, 30.0], [0.01, 40.0]]\n")
    r = simulate(cfg, load_scenario(str(path)), ecu="ams")
    assert r.info["lockstep_path"] == "the scenario drives actuators directly"


def test_the_diagnosis_takes_the_python_path(cfg: Config) -> None:
    r = simulate(cfg, load_scenario("paper_tipin"), ecu="ams", duration_s=0.05)
    assert r.info["lockstep_path"] == ("the ECU's diagnosis (ecu.diagnosis.enabled, the "
                                       "ECU_Diag frame)")
