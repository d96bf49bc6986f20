"""The njit sampler against the numpy reference (``Scenario.sample``, i.e. ``np.interp``)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.engine import layout
from hil.scenario import (
    SAMPLE_BAD_TIME,
    SAMPLE_OK,
    SCENARIO_INPUTS,
    load_scenario,
    parse_scenario,
    sample_into,
)

SHIPPED = ["paper_tipin", "idle", "idle_load_step", "part_load", "wot_pull", "altitude",
           "drive_trace"]


def _random_scenario(seed: int, loop: bool) -> dict:
    """Many points, jumps (steps) and every input given, from a fixed seed."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.2, 400)).round(6)
    return {
        "duration_s": float(t[-1]) * 0.8,
        "loop": loop,
        "inputs": {
            "throttle_deg": [[float(a), float(b)] for a, b in zip(t, rng.uniform(0, 90, t.size),
                                                                   strict=True)],
            "load_torque_nm": {"steps": [[float(a), float(b)] for a, b in
                                         zip(t[::7], rng.uniform(-50, 300, t[::7].size),
                                             strict=True)]},
            "ambient_pressure_kpa": 95.0,
            "ambient_temperature_k": [[1.0, 280.0]],
            "iac_pct": {"segments": [{"value": 10.0, "hold_s": 0.5}, {"ramp_to": 90.0,
                                                                      "ramp_s": 3.0}]},
            "egr_pct": [[0.0, 0.0], [5.0, 100.0]],
            "spark_adv_deg": {"steps": [[0.0, 10.0], [0.0001, 20.0], [2.0, -5.0]]},
            "soi_to_ivc_deg": 240.0,
            "target_af": [[3.0, 12.5], [4.0, 14.6]],
        },
    }


@pytest.mark.parametrize("loop", [False, True])
def test_sample_into_matches_numpy_reference(loop: bool) -> None:
    scn = parse_scenario(_random_scenario(91519, loop))
    cs = scn.compile()
    rng = np.random.default_rng(7)
    # random times plus every breakpoint exactly (jumps, the ends) and times outside the range
    times = np.concatenate([rng.uniform(-1.0, 2.5 * scn.duration_s, 3000), cs.t_s,
                            cs.t_s + 1e-9, cs.t_s - 1e-9, [0.0, scn.duration_s]])
    ref = scn.sample(times)
    out = np.empty(len(SCENARIO_INPUTS))
    for k, t in enumerate(times):
        assert sample_into(cs.t_s, cs.values, cs.offsets, t, cs.loop_period_s, out) == SAMPLE_OK
        np.testing.assert_allclose(out, ref[k], rtol=1e-12, atol=1e-9, err_msg=f"t={t!r}")
    # injector_pw_ms was not given: NaN, in both
    assert np.isnan(ref[:, -1]).all()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_compile_and_sample(name: str) -> None:
    scn = load_scenario(name)
    cs = scn.compile()
    times = np.linspace(-0.5, 1.5 * scn.duration_s, 1501)
    got = np.array([cs.sample(t) for t in times])
    np.testing.assert_allclose(got, scn.sample(times), rtol=1e-12, atol=1e-12, equal_nan=True)


def test_compiled_layout() -> None:
    cs = load_scenario("altitude").compile()
    for arr, dtype in ((cs.t_s, np.float64), (cs.values, np.float64), (cs.offsets, np.int64),
                       (cs.u_slot, np.int64)):
        assert arr.dtype == dtype and arr.flags.c_contiguous
    assert cs.offsets.shape == (len(SCENARIO_INPUTS) + 1,) and cs.offsets[-1] == cs.t_s.size
    assert cs.given().tolist() == [True, True, True, True] + [False] * 6
    assert cs.loop_period_s == 0.0 and cs.duration_s == 70.0
    assert cs.u_slot[:4].tolist() == [layout.U_THROTTLE_DEG, layout.U_LOAD_TORQUE_NM,
                                      layout.U_PAMB_KPA, layout.U_TAMB_K]
    assert cs.u_slot[SCENARIO_INPUTS.index("target_af")] == layout.U_IDEAL_AF
    assert cs.u_slot[SCENARIO_INPUTS.index("iac_pct")] == -1
    out = cs.sample(35.0)
    np.testing.assert_allclose(out[:4], [15.0, 60.0, 101.3 - 21.3 * 0.5, 298.0 - 13.0 * 0.5],
                               rtol=0, atol=1e-12)


def test_loop_wraps_and_bad_time_gives_nan() -> None:
    cs = load_scenario("drive_trace").compile()
    assert cs.loop_period_s == 30.0
    np.testing.assert_array_equal(cs.sample(3.25 + 60.0), cs.sample(3.25))
    assert cs.sample(3.25)[0] == pytest.approx((13.67 + 18.0) / 2, abs=1e-12)
    out = np.zeros(len(SCENARIO_INPUTS))
    assert cs.sample_into(float("nan"), out) == SAMPLE_BAD_TIME
    assert np.isnan(out).all()
