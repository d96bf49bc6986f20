"""Steady-state trim: set every state and fill every delay line to the equilibrium of constant inputs.

This is the paper's ``load initcond``. At a steady state every delayed value equals its current
value, so the plant reduces to two algebraic balances in (speed, MAP):

- manifold: ``mdot_ai + mdot_egri = mdot_port`` (dPman/dt = 0), monotone in MAP at a given speed,
  solved by bisection; the EGR fraction is iterated to its balance ``x = egri/(ai + egri)``
  (:mod:`hil.engine.steady_balance`);
- crankshaft: ``T_ind = T_fp + T_load``, solved for the speed by a scan for the highest stable
  crossing (net torque falling through zero) followed by bisection, each step on the sign of
  the net torque alone (:mod:`hil.engine.trim_sign`).

The njit functions return codes; :func:`trim` and :func:`trim_at_speed` raise
:class:`hil.errors.ModelError` naming the inputs when no steady state exists.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine import layout as lay
from hil.engine.delay import ring_fill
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
from hil.engine.steady_balance import BISECT_ITERS, manifold_balance, steady_point
from hil.engine.trim_sign import net_torque_sign, new_memo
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


@njit(cache=True)
def _set_steady(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float, w: float) -> int:
    """Set the states and fill the delay lines for the steady state at speed ``w``."""
    pman, x_egr = manifold_balance(p, u, w)
    if not math.isfinite(pman):
        return TRIM_NO_MANIFOLD_BALANCE
    r = steady_point(p, u, w, pman, x_egr)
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


@njit(cache=True)
def trim_nb(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float) -> int:
    """njit trim to the steady state of constant inputs ``u``; returns a ``TRIM_*`` code."""
    n = _SCAN_POINTS
    dw = (TRIM_SPEED_MAX_RAD_S - TRIM_SPEED_MIN_RAD_S) / (n - 1)
    memo = new_memo()  # what each point of the search tells the next one
    g_hi = net_torque_sign(p, u, TRIM_SPEED_MAX_RAD_S, memo)
    w_lo = -1.0
    # scan downwards: the first (highest) crossing from + (below) to - (above) is stable
    for k in range(n - 2, -1, -1):
        w = TRIM_SPEED_MIN_RAD_S + k * dw
        g = net_torque_sign(p, u, w, memo)
        if g > 0.0 and g_hi <= 0.0:
            w_lo = w
            break
        g_hi = g
    if w_lo < 0.0:
        return TRIM_NO_TORQUE_BALANCE
    lo = w_lo
    hi = w_lo + dw
    moved_lo = moved_hi = False  # an end set by the loop (its sign there known exactly)
    for _ in range(BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        # one ulp apart: the rest of the iterations would evaluate the same end again and
        # change nothing (an end still where it started is evaluated, as the loop always did)
        if (mid == lo and moved_lo) or (mid == hi and moved_hi):
            break
        g = net_torque_sign(p, u, mid, memo)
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
