"""The fused lockstep loop with the ECU's diagnosis at work, against the Python data path: DTCs that
set and clear (substitutes and limp home feeding the controller), more active codes than
``ECU_Diag`` carries, and a wideband EGO; every log column, the events (order and times), the CAN
counts and the bus log byte-identical.

Faults take the Python path, so the codes here come from a calibration: the tip-in of the paper
example at 1 s drives the throttle and the MAP through narrowed ranges (P0123, P0108, whose MAP
substitute then fuels the engine), and a coolant or ambient range below the plant's temperature
sets P0117 / P0072 from 0.1 s on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from hil.can.signal_map import DEFAULT_MAP
from hil.config import load_config
from hil.runner import fused_lockstep
from hil.runner.offline import simulate
from hil.runner.recorder import SimResult
from hil.scenario import load_scenario

DURATION_S = 1.5
#: P0123 (throttle above 12 deg) and P0108 (MAP above 60 kPa) in the tip-in, P0117 from 0.1 s;
#: a short heal (0.2 s) clears P0108 before the end
DTC_CAL: dict[str, Any] = {"map_kpa": [10.0, 60.0], "throttle_deg": [0.0, 12.0],
                           "coolant_temp_degc": [-40.0, 60.0], "heal_s": 0.2}
#: a fourth code (P0072, ambient): ECU_Diag carries the first three set, the count says four
HIDDEN_CAL: dict[str, Any] = {**DTC_CAL, "ambient_temp_degc": [-40.0, 20.0]}


def _yaml(path: Path, tree: dict[str, Any]) -> str:
    path.write_text(yaml.safe_dump(tree))
    return str(path)


def _pair(paths: list[str], ecu: str, logs: Path | None = None) -> tuple[SimResult, ...]:
    cfg = load_config(paths)
    out = []
    saved = fused_lockstep.ENABLED
    try:
        for fused in (False, True):
            fused_lockstep.ENABLED = fused
            out.append(simulate(cfg, load_scenario("paper_tipin"), ecu=ecu, seed=5,
                                duration_s=DURATION_S,
                                bus_log=None if logs is None else logs / f"{fused}.asc"))
    finally:
        fused_lockstep.ENABLED = saved
    return tuple(out)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[SimResult, ...]]:
    """(Python path, fused path) per case; the hidden-code case with bus logs."""
    tmp = tmp_path_factory.mktemp("fused_diag")
    dtc = _yaml(tmp / "dtc.yaml", {"ecu": {"diagnosis": DTC_CAL}})
    hidden = _yaml(tmp / "hidden.yaml", {"ecu": {"diagnosis": HIDDEN_CAL}})
    smap = yaml.safe_load(yaml.safe_dump(dict(DEFAULT_MAP)))
    smap["sensors"]["ego_lambda"] = {"signal": smap["sensors"].pop("ego_v"), "unit": "lambda"}
    wideband = _yaml(tmp / "wideband.yaml", {"can": {"signal_map": smap},
                                             "ecu": {"ego": {"enabled": True}}})
    (tmp / "logs").mkdir()
    return {"ams": _pair([dtc], "ams"), "speed-density": _pair([dtc], "speed-density"),
            "hidden": _pair([hidden], "ams", tmp / "logs"), "wideband": _pair([wideband], "ams")}


@pytest.mark.parametrize("case", ["ams", "speed-density", "hidden", "wideband"])
def test_every_log_column_and_event_is_identical(runs: dict[str, tuple[SimResult, ...]],
                                                 case: str) -> None:
    slow, fast = runs[case]
    assert (slow.info["lockstep_path"], fast.info["lockstep_path"]) == (
        "fused lockstep disabled", "fused")
    assert fast.columns == slow.columns
    differing = [c for j, c in enumerate(slow.columns)
                 if fast.data[:, j].tobytes() != slow.data[:, j].tobytes()]
    assert differing == []
    assert fast.event_records == slow.event_records
    assert fast.info["can"] == slow.info["can"]


def test_codes_set_and_clear_in_the_fused_run(runs: dict[str, tuple[SimResult, ...]]) -> None:
    fast = runs["ams"][1]
    dtc = [(e["kind"], e["code"]) for e in fast.event_records if e["kind"].startswith("dtc_")]
    # coolant at 0.1 s, then the tip-in's throttle and MAP; the MAP code heals 0.2 s after the
    # MAP fell back (events of one frame in DTC table order, stamped at the command service)
    assert dtc == [("dtc_set", "P0117"), ("dtc_set", "P0123"), ("dtc_set", "P0108"),
                   ("dtc_cleared", "P0108")]
    when = {(e["kind"], e["code"]): e["t_s"] for e in fast.event_records if "code" in e}
    assert when[("dtc_set", "P0117")] == pytest.approx(0.1, abs=1e-9)  # debounce from t = 0
    assert 1.1 <= when[("dtc_set", "P0123")] < when[("dtc_set", "P0108")] < 1.3
    assert fast.info["can"]["dtcs_set"] == {c: pytest.approx(when[("dtc_set", c)])
                                            for c in ("P0117", "P0123", "P0108")}
    t, p0108 = fast["time_s"], fast["dtc_P0108"]
    on = t[p0108 == 1.0]
    assert on[0] > when[("dtc_set", "P0108")] and on[-1] < when[("dtc_cleared", "P0108")] + 2e-3
    # the MAP substitute fuelled the engine through it: still running, burnable
    assert fast["af_port"][t > 1.0].min() > 11.0 and fast["speed_rad_s"].min() > 200.0


def test_more_codes_than_the_frame_carries(runs: dict[str, tuple[SimResult, ...]],
                                           tmp_path_factory: pytest.TempPathFactory) -> None:
    fast = runs["hidden"][1]
    # P0117 and P0072 at 0.1 s, P0123 in the tip-in: the frame is full, P0108 never shows
    assert [e["code"] for e in fast.event_records if e["kind"] == "dtc_set"] == [
        "P0117", "P0072", "P0123"]
    assert (fast["dtc_P0108"][1:] == 0.0).all()
    logs = tmp_path_factory.getbasetemp() / "fused_diag0" / "logs"
    python_lines = (logs / "False.asc").read_text().splitlines()
    fused_lines = (logs / "True.asc").read_text().splitlines()
    assert [s for s in fused_lines if not s.startswith("date")] == [
        s for s in python_lines if not s.startswith("date")]
    # ECU_Diag: DtcCount 4 with MIL and limp home (bits 0-7 = 0xC4) once P0108 sets
    assert any(" 202 " in s and " d 8 C4 " in s for s in fused_lines)


def test_wideband_run_is_fused(runs: dict[str, tuple[SimResult, ...]]) -> None:
    fast = runs["wideband"][1]
    assert "meas_ego_lambda" in fast.columns and "sens_ego_wb_lambda" in fast.columns
    assert fast.info["lockstep_path"] == "fused"
