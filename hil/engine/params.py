"""The plant's parameter record :class:`EngineParams` and its construction from the validated config.

``EngineParams`` is an immutable ``NamedTuple`` of floats and contiguous ``float64`` table arrays,
so the njit kernel receives it as one typed tuple. Derived constants (the choked throttle flow
``MAX``, the speed-density constant ``C1``, the choked flux function) are computed here once, so
the kernel does no set-up work. This module reads a plain mapping (``load_config().tree``) and
never imports :mod:`hil.config`: the plant knows nothing of the layers above it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from hil.errors import ConfigError


class EngineParams(NamedTuple):
    """Everything the kernel needs besides the state and the inputs. SI units unless named."""

    r_j_kg_k: float  # gas constant of air
    kappa: float  # ratio of specific heats used by the flow function
    psi_choked: float  # isentropic flux function at the critical pressure ratio (0.6847)
    veng_m3: float  # displacement
    ncyl: float  # number of cylinders
    inertia_kg_m2: float  # Je
    qlhv_j_kg: float  # fuel lower heating value
    af_stoich: float
    min_map_kpa: float  # state guards
    max_map_kpa: float
    vman_m3: float
    tman_k: float
    pstd_kpa: float  # reference conditions of the throttle and IAC calibrations
    tstd_k: float
    max_throttle_kg_s: float  # MAX: choked flow with TC = 1 at std conditions
    c1_kg_k_kpa_rad: float  # C1 = Veng*1000/(4 pi R)
    leak_area_m2: float  # extra effective leak area (config leak + vacuum leak), beyond TC(0)
    eps_fast: float  # fraction of fuel with gaseous transport properties
    tau_film_s: float  # slow (film) time constant
    cmd_to_soi_deg: float
    soi_to_ivc_max_deg: float  # longest SOI->IVC the injector accepts (sizes the delay lines)
    induction_to_power_deg: float
    k_exh_kpa_s2_kg2: float  # exhaust back-pressure coefficient
    texh_ref_k: float
    ego_event_delay_deg: float
    ego_transport_delay_s: float
    # 1-D tables (breakpoints, values)
    tc_deg: np.ndarray
    tc: np.ndarray
    pri_pr: np.ndarray
    pri: np.ndarray
    si_deg: np.ndarray
    si: np.ndarray
    afi_af: np.ndarray
    afi: np.ndarray
    egr_mbt_x: np.ndarray
    egr_mbt_deg: np.ndarray
    inj_pw_s: np.ndarray  # injector: fuel per pulse vs pulse width
    inj_kg: np.ndarray
    inj_inv_kg: np.ndarray  # its inverse over the strictly increasing part (above the dead time)
    inj_inv_pw_s: np.ndarray
    # 2-D maps over (speed rpm, MAP kPa)
    ve_n_rpm: np.ndarray
    ve_p_kpa: np.ndarray
    ve: np.ndarray
    etaf_n_rpm: np.ndarray
    etaf_p_kpa: np.ndarray
    etaf: np.ndarray
    mbt_n_rpm: np.ndarray
    mbt_p_kpa: np.ndarray
    mbt_deg: np.ndarray
    tfp_n_rpm: np.ndarray
    tfp_p_kpa: np.ndarray
    tfp_nm: np.ndarray
    texh_n_rpm: np.ndarray
    texh_p_kpa: np.ndarray
    texh_k: np.ndarray


def choked_flux(kappa: float) -> float:
    """Isentropic flux function ``sqrt(k) * (2/(k+1))^((k+1)/(2(k-1)))`` (0.6847 for k = 1.4)."""
    return math.sqrt(kappa) * (2.0 / (kappa + 1.0)) ** ((kappa + 1.0) / (2.0 * (kappa - 1.0)))


def _axis(values: Any, path: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size < 2 or not np.all(np.diff(arr) > 0.0):
        raise ConfigError(f"{path}: expected >= 2 strictly increasing breakpoints, got {values!r}")
    return arr


def _table1(node: Mapping[str, Any], path: str, xkey: str, ykey: str) -> tuple[np.ndarray, ...]:
    x = _axis(node[xkey], f"{path}.{xkey}")
    y = np.ascontiguousarray(np.asarray(node[ykey], dtype=np.float64))
    if y.shape != x.shape:
        raise ConfigError(f"{path}.{ykey}: expected {x.size} values like {xkey}, got {y.size}")
    return x, y


def _table2(node: Mapping[str, Any], path: str) -> tuple[np.ndarray, ...]:
    n = _axis(node["speed_rpm"], f"{path}.speed_rpm")
    p = _axis(node["map_kpa"], f"{path}.map_kpa")
    z = np.ascontiguousarray(np.asarray(node["values"], dtype=np.float64))
    if z.shape != (n.size, p.size):
        raise ConfigError(
            f"{path}.values: expected shape ({n.size}, {p.size}) (speed_rpm x map_kpa), "
            f"got {z.shape}"
        )
    return n, p, z


def _injector_inverse(pw_s: np.ndarray, kg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert the injector table over its strictly increasing part (from the last zero-fuel point).

    Below the dead time every pulse width gives zero fuel; the inverse of zero fuel is taken as the
    dead time itself, which is what an ECU commands for "no fuel" and keeps gamma well defined.
    """
    if np.any(np.diff(kg) < 0.0):
        raise ConfigError(f"actuators.injector.fuel_per_pulse: fuel must not decrease, got {kg!r}")
    start = int(np.flatnonzero(kg <= kg[0])[-1])
    inv_kg = np.ascontiguousarray(kg[start:])
    inv_pw = np.ascontiguousarray(pw_s[start:])
    if inv_kg.size < 2 or not np.all(np.diff(inv_kg) > 0.0):
        raise ConfigError(
            "actuators.injector.fuel_per_pulse: expected fuel strictly increasing above the dead "
            f"time, got {kg!r}"
        )
    return inv_kg, inv_pw


def params_from_config(tree: Mapping[str, Any]) -> EngineParams:
    """Build :class:`EngineParams` from the validated configuration tree (``load_config().tree``).

    Reads the ``ambient``, ``engine``, ``actuators`` and ``disturbances`` sections. The throttle
    table TC already contains the plate clearance; ``engine.throttle.extra_leak_area_m2`` and
    ``disturbances.vacuum_leak_area_m2`` add up to :attr:`EngineParams.leak_area_m2`.

    :raises ConfigError: if a table has unordered breakpoints or a shape that does not fit.
    """
    amb = tree["ambient"]
    eng = tree["engine"]
    act = tree["actuators"]
    dist = tree["disturbances"]
    thr = eng["throttle"]
    tq = eng["torque"]
    exh = eng["exhaust"]
    inj = act["injector"]

    r = float(eng["gas_constant_j_kg_k"])
    kappa = 1.4
    psi_c = choked_flux(kappa)
    pstd = float(amb["std_pressure_kpa"])
    tstd = float(amb["std_temperature_k"])
    area_full_m2 = math.pi * float(thr["bore_m"]) ** 2 / 4.0
    max_throttle = (
        float(thr["discharge_coefficient"]) * area_full_m2 * pstd * 1e3 / math.sqrt(r * tstd)
    ) * psi_c
    veng = float(eng["displacement_m3"])

    tc_deg, tc = _table1(thr["characteristic"], "engine.throttle.characteristic", "angle_deg", "tc")
    pri_pr, pri = _table1(
        thr["pressure_ratio_influence"],
        "engine.throttle.pressure_ratio_influence",
        "pressure_ratio",
        "pri",
    )
    si_deg, si = _table1(
        tq["spark_influence"], "engine.torque.spark_influence", "spark_offset_deg", "si"
    )
    afi_af, afi = _table1(tq["af_influence"], "engine.torque.af_influence", "af", "afi")
    egr_x, egr_deg = _table1(
        tq["egr_mbt_correction"], "engine.torque.egr_mbt_correction", "egr_fraction", "spark_deg"
    )
    inj_pw_ms, inj_mg = _table1(
        inj["fuel_per_pulse"], "actuators.injector.fuel_per_pulse", "pulse_width_ms", "fuel_mg"
    )
    inj_pw_s = np.ascontiguousarray(inj_pw_ms * 1e-3)
    inj_kg = np.ascontiguousarray(inj_mg * 1e-6)
    inv_kg, inv_pw = _injector_inverse(inj_pw_s, inj_kg)

    ve = _table2(eng["volumetric_efficiency"], "engine.volumetric_efficiency")
    etaf = _table2(tq["fuel_conversion_efficiency"], "engine.torque.fuel_conversion_efficiency")
    mbt = _table2(tq["mbt_spark"], "engine.torque.mbt_spark")
    tfp = _table2(tq["friction_pumping"], "engine.torque.friction_pumping")
    texh = _table2(exh["temperature"], "engine.exhaust.temperature")

    return EngineParams(
        r_j_kg_k=r,
        kappa=kappa,
        psi_choked=psi_c,
        veng_m3=veng,
        ncyl=float(eng["cylinders"]),
        inertia_kg_m2=float(eng["inertia_kg_m2"]),
        qlhv_j_kg=float(eng["fuel_lhv_j_kg"]),
        af_stoich=float(eng["af_stoich"]),
        min_map_kpa=float(eng["min_map_kpa"]),
        max_map_kpa=float(eng["max_map_kpa"]),
        vman_m3=float(eng["manifold"]["volume_m3"]),
        tman_k=float(eng["manifold"]["temperature_k"]),
        pstd_kpa=pstd,
        tstd_k=tstd,
        max_throttle_kg_s=max_throttle,
        c1_kg_k_kpa_rad=veng * 1000.0 / (4.0 * math.pi * r),
        leak_area_m2=float(thr["extra_leak_area_m2"]) + float(dist["vacuum_leak_area_m2"]),
        eps_fast=float(eng["fuel"]["fast_fraction"]),
        tau_film_s=float(eng["fuel"]["slow_tau_s"]),
        cmd_to_soi_deg=float(eng["fuel"]["cmd_to_soi_deg"]),
        soi_to_ivc_max_deg=float(inj["soi_to_ivc_max_deg"]),
        induction_to_power_deg=float(tq["induction_to_power_deg"]),
        k_exh_kpa_s2_kg2=float(exh["back_pressure_kpa_s2_kg2"]),
        texh_ref_k=float(exh["back_pressure_ref_temp_k"]),
        ego_event_delay_deg=float(exh["ego_event_delay_deg"]),
        ego_transport_delay_s=float(exh["ego_transport_delay_s"]),
        tc_deg=tc_deg,
        tc=tc,
        pri_pr=pri_pr,
        pri=pri,
        si_deg=si_deg,
        si=si,
        afi_af=afi_af,
        afi=afi,
        egr_mbt_x=egr_x,
        egr_mbt_deg=egr_deg,
        inj_pw_s=inj_pw_s,
        inj_kg=inj_kg,
        inj_inv_kg=inv_kg,
        inj_inv_pw_s=inv_pw,
        ve_n_rpm=ve[0],
        ve_p_kpa=ve[1],
        ve=ve[2],
        etaf_n_rpm=etaf[0],
        etaf_p_kpa=etaf[1],
        etaf=etaf[2],
        mbt_n_rpm=mbt[0],
        mbt_p_kpa=mbt[1],
        mbt_deg=mbt[2],
        tfp_n_rpm=tfp[0],
        tfp_p_kpa=tfp[1],
        tfp_nm=tfp[2],
        texh_n_rpm=texh[0],
        texh_p_kpa=texh[1],
        texh_k=texh[2],
    )


__all__ = ["EngineParams", "choked_flux", "params_from_config"]
