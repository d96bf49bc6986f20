"""The trim's sign-only net torque: the speed search looks only at the sign of the net torque.

Without EGR the search does not need the bisection's MAP at every speed it tries
(:func:`net_torque_sign`); its decisions, and so the trimmed state, are bit for bit the plain
search's all the same (``tests/engine/test_trim_search.py`` runs the plain search beside it).
docs/model.md ("Steady-state trim") says why.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine import layout as lay
from hil.engine.params import EngineParams
from hil.engine.steady_balance import BISECT_ITERS, balance_no_egr, net_torque, steady_point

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
#: the half-width of a warm MAP bracket beyond what the MAP's change per speed predicts, kPa
_WARM_MIN_KPA = 1e-7
#: the speed search's memo, ``memo[M_*]``: the first torque look (N m), the previous point's
#: speed (rad/s) and MAP (kPa, NaN: none), and the MAP's change per speed seen (kPa s/rad)
M_LOOK, M_W, M_MAP, M_SLOPE = 0, 1, 2, 3
N_MEMO = 4
#: relative rounding bound of the manifold balance: a balance beyond this fraction of the flows'
#: scale has its sign in any rounding (the balance's own error is some 1e-15 of it)
_FLOW_ROUNDING = 1e-12


@njit(cache=True)
def net_torque_sign(p: EngineParams, u: np.ndarray, w: float, memo: np.ndarray) -> float:
    """A net torque at speed ``w`` with the sign of :func:`net_torque`'s (NaN where it is NaN),
    cheaper: the search for the trim speed only looks at signs.

    Without EGR the MAP balance is solved by the Illinois method (a regula falsi that halves
    the stale end's value) on the air flows alone (:func:`balance_no_egr`). The bisection's
    MAP lies in every bracket it keeps, so the torque at the newest point is within
    :data:`_TORQUE_SLOPE_BOUND` times the bracket's width of the torque there: once it is
    farther than that from zero, its sign is the one the bisection's MAP gives. When the
    bracket is down to :data:`_MAP_BRACKET` without a verdict, the torque at the bisection's own
    MAP decides (:func:`map_bisection`, which knows the bisection's steps outside the brackets
    seen). So every decision of the search, and the trimmed state, is bit for bit the plain
    bisection's (``tests/engine/test_trim_search.py`` checks it against the plain search).
    With EGR the fraction's fixed point needs the exact MAP: the exact torque then.

    ``memo`` (``M_*``, updated) carries what the previous point of the search found: the solve
    starts from a bracket around its MAP, as wide as the MAP's change per speed seen so far
    predicts, when the balance there has a sure sign at both ends (else from the whole range);
    and it first looks at the torque when the bracket could accept half the previous torque.
    """
    if u[lay.U_EGR_CDA_M2] != 0.0:
        return net_torque(p, u, w)
    lo0 = p.min_map_kpa
    hi0 = u[lay.U_PAMB_KPA]
    look_nm = memo[M_LOOK]
    warm = False
    hint = memo[M_MAP]
    if math.isfinite(hint):
        delta = 2.0 * memo[M_SLOPE] * abs(w - memo[M_W]) + _WARM_MIN_KPA
        lo, hi = hint - delta, hint + delta
        if lo0 < lo and hi < hi0:
            f_lo, q_lo = balance_no_egr(p, u, w, lo)
            f_hi, q_hi = balance_no_egr(p, u, w, hi)
            margin = _FLOW_ROUNDING * (q_lo + q_hi)  # (the port flow: the flows' scale here)
            # sure signs at both ends: the balance (falling with MAP) is > 0 at lo0 and < 0 at
            # hi0 too, so the bisection's own "no balance" test passes, and its MAP is inside
            warm = f_lo > margin and f_hi < -margin
    if warm:
        f_lo0 = f_lo  # only its sign matters (map_bisection): f at lo0 is above f at lo
        sure_pos, sure_neg = lo, hi
    else:
        lo, hi = lo0, hi0
        f_hi = balance_no_egr(p, u, w, hi)[0]
        f_lo = f_lo0 = balance_no_egr(p, u, w, lo)[0]
        if f_hi > 0.0 or f_lo < 0.0:  # the bisection's own test for "no balance"
            memo[M_MAP] = math.nan
            return math.nan
        # a balance beyond this has its sign whatever the rounding (the flows' scale times 1e-12)
        margin = _FLOW_ROUNDING * (f_lo - f_hi)
        # the highest MAP seen with a balance > margin, the lowest with one < -margin: the
        # balance falls with MAP, so every MAP below (above) has a positive (negative) one
        sure_pos = lo if f_lo > margin else -math.inf
        sure_neg = hi if f_hi < -margin else math.inf
    side = 0  # the end kept twice in a row (-1 low, 1 high): its value is halved
    for _ in range(BISECT_ITERS):
        if hi - lo <= _MAP_BRACKET:
            break
        # regula falsi between (lo, f_lo >= 0) and (hi, f_hi <= 0), bisection where it is stuck
        mid = lo + (hi - lo) * f_lo / (f_lo - f_hi) if f_lo > f_hi else 0.5 * (lo + hi)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f_mid = balance_no_egr(p, u, w, mid)[0]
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
            t = steady_point(p, u, w, mid, 0.0)[1]
            if abs(t) > bound_nm:
                return _remember(memo, w, mid, t)
            look_nm = 0.5 * abs(t)  # nearly the same torque passes once the bracket allows it
    if hi - lo <= _MAP_BRACKET:  # (always so; a wider one would void the bound)
        t = steady_point(p, u, w, 0.5 * (lo + hi), 0.0)[1]
        if abs(t) > _TORQUE_SLOPE_BOUND * (hi - lo):
            return _remember(memo, w, 0.5 * (lo + hi), t)
    pman = map_bisection(p, u, w, lo0, hi0, f_lo0, sure_pos, sure_neg)
    return _remember(memo, w, pman, steady_point(p, u, w, pman, 0.0)[1])


@njit(cache=True, inline="always")
def _remember(memo: np.ndarray, w: float, map_kpa: float, t_nm: float) -> float:
    """Note this point in the search's memo (``M_*``); return its torque."""
    if math.isfinite(memo[M_MAP]) and w != memo[M_W]:
        memo[M_SLOPE] = abs(map_kpa - memo[M_MAP]) / abs(w - memo[M_W])
    memo[M_W] = w
    memo[M_MAP] = map_kpa
    memo[M_LOOK] = 0.5 * abs(t_nm) if t_nm != 0.0 else _TORQUE_LOOK_NM
    return t_nm


@njit(cache=True)
def map_bisection(p: EngineParams, u: np.ndarray, w: float, lo: float, hi: float,
                   f_lo: float, sure_pos: float, sure_neg: float) -> float:
    """``map_at``'s bisection without EGR, bit for bit, evaluating only the steps between
    ``sure_pos`` and ``sure_neg`` (MAPs whose balance is known to be positive / negative, so every
    MAP below / above them is too); ``f_lo`` is the balance at the start's ``lo``."""
    lo0 = lo
    for _ in range(BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        # one ulp apart: the rest would evaluate an end of known sign again and change nothing
        # (the start's hi has a balance <= 0; its lo one >= 0, and 0 would move hi)
        if mid == hi or (mid == lo and (lo != lo0 or f_lo > 0.0)):
            break
        if mid <= sure_pos:
            lo = mid
        elif mid >= sure_neg:
            hi = mid
        elif balance_no_egr(p, u, w, mid)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def new_memo() -> np.ndarray:
    """A fresh memo for a search (``M_*``): no previous point."""
    memo = np.empty(N_MEMO)
    memo[M_LOOK] = _TORQUE_LOOK_NM
    memo[M_W] = memo[M_MAP] = math.nan
    memo[M_SLOPE] = 0.0
    return memo


__all__ = ["M_LOOK", "M_MAP", "M_SLOPE", "M_W", "N_MEMO", "map_bisection", "net_torque_sign",
           "new_memo"]
