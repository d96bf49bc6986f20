"""Injection and fuel transport (paper Eqs. 2-6, docs/model.md C).

The injector model above the plant hands over the fuel mass per injection; the plant turns it
into a flow at the current speed (``mdot_fi = m_inj * ncyl * w / (4 pi)``), so a held command
tracks speed as a real sequential injector does. In ideal mode the flow is the true port air over
the wanted A/F, and the pulse width needed for gamma comes from the inverse injector table.
The delays themselves live in the kernel's delay lines; this module holds the algebra.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine.params import EngineParams
from hil.engine.tables import lookup1


@njit(cache=True, error_model="numpy")
def gamma_fast_before_ivc(pw_s: float, speed_rad_s: float, soi_to_ivc_deg: float) -> float:
    """Fraction of the fast fuel injected before IVC (Eq. 6) from the pulse width in crank degrees."""
    phi_pw_deg = pw_s * speed_rad_s * 180.0 / math.pi
    if phi_pw_deg <= soi_to_ivc_deg:
        return 1.0
    return soi_to_ivc_deg / phi_pw_deg


@njit(cache=True, error_model="numpy")
def injected_fuel(
    p: EngineParams,
    speed_rad_s: float,
    mdot_ao_kg_s: float,
    ideal_af: float,
    fuel_per_pulse_kg: float,
    pw_s: float,
) -> tuple[float, float]:
    """Injected fuel flow, kg/s, and the pulse width per injection, s, that goes with it.

    ``ideal_af > 0``: ``mdot_fi = mdot_ao / ideal_af`` and ``pw = INJ^-1(m_inj)``; otherwise the
    given fuel per pulse and pulse width.
    """
    return injection_tab(p.tables, p.inj_inv_at, p.inj_inv_n, p.ncyl, speed_rad_s, mdot_ao_kg_s,
                         ideal_af, fuel_per_pulse_kg, pw_s)


@njit(cache=True, error_model="numpy")
def injection_tab(
    tab: np.ndarray,
    inj_inv_at: int,
    inj_inv_n: int,
    ncyl: float,
    speed_rad_s: float,
    mdot_ao_kg_s: float,
    ideal_af: float,
    fuel_per_pulse_kg: float,
    pw_s: float,
) -> tuple[float, float]:
    """Core of :func:`injected_fuel`: the packed tables, the inverse injector table's offset and
    length in them and the cylinder count instead of the whole record (cheap to call)."""
    if ideal_af > 0.0:
        mdot_fi = mdot_ao_kg_s / ideal_af
        if speed_rad_s > 0.0:
            m_inj = mdot_fi * 4.0 * math.pi / (speed_rad_s * ncyl)
        else:
            m_inj = 0.0
        return mdot_fi, lookup1(tab, inj_inv_at, inj_inv_n, m_inj)
    mdot_fi = max(fuel_per_pulse_kg, 0.0) * ncyl * max(speed_rad_s, 0.0) / (4.0 * math.pi)
    return mdot_fi, pw_s


@njit(cache=True, error_model="numpy")
def fuel_delays_s(
    p: EngineParams, speed_rad_s: float, soi_to_ivc_deg: float
) -> tuple[float, float]:
    """dT1 (command -> SOI -> IVC) and dT2 (two revolutions), s, at the current speed."""
    w = max(speed_rad_s, 1e-9)
    dt1 = (p.cmd_to_soi_deg + soi_to_ivc_deg) * math.pi / (180.0 * w)
    dt2 = 4.0 * math.pi / w
    return dt1, dt2


__all__ = ["fuel_delays_s", "gamma_fast_before_ivc", "injected_fuel", "injection_tab"]
