"""The reference ECU's diagnosis in lockstep with the plant (issue 10's acceptance): each sensor
fault sets its own DTC within the debounce and the engine runs on in limp home; the MAP short of
the YAML example; no DTC in a fault-free drive.

The faults are the scenario's (``simulate(..., faults=...)``, the YAML ``faults:`` list), so the
ECU sees them only through the frames, decoded as a real ECU would; the DTCs are read from the log
columns the target decodes from ``ECU_Diag``. Each run is short (0.6 s, the fault at 0.2 s) and
all share the compiled kernels of the session.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml

from hil.can.dtc import DTC_COLUMNS
from hil.config import Config
from hil.config.loader import read_yaml
from hil.resources import scenario_path
from hil.runner.offline import simulate
from hil.runner.recorder import SimResult
from hil.scenario import load_scenario, parse_scenario

AT_S = 0.2
END_S = 0.6
#: the code's debounce (ecu.diagnosis.debounce_s), plus one HIL_Engine2 period (10 ms: the slow
#: sensors' frame may go out just before the fault) and one ECU step (5 ms)
DEBOUNCE_S = 0.1
LATE_S = 0.010 + 0.005

# (sensor, kind, the code it must set); open circuit: MAP, baro, MAF, TPS, EGO have a pull-down,
# the NTC inputs a pull-up (docs/faults.md)
MATRIX = [
    ("map", "short_to_ground", "P0107"), ("map", "open_circuit", "P0107"),
    ("map", "short_to_supply", "P0108"),
    ("baro", "short_to_ground", "P2228"), ("baro", "open_circuit", "P2228"),
    ("baro", "short_to_supply", "P2229"),
    ("maf", "short_to_ground", "P0102"), ("maf", "open_circuit", "P0102"),
    ("maf", "short_to_supply", "P0103"),
    ("tps", "short_to_ground", "P0122"), ("tps", "open_circuit", "P0122"),
    ("tps", "short_to_supply", "P0123"),
    ("ego", "short_to_ground", "P0131"), ("ego", "open_circuit", "P0131"),
    ("ego", "short_to_supply", "P0132"),
    ("coolant", "short_to_ground", "P0117"), ("coolant", "open_circuit", "P0118"),
    ("coolant", "short_to_supply", "P0118"),
    ("manifold_air", "short_to_ground", "P0112"), ("manifold_air", "open_circuit", "P0113"),
    ("manifold_air", "short_to_supply", "P0113"),
    ("ambient", "short_to_ground", "P0072"), ("ambient", "open_circuit", "P0073"),
    ("ambient", "short_to_supply", "P0073"),
]


@pytest.fixture(scope="module")
def part_load() -> Any:
    return load_scenario("part_load")


def _run(cfg: Config, scenario: Any, faults: list[dict[str, Any]], *, ecu: str = "ams",
         duration_s: float = END_S) -> SimResult:
    return simulate(cfg, scenario, ecu=ecu, seed=0, duration_s=duration_s, faults=faults)


def _set_times(r: SimResult) -> dict[str, float]:
    """``{code: first time its log column is 1}``."""
    t = r["time_s"]
    out = {}
    for col in DTC_COLUMNS:
        on = np.flatnonzero(r[col] > 0.5)
        if on.size:
            out[col.removeprefix("dtc_")] = float(t[on[0]])
    return out


def _running(r: SimResult) -> None:
    """No stall, the speed held, the port A/F of the last 0.2 s burnable (limp home works)."""
    assert not [e for e in r.event_records if e["kind"] == "engine_stalled"], r.events
    t, rpm = r["time_s"], r["speed_rad_s"] * 30.0 / np.pi
    last = t > t[-1] - 0.2
    assert rpm[last].min() > 2000.0, rpm[last].min()  # part load holds ~2500 rpm
    af = r["af_port"][last]
    assert 12.0 <= af.min() and af.max() <= 17.0, (af.min(), af.max())


@pytest.mark.parametrize(("sensor", "kind", "code"), MATRIX,
                         ids=[f"{s}-{k}" for s, k, _ in MATRIX])
def test_sensor_fault_sets_its_code_and_the_engine_runs_on(
        cfg: Config, part_load: Any, sensor: str, kind: str, code: str) -> None:
    r = _run(cfg, part_load, [{"at_s": AT_S, "target": f"sensors.{sensor}", "kind": kind}])
    set_at = _set_times(r)
    assert list(set_at) == [code], set_at  # its own code only, and not before the fault
    assert AT_S + DEBOUNCE_S - 1e-9 <= set_at[code] <= AT_S + DEBOUNCE_S + LATE_S, set_at
    # the event is stamped at the command service, the log row one record period (1 ms) later
    assert r.info["can"]["dtcs_set"] == {code: pytest.approx(set_at[code], abs=1.1e-3)}
    assert any(e["kind"] == "dtc_set" and e["code"] == code for e in r.event_records)
    _running(r)


def test_speed_signal_lost_sets_p0335(cfg: Config, part_load: Any) -> None:
    # without a crank signal the ECU cannot time fuel or spark (it cuts fuel): the engine stops,
    # as a real one does; there is no limp home for this code
    r = _run(cfg, part_load, [{"at_s": AT_S, "target": "sensors.speed", "kind": "lost"}])
    set_at = _set_times(r)
    assert "P0335" in set_at and AT_S + DEBOUNCE_S - 1e-9 <= set_at["P0335"] <= AT_S + 0.12
    assert not set(set_at) - {"P0335", "P0336"}, set_at


def test_erratic_speed_sets_p0336_and_the_engine_runs_on(cfg: Config, part_load: Any) -> None:
    r = _run(cfg, part_load, [{"at_s": AT_S, "target": "sensors.speed", "kind": "erratic",
                               "sigma_rpm": 800, "probability": 0.5}])
    set_at = _set_times(r)
    assert list(set_at) == ["P0336"], set_at
    # a jump is remembered 0.2 s, so the condition holds from the first jump on
    assert AT_S + DEBOUNCE_S - 1e-9 <= set_at["P0336"] <= AT_S + DEBOUNCE_S + 0.05, set_at
    assert not [e for e in r.event_records if e["kind"] == "engine_stalled"]


YAML_FAULTS = "faults: [{at_s: 1.5, until_s: 3.0, target: sensors.map, kind: short_to_ground}]"


@pytest.fixture(scope="module")
def map_short(cfg: Config) -> SimResult:
    """The issue's YAML example in the shipped part-load scenario, run for 4.2 s."""
    tree = read_yaml(scenario_path("part_load"), "scenario")
    scenario = parse_scenario({**tree, "duration_s": 4.2, **yaml.safe_load(YAML_FAULTS)})
    return simulate(cfg, scenario, ecu="ams", seed=0)


def test_yaml_map_short_sets_p0107_within_half_a_second(map_short: SimResult) -> None:
    set_at = _set_times(map_short)
    assert list(set_at) == ["P0107"], set_at
    assert 1.5 < set_at["P0107"] <= 2.0


def test_yaml_map_short_engine_keeps_running_lean_limits(map_short: SimResult) -> None:
    t, af = map_short["time_s"], map_short["af_port"]
    window = (t >= 2.5) & (t < 3.0)
    assert 12.0 <= af[window].min() and af[window].max() <= 17.0
    assert not [e for e in map_short.event_records if e["kind"] == "engine_stalled"]


def test_yaml_map_short_code_stays_while_the_fault_does(map_short: SimResult) -> None:
    t, on = map_short["time_s"], map_short["dtc_P0107"]
    set_at = _set_times(map_short)["P0107"]
    assert (on[(t >= set_at) & (t < 3.0)] == 1.0).all()
    # healed heal_s (1 s) after the fault ended, with the next diagnosis frame
    cleared = [e["t_s"] for e in map_short.event_records if e["kind"] == "dtc_cleared"]
    assert cleared == [pytest.approx(3.0 + 1.0, abs=0.011)], cleared


@pytest.mark.slow
def test_fault_free_drive_sets_no_dtc(cfg: Config) -> None:
    """The false-positive check: the 30 s drive trace twice over (it loops), 60 s, no code
    (~12 s of the suite: the one long run of this file)."""
    r = simulate(cfg, load_scenario("drive_trace"), ecu="ams", seed=0, duration_s=60.0)
    assert _set_times(r) == {}
    assert r.info["can"]["dtcs_set"] == {}
    assert r.info["can"]["rx"]["ECU_Diag"]["accepted"] >= 600  # 100 ms for 60 s: it was sent


def test_one_code_per_frame_still_sends_ecu_diag(part_load: Any, tmp_path: Any) -> None:
    """``ecu.diagnosis.mil_codes: 1``: the frame's other code slots read 0 (no code)."""
    from hil.config import load_config

    layer = tmp_path / "one_code.yaml"
    layer.write_text("ecu:\n  diagnosis:\n    mil_codes: 1\n")
    cfg1 = load_config([layer])
    r = _run(cfg1, part_load, [{"at_s": AT_S, "target": "sensors.map", "kind": "short_to_ground"}])
    assert list(_set_times(r)) == ["P0107"]
    assert r.info["can"]["rx"]["ECU_Diag"]["accepted"] > 0
