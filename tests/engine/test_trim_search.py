"""The trim's speed search against the plain search it replaced, bit for bit.

:func:`hil.engine.trim.trim_nb` decides each step of its speed scan and bisection on the sign of
the net torque, and gets that sign from a narrow Illinois solve of the MAP balance where the
torque is clearly away from zero (:func:`hil.engine.trim_sign.net_torque_sign`). The reference
here is the plain search in Python, every MAP by the full 60-step bisection, on the same
compiled balance (:func:`hil.engine.steady_balance.steady_point`): the trimmed state must be the
same to the last bit, and so must the verdict where no steady state exists.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from engine_cases import base_inputs, params

from hil.engine import layout as lay
from hil.engine import steady_balance as sb
from hil.engine import trim as tr
from hil.engine import trim_sign as ts
from hil.engine.model import EngineModel


def _map_ref(p: object, u: np.ndarray, w: float) -> float:
    """The MAP balance by plain bisection (``_map_at`` without EGR), in Python."""
    lo, hi = p.min_map_kpa, float(u[lay.U_PAMB_KPA])  # type: ignore[attr-defined]
    point = sb.steady_point
    if point(p, u, w, hi, 0.0)[0] > 0.0 or point(p, u, w, lo, 0.0)[0] < 0.0:
        return math.nan
    for _ in range(sb.BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        if point(p, u, w, mid, 0.0)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _torque_ref(p: object, u: np.ndarray, w: float) -> float:
    pman = _map_ref(p, u, w)
    return math.nan if not math.isfinite(pman) else sb.steady_point(p, u, w, pman, 0.0)[1]


def _speed_ref(p: object, u: np.ndarray) -> float:
    """The trim speed of the plain scan and bisection (-1: no torque balance), in Python."""
    n = tr._SCAN_POINTS
    dw = (tr.TRIM_SPEED_MAX_RAD_S - tr.TRIM_SPEED_MIN_RAD_S) / (n - 1)
    g_hi = _torque_ref(p, u, tr.TRIM_SPEED_MAX_RAD_S)
    w_lo = -1.0
    for k in range(n - 2, -1, -1):
        w = tr.TRIM_SPEED_MIN_RAD_S + k * dw
        g = _torque_ref(p, u, w)
        if g > 0.0 and g_hi <= 0.0:
            w_lo = w
            break
        g_hi = g
    if w_lo < 0.0:
        return -1.0
    lo, hi = w_lo, w_lo + dw
    for _ in range(sb.BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        if _torque_ref(p, u, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _inputs(**values: float) -> np.ndarray:
    u = base_inputs()
    for name, value in values.items():
        u[lay.U_NAMES.index(name)] = value
    return u


# (label, inputs): idle, part load, WOT, commanded spark and pulse width as the ECU gives them,
# altitude, a leak, and loads the engine cannot hold
CASES = [
    ("idle", _inputs(throttle_deg=0.0)),
    ("5 deg", _inputs(throttle_deg=5.0)),
    ("part load", _inputs(throttle_deg=12.0, load_torque_nm=60.0)),
    ("WOT loaded", _inputs(throttle_deg=80.0, load_torque_nm=200.0)),
    ("ECU commands", _inputs(throttle_deg=8.0, load_torque_nm=30.0, spark_mbt=0.0,
                             spark_cmd_deg=22.0, pw_s=3.1e-3, soi_to_ivc_deg=0.0)),
    ("altitude", _inputs(throttle_deg=20.0, load_torque_nm=40.0, pamb_kpa=80.0, tamb_k=270.0)),
    ("leak", _inputs(throttle_deg=3.0, leak_area_m2=2e-5)),
    ("lean, held", _inputs(throttle_deg=10.0, load_torque_nm=20.0, ideal_af=17.5)),
    ("cannot hold", _inputs(throttle_deg=2.0, load_torque_nm=400.0)),
]


@pytest.mark.parametrize(("label", "u"), CASES, ids=[c[0] for c in CASES])
def test_trim_equals_the_plain_search(label: str, u: np.ndarray) -> None:
    p = params()
    w_ref = _speed_ref(p, u)
    fast = EngineModel(p)
    code = tr.trim_nb(fast.st, p, u, fast.dt_s)
    if w_ref < 0.0:
        assert code == tr.TRIM_NO_TORQUE_BALANCE
        return
    assert code == tr.TRIM_OK
    ref = EngineModel(p)
    assert tr._set_steady(ref.st, p, u, ref.dt_s, w_ref) == tr.TRIM_OK
    assert np.array_equal(fast.st.x, ref.st.x)
    assert np.array_equal(fast.st.hist, ref.st.hist)


@pytest.mark.parametrize("warm", [False, True], ids=["cold", "warm"])
def test_sign_solve_agrees_with_the_bisection_torque(warm: bool) -> None:
    """Across the speed range the cheap torque has the exact one's sign, and is close to it: within
    the slope bound's share of itself (the slope is a thousandth of the bound, at most), or
    within the margin's thousandth where it came from the narrowest bracket; each solve from
    the whole MAP range (cold), or from the bracket the previous speed's MAP suggests (warm)."""
    p = params()
    u = _inputs(throttle_deg=6.0, load_torque_nm=25.0)
    memo = ts.new_memo()
    for w in np.linspace(tr.TRIM_SPEED_MIN_RAD_S, tr.TRIM_SPEED_MAX_RAD_S, 40):
        exact = _torque_ref(p, u, float(w))
        if not warm:
            memo = ts.new_memo()
        cheap = ts.net_torque_sign(p, u, float(w), memo)
        if math.isnan(exact):
            assert math.isnan(cheap)
            continue
        assert (cheap > 0.0) == (exact > 0.0)
        assert abs(cheap - exact) <= 1e-3 * abs(cheap) + ts._SIGN_MARGIN_NM / 1000.0


def test_torque_slope_in_map_far_below_the_bound() -> None:
    """The sign rule assumes the net torque changes by less than ``_TORQUE_SLOPE_BOUND`` / 1000
    N m per kPa of MAP; the steepest slope over speeds, MAPs and loads is well under that."""
    p = params()
    steepest = 0.0
    for u in (c[1] for c in CASES):
        for w in np.linspace(40.0, 1000.0, 13):
            for pman in np.linspace(p.min_map_kpa + 1.0, float(u[lay.U_PAMB_KPA]) - 1.0, 13):
                a = sb.steady_point(p, u, float(w), float(pman) - 0.01, 0.0)[1]
                b = sb.steady_point(p, u, float(w), float(pman) + 0.01, 0.0)[1]
                steepest = max(steepest, abs(b - a) / 0.02)
    assert 0.1 < steepest < ts._TORQUE_SLOPE_BOUND / 1000.0


def test_air_flow_balance_is_the_steady_points_bit_for_bit() -> None:
    """Without EGR the sign solve balances the air flows alone: the same number, to the bit."""
    p = params()
    for u in (c[1] for c in CASES):
        for w in np.linspace(30.0, 1050.0, 9):
            for pman in np.linspace(p.min_map_kpa, float(u[lay.U_PAMB_KPA]), 9):
                full = sb.steady_point(p, u, float(w), float(pman), 0.0)[0]
                assert sb.balance_no_egr(p, u, float(w), float(pman))[0] == full
