"""The plant's parameter record :class:`EngineParams` and its construction from the validated config.

``EngineParams`` is an immutable ``NamedTuple`` of floats, integer table offsets and one contiguous
``float64`` array ``tables`` holding every calibration table, so the njit kernel receives it as one
typed tuple. All tables share one array because numba pays an atomic reference-count pair each
time an array is taken out of a tuple: with 27 separate arrays that cost more than the physics.
:func:`table1d` / :func:`table2d` give named views of the tables back. Derived constants (the
choked throttle flow ``MAX``, the speed-density constant ``C1``, the choked flux function) are
computed here once, so the kernel does no set-up work. This module reads a plain mapping
(``load_config().tree``) and never imports :mod:`hil.config`: the plant knows nothing of the
layers above it.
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
    # every table lives in the one array ``tables`` (see lookup1/lookup2 in tables.py):
    # a 1-D table <name> has its n breakpoints at <name>_at and its values right after;
    # a 2-D map has nx speed breakpoints (rpm), ny MAP breakpoints (kPa), then nx*ny values.
    tables: np.ndarray
    tc_at: int  # TC(alpha deg)
    tc_n: int
    pri_at: int  # PRI(pressure ratio)
    pri_n: int
    si_at: int  # SI(spark - MBT, deg)
    si_n: int
    afi_at: int  # AFI(A/F)
    afi_n: int
    egr_mbt_at: int  # EGR correction to MBT (deg) vs x_egr
    egr_mbt_n: int
    inj_at: int  # injector: fuel per pulse (kg) vs pulse width (s)
    inj_n: int
    inj_inv_at: int  # its inverse over the strictly increasing part (above the dead time)
    inj_inv_n: int
    ve_at: int  # eta_v(N, Pman)
    ve_nx: int
    ve_ny: int
    etaf_at: int  # eta_f(N, Pman)
    etaf_nx: int
    etaf_ny: int
    mbt_at: int  # sigma_MBT(N, Pman), deg
    mbt_nx: int
    mbt_ny: int
    tfp_at: int  # T_fp(N, Pman), N m
    tfp_nx: int
    tfp_ny: int
    texh_at: int  # Texh(N, Pman), K
    texh_nx: int
    texh_ny: int


TABLES_1D = ("tc", "pri", "si", "afi", "egr_mbt", "inj", "inj_inv")
TABLES_2D = ("ve", "etaf", "mbt", "tfp", "texh")


def table1d(p: EngineParams, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Views (breakpoints, values) of the packed 1-D table ``name`` (one of TABLES_1D)."""
    at = int(getattr(p, f"{name}_at"))
    n = int(getattr(p, f"{name}_n"))
    return p.tables[at : at + n], p.tables[at + n : at + 2 * n]


def table2d(p: EngineParams, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views (speed rpm, MAP kPa, values (nx, ny)) of the packed 2-D map ``name``."""
    at = int(getattr(p, f"{name}_at"))
    nx = int(getattr(p, f"{name}_nx"))
    ny = int(getattr(p, f"{name}_ny"))
    z = p.tables[at + nx + ny : at + nx + ny + nx * ny].reshape(nx, ny)
    return p.tables[at : at + nx], p.tables[at + nx : at + nx + ny], z


class _Packer:
    """Collects tables into one contiguous float64 array and records their offsets."""

    def __init__(self) -> None:
        self.parts: list[np.ndarray] = []
        self.size = 0
        self.fields: dict[str, int] = {}

    def add1(self, name: str, x: np.ndarray, y: np.ndarray) -> None:
        self.fields[f"{name}_at"] = self.size
        self.fields[f"{name}_n"] = int(x.size)
        self._push(x, y)

    def add2(self, name: str, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
        self.fields[f"{name}_at"] = self.size
        self.fields[f"{name}_nx"] = int(x.size)
        self.fields[f"{name}_ny"] = int(y.size)
        self._push(x, y, z.ravel())

    def _push(self, *arrays: np.ndarray) -> None:
        for a in arrays:
            self.parts.append(np.asarray(a, dtype=np.float64).ravel())
            self.size += a.size

    def array(self) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate(self.parts))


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

    pk = _Packer()
    pk.add1("tc", tc_deg, tc)
    pk.add1("pri", pri_pr, pri)
    pk.add1("si", si_deg, si)
    pk.add1("afi", afi_af, afi)
    pk.add1("egr_mbt", egr_x, egr_deg)
    pk.add1("inj", inj_pw_s, inj_kg)
    pk.add1("inj_inv", inv_kg, inv_pw)
    ve = _table2(eng["volumetric_efficiency"], "engine.volumetric_efficiency")
    etaf = _table2(tq["fuel_conversion_efficiency"], "engine.torque.fuel_conversion_efficiency")
    mbt = _table2(tq["mbt_spark"], "engine.torque.mbt_spark")
    tfp = _table2(tq["friction_pumping"], "engine.torque.friction_pumping")
    texh = _table2(exh["temperature"], "engine.exhaust.temperature")
    for name, tab in (("ve", ve), ("etaf", etaf), ("mbt", mbt), ("tfp", tfp), ("texh", texh)):
        pk.add2(name, *tab)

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
        tables=pk.array(),
        **pk.fields,
    )


__all__ = [
    "TABLES_1D",
    "TABLES_2D",
    "EngineParams",
    "choked_flux",
    "params_from_config",
    "table1d",
    "table2d",
]
