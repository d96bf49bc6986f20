"""Gas flows of the plant: throttle, IAC, leaks, EGR valve, port (speed-density) flow and exhaust.

Paper sections A, B and E (spec/model.md). Every orifice uses the same isentropic compressible
flow law, normalised to its choked value by the PRI table: ``mdot = CdA * P_up / sqrt(R T_up) *
psi_choked * PRI(P_down/P_up)``. The throttle and IAC calibrations are choked flows at standard
conditions, corrected by ``(Pamb/Pstd) * sqrt(Tstd/Tamb)``. Flow reversal is not modelled (PRI = 0
for a pressure ratio >= 1).
"""

from __future__ import annotations

import math

from numba import njit

from hil.engine.params import EngineParams
from hil.engine.tables import interp1, interp2


@njit(cache=True)
def pri(p: EngineParams, pressure_ratio: float) -> float:
    """Pressure-ratio influence PRI(P_down/P_up): 1 when choked, 0 at equal pressures."""
    return interp1(p.pri_pr, p.pri, pressure_ratio)


@njit(cache=True)
def ambient_correction(p: EngineParams, pamb_kpa: float, tamb_k: float) -> float:
    """Factor ``(Pamb/Pstd) * sqrt(Tstd/Tamb)`` from the calibration conditions to the actual ones."""
    return (pamb_kpa / p.pstd_kpa) * math.sqrt(p.tstd_k / tamb_k)


@njit(cache=True)
def throttle_flow(
    p: EngineParams, alpha_deg: float, pamb_kpa: float, tamb_k: float, pman_kpa: float
) -> float:
    """Air through the throttle plate (clearance included), kg/s: ``MAX * TC * amb * PRI``."""
    return (
        p.max_throttle_kg_s
        * interp1(p.tc_deg, p.tc, alpha_deg)
        * ambient_correction(p, pamb_kpa, tamb_k)
        * pri(p, pman_kpa / pamb_kpa)
    )


@njit(cache=True)
def iac_flow(
    p: EngineParams, flow_std_kg_s: float, pamb_kpa: float, tamb_k: float, pman_kpa: float
) -> float:
    """IAC air, kg/s, from its choked flow at std conditions (the IAC table value)."""
    return flow_std_kg_s * ambient_correction(p, pamb_kpa, tamb_k) * pri(p, pman_kpa / pamb_kpa)


@njit(cache=True)
def orifice_flow(
    p: EngineParams, cda_m2: float, pup_kpa: float, tup_k: float, pdown_kpa: float
) -> float:
    """Flow through an effective area ``cda_m2`` from ``pup`` to ``pdown``, kg/s (no reversal)."""
    if cda_m2 <= 0.0:
        return 0.0
    return (
        cda_m2 * pup_kpa * 1e3 / math.sqrt(p.r_j_kg_k * tup_k) * p.psi_choked
        * pri(p, pdown_kpa / pup_kpa)
    )


@njit(cache=True)
def port_flow(p: EngineParams, speed_rad_s: float, pman_kpa: float) -> tuple[float, float]:
    """Speed-density flow into the cylinders, kg/s, and the volumetric efficiency used.

    ``mdot_port = C1 * w * eta_v(N, Pman) * Pman / Tman`` (paper Eq. 1).
    """
    n_rpm = speed_rad_s * 30.0 / math.pi
    eta_v = interp2(p.ve_n_rpm, p.ve_p_kpa, p.ve, n_rpm, pman_kpa)
    return p.c1_kg_k_kpa_rad * speed_rad_s * eta_v * pman_kpa / p.tman_k, eta_v


@njit(cache=True)
def exhaust_state(
    p: EngineParams, speed_rad_s: float, pman_kpa: float, mdot_exh_kg_s: float, pamb_kpa: float
) -> tuple[float, float]:
    """Quasi-static exhaust manifold: (Pexh kPa, Texh K) from the Texh map and the back pressure."""
    n_rpm = speed_rad_s * 30.0 / math.pi
    texh_k = interp2(p.texh_n_rpm, p.texh_p_kpa, p.texh_k, n_rpm, pman_kpa)
    pexh_kpa = pamb_kpa + p.k_exh_kpa_s2_kg2 * mdot_exh_kg_s * mdot_exh_kg_s * (texh_k / p.texh_ref_k)
    return pexh_kpa, texh_k


__all__ = [
    "ambient_correction",
    "exhaust_state",
    "iac_flow",
    "orifice_flow",
    "port_flow",
    "pri",
    "throttle_flow",
]
