"""EngineModel: validation, state guards (non-finite, MAP range, stall), run recording, defaults."""

from __future__ import annotations

import numpy as np
import pytest
from engine_cases import base_inputs, params, tree

from hil.engine import layout as lay
from hil.engine.kernel import X_MAP_KPA, X_SPEED_RAD_S, X_TIME_S, step
from hil.engine.model import EngineModel, default_inputs
from hil.errors import ModelError


def _trimmed(alpha_deg: float = 5.0) -> EngineModel:
    m = EngineModel(params())
    u = base_inputs()
    u[lay.U_THROTTLE_DEG] = alpha_deg
    m.trim(u)
    return m


def test_default_inputs_from_config() -> None:
    u = default_inputs(tree())
    assert u.shape == (lay.N_U,)
    assert u[lay.U_IAC_FLOW_STD_KG_S] == pytest.approx(4.928e-3, rel=1e-12)  # 52 counts
    assert u[lay.U_EGR_CDA_M2] == 0.0
    assert u[lay.U_IDEAL_AF] == 14.6 and u[lay.U_SPARK_MBT] == 1.0
    assert u[lay.U_SOI_IVC_DEG] == 312.0
    assert u[lay.U_PAMB_KPA] == 101.325 and u[lay.U_TAMB_K] == 298.0


def test_constructor_and_run_validation() -> None:
    with pytest.raises(ModelError, match=r"dt_s must be in .* got 0\.1"):
        EngineModel(params(), 0.1)
    m = _trimmed()
    with pytest.raises(ModelError, match=r"u_rows must have shape \(n, 13\), got \(4, 12\)"):
        m.run(np.zeros((4, 12)))
    with pytest.raises(ModelError, match="record_every"):
        m.run(np.tile(m.u, (4, 1)), 0)


def test_run_records_every_nth_step_and_matches_step() -> None:
    a = _trimmed(8.0)
    b = _trimmed(8.0)
    rows = np.tile(a.u, (100, 1))
    rows[20:, lay.U_THROTTLE_DEG] = 12.0
    rec = a.run(rows, 10)
    assert rec.shape == (10, lay.N_Y)
    np.testing.assert_allclose(rec[:, lay.Y_TIME_S], np.arange(1, 11) * 10 * 5e-4, rtol=1e-12)
    for k in range(100):
        b.u[:] = rows[k]
        b.step()
        if (k + 1) % 10 == 0:
            np.testing.assert_array_equal(rec[(k + 1) // 10 - 1], b.y)
    assert a.time_s == pytest.approx(0.05)


def test_nonfinite_input_is_reported_and_not_committed() -> None:
    m = _trimmed()
    x0 = m.st.x.copy()
    m.u[lay.U_THROTTLE_DEG] = np.nan
    y = np.zeros(lay.N_Y)
    assert step(m.st, m.params, m.u, m.dt_s, y) == lay.STATUS_NONFINITE
    np.testing.assert_array_equal(m.st.x[: X_TIME_S + 1], x0[: X_TIME_S + 1])  # states, time
    with pytest.raises(ModelError, match=r"non-finite state at t=0\.000000 s .*map_kpa="):
        m.step()


def test_division_by_zero_gives_a_status_not_an_exception() -> None:
    m = _trimmed()
    x0 = m.st.x.copy()
    m.u[lay.U_TAMB_K] = 0.0  # sqrt(Tstd / 0): the kernels use numpy's error model
    y = np.zeros(lay.N_Y)
    assert step(m.st, m.params, m.u, m.dt_s, y) == lay.STATUS_NONFINITE
    np.testing.assert_array_equal(m.st.x[: X_TIME_S + 1], x0[: X_TIME_S + 1])  # states, time


def test_map_out_of_range_raises_with_values() -> None:
    m = EngineModel(params()._replace(max_map_kpa=100.0))
    u = base_inputs()
    u[lay.U_THROTTLE_DEG] = 82.0
    m.trim_at_speed(100.0, u)
    m.st.x[X_MAP_KPA] = 99.99  # close to the limit; a stalled-speed manifold fills towards ambient
    m.st.x[X_SPEED_RAD_S] = 1.0
    m.u[lay.U_LOAD_TORQUE_NM] = 1000.0
    with pytest.raises(ModelError, match=r"manifold pressure out of range .*\[2, 100\] kPa"):
        m.step(200)


def test_stall_stops_at_zero_and_keeps_going() -> None:
    m = _trimmed()
    m.u[lay.U_LOAD_TORQUE_NM] = 400.0
    m.step(2000)  # 1 s
    assert m.stalled and m.stall_time_s is not None and 0.0 < m.stall_time_s < 1.0
    assert m.y[lay.Y_SPEED_RAD_S] == 0.0 and m.y[lay.Y_STALLED] == 1.0
    assert m.y[lay.Y_TORQUE_IND_NM] == 0.0 and m.y[lay.Y_MDOT_AO_KG_S] == 0.0
    # the manifold fills towards ambient and nothing goes negative or non-finite
    y = m.run(np.tile(m.u, (2000, 1)), 100)
    assert np.all(y[:, lay.Y_SPEED_RAD_S] == 0.0)
    assert np.all(np.isfinite(y))
    assert y[-1, lay.Y_MAP_KPA] == pytest.approx(101.325, abs=0.5)
    # a restart needs speed from outside; without load it then runs up again
    m.u[lay.U_LOAD_TORQUE_NM] = 0.0
    m.st.x[X_SPEED_RAD_S] = 150.0
    m.step(4000)
    assert not m.stalled and m.y[lay.Y_SPEED_RAD_S] > 100.0


def test_reset_and_time() -> None:
    m = _trimmed()
    m.step(10)
    assert m.time_s == pytest.approx(10 * 5e-4)
    m.reset()
    assert m.time_s == 0.0 and not m.stalled
