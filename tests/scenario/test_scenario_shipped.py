"""The scenarios shipped in configs/scenarios/ say what their descriptions promise."""

from __future__ import annotations

import numpy as np
import pytest

from hil.resources import resource_path
from hil.scenario import load_scenario

SHIPPED = sorted(p.stem for p in resource_path("configs/scenarios").glob("*.yaml"))


def test_the_expected_set_is_shipped() -> None:
    assert SHIPPED == ["altitude", "drive_trace", "idle", "idle_load_step", "paper_tipin",
                       "part_load", "wot_pull"]


@pytest.mark.parametrize("name", SHIPPED)
def test_each_has_a_description_and_starts_steady(name: str) -> None:
    scn = load_scenario(name)
    assert len(scn.description) > 40
    assert scn.initial.mode == "steady"
    assert scn.source.endswith(f"configs/scenarios/{name}.yaml")


def test_paper_tipin_is_fig_13() -> None:
    scn = load_scenario("paper_tipin")
    assert scn.duration_s == 3.0 and scn.loop is False
    thr = scn.inputs["throttle_deg"]
    np.testing.assert_array_equal(thr.t_s, [0.0, 1.0, 1.016667, 2.0, 2.016667])
    np.testing.assert_array_equal(thr.values, [5.0, 5.0, 20.0, 20.0, 5.0])
    # 900 deg/s ramps, within the 1e-6 s rounding of the breakpoints
    rate = np.diff(thr.values)[[1, 3]] / np.diff(thr.t_s)[[1, 3]]
    np.testing.assert_allclose(np.abs(rate), 900.0, rtol=1e-4)
    assert scn.inputs["load_torque_nm"].is_constant and scn.value_at("load_torque_nm", 2.0) == 0


def test_load_cases() -> None:
    step = load_scenario("idle_load_step")
    assert step.duration_s == 12.0 and step.value_at("throttle_deg", 6.0) == 0.0
    assert step.value_at("load_torque_nm", 4.999) == 0.0
    assert step.value_at("load_torque_nm", 5.0) == 20.0
    part = load_scenario("part_load")
    assert (part.value_at("throttle_deg", 3.0), part.value_at("load_torque_nm", 3.0)) == (10.0, 56.6)
    wot = load_scenario("wot_pull")
    np.testing.assert_allclose(wot.inputs["load_torque_nm"].sample([1.0, 6.0, 11.0]),
                               [200.0, 240.0, 280.0], rtol=0, atol=1e-12)
    alt = load_scenario("altitude")
    assert alt.value_at("ambient_pressure_kpa", 0.0) == 101.3
    assert alt.value_at("ambient_pressure_kpa", 70.0) == 80.0
    assert alt.value_at("ambient_pressure_kpa", 35.0) == pytest.approx(90.65, abs=1e-12)


def test_drive_trace_loops_and_closes_on_itself() -> None:
    scn = load_scenario("drive_trace")
    assert scn.loop is True and scn.duration_s == 30.0
    thr = scn.inputs["throttle_deg"]
    assert thr.t_s.size == 61 and thr.t_s[-1] == 30.0
    # the replay wraps without a jump: the trace ends where it starts
    assert thr.values[0] == thr.values[-1] == 5.0
    assert scn.inputs["load_torque_nm"].values[-1] == scn.inputs["load_torque_nm"].values[0]
    assert float(thr.values.max()) == 25.0
