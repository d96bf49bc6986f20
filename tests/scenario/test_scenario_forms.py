"""Every YAML form of a scenario input reduces to the right breakpoints and values."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from hil.scenario import SCENARIO_INPUTS, Trajectory, load_scenario, parse_scenario

PAPER_T = [0.0, 1.0, 1.016667, 2.0, 2.016667]
PAPER_V = [5.0, 5.0, 20.0, 20.0, 5.0]


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_minimum_form_defaults(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, """
        duration_s: 3.0
        inputs:
          throttle_deg: [[0.0, 5.0], [1.0, 5.0], [1.016667, 20.0], [2.0, 20.0], [2.016667, 5.0]]
    """))
    assert s.duration_s == 3.0
    assert s.initial.mode == "steady" and s.loop is False and s.description == ""
    # load defaults to a constant 0; everything else is "not given"
    assert sorted(s.inputs) == ["load_torque_nm", "throttle_deg"]
    assert s.inputs["load_torque_nm"].at(1.5) == 0.0
    t, v = s.inputs["throttle_deg"].breakpoints()
    assert t.dtype == np.float64 and t.tolist() == PAPER_T and v.tolist() == PAPER_V
    np.testing.assert_allclose(s.inputs["throttle_deg"].sample([-1.0, 0.5, 1.0083335, 1.5, 9.0]),
                               [5.0, 5.0, 12.5, 20.0, 5.0], rtol=0, atol=1e-9)
    assert np.isnan(s.value_at("ambient_pressure_kpa", 1.0))
    assert s.value_at("ambient_pressure_kpa", 1.0, default=101.325) == 101.325


def test_segments_equal_the_points_form(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, """
        duration_s: 3.0
        inputs:
          throttle_deg:
            segments:
              - {hold_s: 1.0, value: 5}
              - {ramp_to: 20, rate_per_s: 900}
              - {until_s: 2.0}
              - {ramp_to: 5, rate_per_s: 900}
    """))
    t, v = s.inputs["throttle_deg"].breakpoints()
    np.testing.assert_allclose(t, PAPER_T, rtol=0, atol=1e-6)  # 15/900 = 0.0166667 s
    np.testing.assert_array_equal(v, PAPER_V)


def test_segments_jump_hold_and_ramp_time(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, """
        duration_s: 5.0
        inputs:
          throttle_deg: 0.0
          load_torque_nm:
            segments:
              - {value: 10}
              - {hold_s: 1.0}
              - {value: 30}          # a jump at 1.0 s
              - {value: 40, hold_s: 1.0}  # a second jump at the same time replaces the first
              - {ramp_to: 0, ramp_s: 2.0}
    """))
    traj = s.inputs["load_torque_nm"]
    t, v = traj.breakpoints()
    assert t.tolist() == [0.0, 1.0, 1.0, 2.0, 4.0]
    assert v.tolist() == [10.0, 10.0, 40.0, 40.0, 0.0]
    assert traj.at(0.999999) == pytest.approx(10.0)
    assert traj.at(1.0) == 40.0  # right-continuous at the jump
    assert traj.at(3.0) == pytest.approx(20.0)
    assert traj.at(100.0) == 0.0


def test_steps_are_right_continuous(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, """
        duration_s: 12.0
        inputs:
          throttle_deg: 0
          load_torque_nm: {steps: [[0.0, 0.0], [5.0, 20.0], [8.0, 5.0]]}
    """))
    traj = s.inputs["load_torque_nm"]
    np.testing.assert_array_equal(
        traj.sample([0.0, 4.999, 5.0, 6.0, 7.9999, 8.0, 50.0]), [0, 0, 20, 20, 20, 5, 5])


def test_csv_trace_relative_to_the_scenario(tmp_path: Path) -> None:
    sub = tmp_path / "traces"
    sub.mkdir()
    (sub / "tr.csv").write_text("# a comment\nt,x,y\n0.0,1.0,9\n\n2.0,3.0,9\n4.0, 2.0 ,9\n")
    s = load_scenario(write(tmp_path, """
        duration_s: 4.0
        inputs:
          throttle_deg: {csv: traces/tr.csv, time_column: t, value_column: x, scale: 2.0,
                         offset: 1.0}
          ambient_temperature_k: {csv: traces/tr.csv, time_column: t, value_column: y,
                                  offset: 291.0}
    """))
    t, v = s.inputs["throttle_deg"].breakpoints()
    assert t.tolist() == [0.0, 2.0, 4.0] and v.tolist() == [3.0, 7.0, 5.0]
    assert s.inputs["ambient_temperature_k"].at(1.0) == 300.0


def test_initial_forms_and_loop(tmp_path: Path) -> None:
    base = {"duration_s": 2.0, "inputs": {"throttle_deg": [[0.0, 0.0], [2.0, 10.0]]}}
    s = parse_scenario({**base, "initial": {"speed_rpm": 1500, "map_kpa": 30.5}, "loop": True})
    assert (s.initial.mode, s.initial.speed_rpm, s.initial.map_kpa) == ("state", 1500.0, 30.5)
    assert parse_scenario({**base, "initial": "none"}).initial.mode == "none"
    assert parse_scenario({**base, "initial": None}).initial.mode == "none"
    # loop: t mod duration
    assert s.value_at("throttle_deg", 2.5) == pytest.approx(2.5)
    np.testing.assert_allclose(s.sample([0.5, 4.5])[:, 0], [2.5, 2.5], rtol=0, atol=1e-12)


def test_digest_ignores_the_path_and_follows_the_content(tmp_path: Path) -> None:
    text = "duration_s: 1.0\ninputs: {throttle_deg: 5.0}\n"
    a = load_scenario(write(tmp_path, text, "a.yaml"))
    b = load_scenario(write(tmp_path, text, "b.yaml"))
    c = load_scenario(write(tmp_path, text.replace("5.0", "5.5"), "c.yaml"))
    assert a.digest == b.digest and len(a.digest) == 16
    assert c.digest != a.digest


def test_trajectory_arrays_are_read_only() -> None:
    traj = Trajectory.from_points("x", [0.0, 1.0], [1.0, 2.0])
    with pytest.raises(ValueError):
        traj.t_s[0] = 5.0
    with pytest.raises(ValueError, match="times must not decrease"):
        Trajectory.from_points("x", [1.0, 0.0], [1.0, 2.0])


def test_input_catalogue_order_is_the_contract() -> None:
    assert SCENARIO_INPUTS == (
        "throttle_deg", "load_torque_nm", "ambient_pressure_kpa", "ambient_temperature_k",
        "iac_pct", "egr_pct", "spark_adv_deg", "soi_to_ivc_deg", "target_af", "injector_pw_ms",
    )
