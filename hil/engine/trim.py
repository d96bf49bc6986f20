"""Steady-state trim: set every state and fill every delay line to the equilibrium of constant inputs.

This is the paper's ``load initcond``. At a steady state every delayed value equals its current
value, so the plant reduces to two algebraic balances in (speed, MAP):

- manifold: ``mdot_ai + mdot_egri = mdot_port`` (dPman/dt = 0), monotone in MAP at a given speed,
  solved by bisection; the EGR fraction is iterated to its balance ``x = egri/(ai + egri)``;
- crankshaft: ``T_ind = T_fp + T_load``, solved for the speed by a scan for the highest stable
  crossing (net torque falling through zero) followed by bisection.

The njit functions return codes; :func:`trim` and :func:`trim_at_speed` raise
:class:`hil.errors.ModelError` naming the inputs when no steady state exists.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine import layout as lay
from hil.engine.delay import ring_fill
from hil.engine.flows import air_in_tab, exhaust_tab, orifice_tab, port_flow_tab
from hil.engine.fuel import gamma_fast_before_ivc, injection_tab
from hil.engine.kernel import (
    AF_NO_FUEL,
    H_AF,
    H_AO,
    H_FI,
    H_FI_AFTER_IVC,
    H_FI_BEFORE_IVC,
    H_MAP,
    N_H,
    X_EGR_FRACTION,
    X_FUEL_SLOW_KG_S,
    X_MAP_KPA,
    X_RING,
    X_SPEED_RAD_S,
    X_STALLED,
    X_TIME_S,
    EngineState,
)
from hil.engine.params import EngineParams
from hil.engine.torque import friction_tab, indicated_tab, mbt_tab
from hil.errors import ModelError

TRIM_OK = 0
TRIM_NO_MANIFOLD_BALANCE = 1  # no MAP below ambient balances the air flows
TRIM_NO_TORQUE_BALANCE = 2  # no speed in the search range balances the torques
TRIM_NAMES = ("ok", "no manifold pressure balances the air flows",
              "no speed balances the torques (the engine cannot hold this load)")

#: speed search range of the trim, rad/s (about 190 to 10 500 rpm)
TRIM_SPEED_MIN_RAD_S = 20.0
TRIM_SPEED_MAX_RAD_S = 1100.0
_SCAN_POINTS = 109
_BISECT_ITERS = 60
#: bracket width of the sign-only MAP solve, kPa (some ten thousand ulps of an atmosphere)
_MAP_BRACKET = 1e-10
#: below this net torque the sign-only solve defers to the exact bisection, N m (about a
#: thousand times the most the narrow MAP bracket can move the torque)
_SIGN_MARGIN_NM = 1e-6
#: a bound on the net torque's slope in MAP, N m/kPa: a thousand times the steepest the engine
#: models show (about 3 N m/kPa at WOT for the shipped 3.8 L V6; ``test_trim_search.py``
#: measures it), so that a torque beyond it times the MAP bracket has its sign for sure
_TORQUE_SLOPE_BOUND = _SIGN_MARGIN_NM / _MAP_BRACKET
#: the first sign solve's first look at the torque is when the MAP bracket could accept one
#: this large, N m (later ones start from half the torque of the point before)
_TORQUE_LOOK_NM = 200.0
#: relative rounding bound of the manifold balance: a balance beyond this fraction of the flows'
#: scale has its sign in any rounding (the balance's own error is some 1e-15 of it)
_FLOW_ROUNDING = 1e-12


# Compile time: each njit function here is compiled once and calls the next one (LLVM re-optimises
# a callee inside every caller), so the two small steps of the chain (_map_at, _net_torque) are
# inlined into their callers by Numba instead of being functions of their own.
@njit(cache=True)
def _steady_point(
    p: EngineParams, u: np.ndarray, w: float, pman: float, x_egr: float
) -> tuple[float, float, float, float, float, float]:
    """Balances at (w, Pman, x_egr) with every delayed value equal to its current one.

    :return: (manifold imbalance kg/s, net torque N m, ai, egri, port air, injected fuel).
    """
    # the kernel's own *_tab cores (one compiled copy each, shared with step and evaluate)
    tab = p.tables
    pamb = u[lay.U_PAMB_KPA]
    tamb = u[lay.U_TAMB_K]
    m_thr, m_iac, m_leak = air_in_tab(
        tab, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, u[lay.U_THROTTLE_DEG], u[lay.U_IAC_FLOW_STD_KG_S],
        p.leak_area_m2 + u[lay.U_LEAK_AREA_M2], pamb, tamb, pman,
    )
    m_ai = m_thr + m_iac + m_leak
    m_port, _ = port_flow_tab(
        tab, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k, w, pman
    )
    m_ao = (1.0 - x_egr) * m_port
    m_fi, _ = injection_tab(
        tab, p.inj_inv_at, p.inj_inv_n, p.ncyl, w, m_ao, u[lay.U_IDEAL_AF],
        u[lay.U_FUEL_PER_PULSE_KG], u[lay.U_PW_S],
    )
    pexh, texh = exhaust_tab(
        tab, p.texh_at, p.texh_nx, p.texh_ny, p.k_exh_kpa_s2_kg2, p.texh_ref_k, w, pman,
        m_port + m_fi, pamb,
    )
    m_egri = orifice_tab(
        tab, p.pri_at, p.pri_n, p.r_j_kg_k, p.psi_choked, u[lay.U_EGR_CDA_M2], pexh, texh, pman
    )
    af = min(m_ao / m_fi, AF_NO_FUEL) if m_fi > 1e-12 else AF_NO_FUEL
    if u[lay.U_SPARK_MBT] > 0.0:
        spark = mbt_tab(
            tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, w, pman, x_egr
        )
    else:
        spark = u[lay.U_SPARK_DEG]
    t_ind, _, _ = indicated_tab(
        tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, p.etaf_at, p.etaf_nx,
        p.etaf_ny, p.afi_at, p.afi_n, p.si_at, p.si_n, p.qlhv_j_kg, p.af_stoich,
        w, pman, m_ao, af, spark, x_egr,
    )
    t_net = t_ind - friction_tab(tab, p.tfp_at, p.tfp_nx, p.tfp_ny, w, pman) - u[lay.U_LOAD_TORQUE_NM]
    return m_ai + m_egri - m_port, t_net, m_ai, m_egri, m_ao, m_fi


@njit(cache=True, inline="always")
def _map_at(p: EngineParams, u: np.ndarray, w: float, x_egr: float) -> float:
    """MAP balancing the manifold at speed ``w`` and EGR fraction ``x_egr``; NaN if none."""
    lo = p.min_map_kpa
    hi = u[lay.U_PAMB_KPA]
    if _steady_point(p, u, w, hi, x_egr)[0] > 0.0 or _steady_point(p, u, w, lo, x_egr)[0] < 0.0:
        return math.nan
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        if _steady_point(p, u, w, mid, x_egr)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _manifold_balance(p: EngineParams, u: np.ndarray, w: float) -> tuple[float, float]:
    """(MAP, x_egr) of the manifold balance at speed ``w``, iterating the EGR fraction."""
    x_egr = 0.0
    pman = _map_at(p, u, w, x_egr)
    if u[lay.U_EGR_CDA_M2] <= 0.0 or not math.isfinite(pman):
        return pman, x_egr
    for _ in range(100):
        r = _steady_point(p, u, w, pman, x_egr)
        x_new = r[3] / (r[2] + r[3])
        pman = _map_at(p, u, w, x_new)
        if not math.isfinite(pman):
            return pman, x_new
        if abs(x_new - x_egr) < 1e-13:
            return pman, x_new
        x_egr = x_new
    return pman, x_egr


@njit(cache=True, inline="always")
def _net_torque(p: EngineParams, u: np.ndarray, w: float) -> float:
    pman, x_egr = _manifold_balance(p, u, w)
    if not math.isfinite(pman):
        return math.nan
    return _steady_point(p, u, w, pman, x_egr)[1]


@njit(cache=True)
def _balance_no_egr(p: EngineParams, u: np.ndarray, w: float, pman: float) -> float:
    """``_steady_point(p, u, w, pman, 0.0)[0]`` when ``u`` has no EGR (area 0), bit for bit: the
    manifold imbalance from the air flows alone (the EGR flow is a zero there), a fifth of the
    cost of the whole steady point."""
    m_thr, m_iac, m_leak = air_in_tab(
        p.tables, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, u[lay.U_THROTTLE_DEG], u[lay.U_IAC_FLOW_STD_KG_S],
        p.leak_area_m2 + u[lay.U_LEAK_AREA_M2], u[lay.U_PAMB_KPA], u[lay.U_TAMB_K], pman,
    )
    m_port, _ = port_flow_tab(
        p.tables, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k, w, pman
    )
    return m_thr + m_iac + m_leak - m_port


@njit(cache=True)
def _net_torque_sign(p: EngineParams, u: np.ndarray, w: float, look_nm: float) -> float:
    """A net torque at speed ``w`` with the sign of :func:`_net_torque`'s (NaN where it is NaN),
    cheaper: the search for the trim speed only looks at signs.

    Without EGR the MAP balance is solved by the Illinois method (a regula falsi that halves
    the stale end's value) on the air flows alone (:func:`_balance_no_egr`). The bisection's
    MAP lies in every bracket it keeps, so the torque at the newest point is within
    :data:`_TORQUE_SLOPE_BOUND` times the bracket's width of the torque there: once it is
    farther than that from zero, its sign is the one the bisection's MAP gives. The torque is
    looked at when the bracket is narrow enough for ``look_nm`` (the search passes half the
    torque of its previous point: the torque changes little from one to the next), then again
    when it is narrow enough for half the torque seen. When the bracket is down to
    :data:`_MAP_BRACKET` without a verdict, the torque at the bisection's own MAP decides
    (:func:`_map_bisection`, which knows the bisection's steps outside the brackets seen). So
    every decision of the search, and the trimmed state, is bit for bit the plain bisection's
    (``tests/engine/test_trim_search.py`` checks it against the plain search). With EGR the
    fraction's fixed point needs the exact MAP: the exact torque then.
    """
    if u[lay.U_EGR_CDA_M2] != 0.0:
        return _net_torque(p, u, w)
    lo0 = lo = p.min_map_kpa
    hi0 = hi = u[lay.U_PAMB_KPA]
    f_hi = _balance_no_egr(p, u, w, hi)
    f_lo = f_lo0 = _balance_no_egr(p, u, w, lo)
    if f_hi > 0.0 or f_lo < 0.0:  # the bisection's own test for "no balance"
        return math.nan
    # a balance beyond this has its sign whatever the rounding (the flows' scale times 1e-12)
    margin = _FLOW_ROUNDING * (f_lo - f_hi)
    # the highest MAP seen with a balance > margin, the lowest with one < -margin: the balance
    # falls with MAP, so every MAP below (above) has a positive (negative) one
    sure_pos = lo if f_lo > margin else -math.inf
    sure_neg = hi if f_hi < -margin else math.inf
    side = 0  # the end kept twice in a row (-1 low, 1 high): its value is halved
    for _ in range(_BISECT_ITERS):
        if hi - lo <= _MAP_BRACKET:
            break
        # regula falsi between (lo, f_lo >= 0) and (hi, f_hi <= 0), bisection where it is stuck
        mid = lo + (hi - lo) * f_lo / (f_lo - f_hi) if f_lo > f_hi else 0.5 * (lo + hi)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f_mid = _balance_no_egr(p, u, w, mid)
        if f_mid > 0.0:
            lo, f_lo = mid, f_mid
            if side == -1:
                f_hi *= 0.5
            side = -1
            if f_mid > margin:
                sure_pos = mid
        else:
            hi, f_hi = mid, f_mid
            if side == 1:
                f_lo *= 0.5
            side = 1
            if f_mid < -margin:
                sure_neg = mid
        bound_nm = _TORQUE_SLOPE_BOUND * (hi - lo)
        if bound_nm < look_nm:  # a torque about the size expected would pass: look
            t = _steady_point(p, u, w, mid, 0.0)[1]
            if abs(t) > bound_nm:
                return t
            look_nm = 0.5 * abs(t)  # nearly the same torque passes once the bracket allows it
    if hi - lo <= _MAP_BRACKET:  # (always so; a wider one would void the bound)
        t = _steady_point(p, u, w, 0.5 * (lo + hi), 0.0)[1]
        if abs(t) > _TORQUE_SLOPE_BOUND * (hi - lo):
            return t
    pman = _map_bisection(p, u, w, lo0, hi0, f_lo0, sure_pos, sure_neg)
    return _steady_point(p, u, w, pman, 0.0)[1]


@njit(cache=True)
def _map_bisection(p: EngineParams, u: np.ndarray, w: float, lo: float, hi: float,
                   f_lo: float, sure_pos: float, sure_neg: float) -> float:
    """``_map_at``'s bisection without EGR, bit for bit, evaluating only the steps between
    ``sure_pos`` and ``sure_neg`` (MAPs whose balance is known to be positive / negative, so every
    MAP below / above them is too); ``f_lo`` is the balance at the start's ``lo``."""
    lo0 = lo
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        # one ulp apart: the rest would evaluate an end of known sign again and change nothing
        # (the start's hi has a balance <= 0; its lo one >= 0, and 0 would move hi)
        if mid == hi or (mid == lo and (lo != lo0 or f_lo > 0.0)):
            break
        if mid <= sure_pos:
            lo = mid
        elif mid >= sure_neg:
            hi = mid
        elif _balance_no_egr(p, u, w, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _set_steady(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float, w: float) -> int:
    """Set the states and fill the delay lines for the steady state at speed ``w``."""
    pman, x_egr = _manifold_balance(p, u, w)
    if not math.isfinite(pman):
        return TRIM_NO_MANIFOLD_BALANCE
    r = _steady_point(p, u, w, pman, x_egr)
    m_ao = r[4]
    m_fi, pw_s = injection_tab(
        p.tables, p.inj_inv_at, p.inj_inv_n, p.ncyl, w, m_ao, u[lay.U_IDEAL_AF],
        u[lay.U_FUEL_PER_PULSE_KG], u[lay.U_PW_S],
    )
    gamma = gamma_fast_before_ivc(pw_s, w, u[lay.U_SOI_IVC_DEG])
    st.x[X_SPEED_RAD_S] = w
    st.x[X_MAP_KPA] = pman
    st.x[X_EGR_FRACTION] = x_egr
    st.x[X_FUEL_SLOW_KG_S] = (1.0 - p.eps_fast) * m_fi
    st.x[X_STALLED] = 0.0
    row = np.empty(N_H)
    row[H_FI_BEFORE_IVC] = m_fi * gamma
    row[H_FI_AFTER_IVC] = m_fi * (1.0 - gamma)
    row[H_FI] = m_fi
    row[H_AO] = m_ao
    row[H_AF] = min(m_ao / m_fi, AF_NO_FUEL) if m_fi > 1e-12 else AF_NO_FUEL
    row[H_MAP] = pman
    # the newest sample sits one step before now: the next step writes "now"
    ring_fill(st.hist, st.x, X_RING, st.x[X_TIME_S] - dt_s, dt_s, row)
    return TRIM_OK


@njit(cache=True, inline="always")
def _look_after(g: float) -> float:
    """The first look of the next sign solve: half this torque (the first guess without one)."""
    return 0.5 * abs(g) if math.isfinite(g) and g != 0.0 else _TORQUE_LOOK_NM


@njit(cache=True)
def trim_nb(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float) -> int:
    """njit trim to the steady state of constant inputs ``u``; returns a ``TRIM_*`` code."""
    n = _SCAN_POINTS
    dw = (TRIM_SPEED_MAX_RAD_S - TRIM_SPEED_MIN_RAD_S) / (n - 1)
    g_hi = _net_torque_sign(p, u, TRIM_SPEED_MAX_RAD_S, _TORQUE_LOOK_NM)
    look = _look_after(g_hi)
    w_lo = -1.0
    # scan downwards: the first (highest) crossing from + (below) to - (above) is stable
    for k in range(n - 2, -1, -1):
        w = TRIM_SPEED_MIN_RAD_S + k * dw
        g = _net_torque_sign(p, u, w, look)
        look = _look_after(g)
        if g > 0.0 and g_hi <= 0.0:
            w_lo = w
            break
        g_hi = g
    if w_lo < 0.0:
        return TRIM_NO_TORQUE_BALANCE
    lo = w_lo
    hi = w_lo + dw
    moved_lo = moved_hi = False  # an end set by the loop (its sign there known exactly)
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        # one ulp apart: the rest of the iterations would evaluate the same end again and
        # change nothing (an end still where it started is evaluated, as the loop always did)
        if (mid == lo and moved_lo) or (mid == hi and moved_hi):
            break
        g = _net_torque_sign(p, u, mid, look)
        look = _look_after(g)
        if g > 0.0:
            lo = mid
            moved_lo = True
        else:
            hi = mid
            moved_hi = True
    return _set_steady(st, p, u, dt_s, 0.5 * (lo + hi))


@njit(cache=True)
def trim_at_speed_nb(
    st: EngineState, p: EngineParams, u: np.ndarray, speed_rad_s: float, dt_s: float
) -> int:
    """njit trim of the manifold, fuel and delay lines at a fixed speed (torque not balanced)."""
    return _set_steady(st, p, u, dt_s, speed_rad_s)


def _describe(u: np.ndarray) -> str:
    return ", ".join(f"{name}={float(v):.6g}" for name, v in zip(lay.U_NAMES, u, strict=True))


def trim(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float) -> int:
    """Trim ``st`` to the steady state of the constant inputs ``u`` (speed, MAP, film, EGR, delays).

    :return: ``layout.STATUS_OK``.
    :raises ModelError: if no steady state exists (e.g. a load the engine cannot hold), naming
        the inputs.
    """
    code = trim_nb(st, p, np.ascontiguousarray(u, dtype=np.float64), float(dt_s))
    if code != TRIM_OK:
        raise ModelError(f"trim: {TRIM_NAMES[code]} in {TRIM_SPEED_MIN_RAD_S:g}-"
                         f"{TRIM_SPEED_MAX_RAD_S:g} rad/s for inputs {_describe(u)}")
    return lay.STATUS_OK


def trim_at_speed(
    st: EngineState, p: EngineParams, u: np.ndarray, speed_rad_s: float, dt_s: float = 5e-4
) -> int:
    """Trim ``st`` at the fixed speed ``speed_rad_s`` (for WOT and part-load tables).

    :raises ModelError: if no manifold pressure balances the flows at that speed.
    """
    if not speed_rad_s > 0.0:
        raise ModelError(f"trim_at_speed: speed_rad_s must be > 0, got {speed_rad_s!r}")
    code = trim_at_speed_nb(
        st, p, np.ascontiguousarray(u, dtype=np.float64), float(speed_rad_s), float(dt_s)
    )
    if code != TRIM_OK:
        raise ModelError(f"trim_at_speed: {TRIM_NAMES[code]} at {speed_rad_s:g} rad/s for "
                         f"inputs {_describe(u)}")
    return lay.STATUS_OK


__all__ = [
    "TRIM_NAMES",
    "TRIM_NO_MANIFOLD_BALANCE",
    "TRIM_NO_TORQUE_BALANCE",
    "TRIM_OK",
    "trim",
    "trim_at_speed",
    "trim_at_speed_nb",
    "trim_nb",
]
