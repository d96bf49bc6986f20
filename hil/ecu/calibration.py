"""The reference ECU's calibration: a frozen record built once from the validated ``ecu`` section.

The config schema (:mod:`hil.ecu.schema`) already checks types, bounds and table shapes of
files loaded through :func:`hil.config.load_config`. :func:`calibration_from_config` checks the
table shapes again (a tree may be built by hand, e.g. in a test or a study script) and adds the
cross-checks a schema cannot express: the table axes must cover the ranges the inputs are allowed
to take, the injector dead time must leave room below the maximum pulse width, the idle limits
must be ordered, and so on. Every failure is a :class:`hil.errors.CalibrationError` naming the key,
what was expected and what was found.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from hil.ecu.diagnosis_cal import DiagnosisCalibration
from hil.errors import CalibrationError
from hil.lookup import Lookup1D, Lookup2D

FUEL_MODES = ("ams", "speed-density")


@dataclass(frozen=True)
class InputLimits:
    """Plausible ranges ``(low, high)`` of the conditioned inputs and the staleness timeout."""

    timeout_s: float
    speed_rpm: tuple[float, float]
    map_kpa: tuple[float, float]
    maf_g_s: tuple[float, float]
    throttle_deg: tuple[float, float]
    ego_v: tuple[float, float]
    ego_lambda: tuple[float, float]
    manifold_temp_degc: tuple[float, float]
    coolant_temp_degc: tuple[float, float]
    default_manifold_temp_degc: float


@dataclass(frozen=True)
class EgoTrim:
    """Closed-loop EGO trim around a fuel multiplier: a PI on the switching sensor's rich/lean
    state (narrowband), or on the relative A/F error of a wideband sensor."""

    enabled: bool
    switch_voltage_v: float
    proportional: float
    integral_per_s: float
    integral_limit: float
    min_coolant_degc: float
    min_speed_rpm: float
    enable_delay_s: float
    max_throttle_rate_deg_s: float
    throttle_filter_s: float
    transient_hold_s: float
    #: the ECU's belief of the fuel's stoichiometric A/F (AFR <-> lambda of a wideband sensor)
    stoich_afr: float
    #: wideband PI: fuel fraction per unit of relative A/F error (AFR / target_af - 1), and per s
    wideband_kp: float
    wideband_ki_per_s: float


@dataclass(frozen=True)
class IdleControl:
    """Idle-speed PI on engine speed through the IAC valve, active below a throttle threshold."""

    enabled: bool
    target_rpm: float
    throttle_threshold_deg: float
    feed_forward_pct: float
    kp_pct_per_rpm: float
    ki_pct_per_rpm_s: float
    integral_band_rpm: float
    max_close_rate_pct_s: float
    min_pct: float
    max_pct: float
    hold_pct: float


@dataclass(frozen=True)
class EcuCalibration:
    """Everything the reference ECU believes about the engine and how it controls it.

    Tables are :class:`~hil.lookup.Lookup2D` on ``(speed_rpm, map_kpa)`` or
    :class:`~hil.lookup.Lookup1D`; units are in the names.
    """

    period_s: float
    fuel_mode: str  # "ams" or "speed-density"
    displacement_m3: float
    cylinders: int
    gas_constant_j_kg_k: float
    target_af: float
    min_speed_rpm: float
    rev_limit_rpm: float
    rev_limit_hysteresis_rpm: float
    volumetric_efficiency: Lookup2D
    transient_enabled: bool
    fast_fraction: float  # eps estimate
    slow_tau_s: float  # tau_f estimate
    injector_model: str  # "linear" or "table"
    injector_flow_g_s: float
    injector_dead_time_ms: float
    #: pulse width (ms) vs fuel per injection (mg): the inverse of ``fuel_per_pulse`` from the
    #: end of its dead time on (used when ``injector_model == "table"``)
    injector_inverse: Lookup1D
    max_pulse_width_ms: float
    max_duty: float
    soi_to_ivc_deg: float
    mbt_spark: Lookup2D
    egr_spark_correction: Lookup1D
    min_advance_deg: float
    max_advance_deg: float
    egr_schedule: Lookup2D
    ego: EgoTrim
    idle: IdleControl
    inputs: InputLimits
    #: when a real-time ECU steps: "timer" (its own clock) or "frame" (on HIL_Engine1)
    trigger: str = "timer"
    #: on-board diagnosis (``ecu.diagnosis``): range and plausibility checks, DTCs, limp home
    diagnosis: DiagnosisCalibration = field(default_factory=DiagnosisCalibration)

    @property
    def speed_density_c1(self) -> float:
        """C1 = Veng*1000/(4 pi R) in kg K/(kPa rad): port air = C1*w*eta_v*MAP/Tman (docs/model.md B)."""
        return self.displacement_m3 * 1000.0 / (4.0 * math.pi * self.gas_constant_j_kg_k)


def _table2d(node: Mapping[str, Any], path: str) -> Lookup2D:
    xs = np.asarray(node["speed_rpm"], dtype=np.float64)
    ys = np.asarray(node["map_kpa"], dtype=np.float64)
    _check_axis(xs, f"{path}.speed_rpm")
    _check_axis(ys, f"{path}.map_kpa")
    try:
        zs = np.asarray(node["values"], dtype=np.float64)
    except ValueError:
        raise CalibrationError(
            f"{path}.values: expected shape ({xs.size}, {ys.size}) (speed_rpm x map_kpa "
            f"breakpoints), got rows of different lengths"
        ) from None
    if zs.shape != (xs.size, ys.size):
        raise CalibrationError(
            f"{path}.values: expected shape ({xs.size}, {ys.size}) (speed_rpm x map_kpa "
            f"breakpoints), got {zs.shape}"
        )
    if not np.all(np.isfinite(zs)):
        raise CalibrationError(f"{path}.values: expected finite numbers, got a NaN or infinity")
    return Lookup2D(tuple(xs.tolist()), tuple(ys.tolist()), tuple(map(tuple, zs.tolist())))


def _table1d(node: Mapping[str, Any], xkey: str, ykey: str, path: str) -> Lookup1D:
    xs = np.asarray(node[xkey], dtype=np.float64)
    ys = np.asarray(node[ykey], dtype=np.float64)
    _check_axis(xs, f"{path}.{xkey}")
    if ys.shape != xs.shape:
        raise CalibrationError(
            f"{path}.{ykey}: expected shape {xs.shape} (one value per {xkey} breakpoint), "
            f"got {ys.shape}"
        )
    return Lookup1D(tuple(xs.tolist()), tuple(ys.tolist()))


def _check_axis(axis: np.ndarray, path: str) -> None:
    if axis.ndim != 1 or axis.size < 2:
        raise CalibrationError(f"{path}: expected at least 2 breakpoints, got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise CalibrationError(f"{path}: expected finite breakpoints, got {axis.tolist()}")
    steps = np.diff(axis)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0)) + 1
        raise CalibrationError(
            f"{path}: expected strictly increasing breakpoints, got {axis[i]:g} at index {i} "
            f"after {axis[i - 1]:g}"
        )


def _check_covers(axis: Sequence[float], lo: float, hi: float, path: str, what: str) -> None:
    if axis[0] > lo or axis[-1] < hi:
        raise CalibrationError(
            f"{path}: the axis must cover {what} [{lo:g}, {hi:g}], but it spans "
            f"[{axis[0]:g}, {axis[-1]:g}]"
        )


def _pair(values: Sequence[float], path: str) -> tuple[float, float]:
    if len(values) != 2 or not values[0] < values[1]:
        raise CalibrationError(f"{path}: expected [low, high] with low < high, got {list(values)}")
    return float(values[0]), float(values[1])


def _injector_inverse(node: Mapping[str, Any]) -> Lookup1D:
    """Pulse width vs fuel mass from the injector table, from the last zero-fuel point (the dead
    time) on; the fuel must rise strictly after it, or the table cannot be inverted."""
    path = "ecu.injector.fuel_per_pulse"
    table = _table1d(node, "pulse_width_ms", "fuel_mg", path)
    fuel = table.y
    zero = max((i for i, m in enumerate(fuel) if m <= 0.0), default=-1)
    if zero < 0:
        raise CalibrationError(
            f"{path}.fuel_mg: expected 0 at the shortest pulse (the dead time), got {fuel[0]:g}"
        )
    for i in range(zero + 1, len(fuel)):
        if not fuel[i] > fuel[i - 1]:
            raise CalibrationError(
                f"{path}.fuel_mg: expected values rising after the dead time (to invert the "
                f"table), got {fuel[i]:g} at index {i} after {fuel[i - 1]:g}"
            )
    if len(fuel) - zero < 2:
        raise CalibrationError(
            f"{path}.fuel_mg: expected at least one point with fuel after the dead time, got none"
        )
    return Lookup1D(tuple(fuel[zero:]), tuple(table.x[zero:]))


def _floats(node: Mapping[str, Any], cls: type) -> dict[str, float]:
    """The float fields of dataclass ``cls`` (all but ``enabled``) taken from ``node``."""
    return {f.name: float(node[f.name]) for f in fields(cls) if f.name != "enabled"}


def _input_limits(node: Mapping[str, Any]) -> InputLimits:
    p = "ecu.inputs"
    return InputLimits(
        timeout_s=float(node["timeout_s"]),
        speed_rpm=_pair(node["speed_rpm"], f"{p}.speed_rpm"),
        map_kpa=_pair(node["map_kpa"], f"{p}.map_kpa"),
        maf_g_s=_pair(node["maf_g_s"], f"{p}.maf_g_s"),
        throttle_deg=_pair(node["throttle_deg"], f"{p}.throttle_deg"),
        ego_v=_pair(node["ego_v"], f"{p}.ego_v"),
        ego_lambda=_pair(node["ego_lambda"], f"{p}.ego_lambda"),
        manifold_temp_degc=_pair(node["manifold_temp_degc"], f"{p}.manifold_temp_degc"),
        coolant_temp_degc=_pair(node["coolant_temp_degc"], f"{p}.coolant_temp_degc"),
        default_manifold_temp_degc=float(node["default_manifold_temp_degc"]),
    )


def _cross_check(cal: EcuCalibration) -> None:
    """The checks between keys that the schema cannot make."""
    lim = cal.inputs
    speed_lo, speed_hi = 0.0, cal.rev_limit_rpm
    for path, table in (
        ("ecu.fuel.volumetric_efficiency", cal.volumetric_efficiency),
        ("ecu.spark.mbt_spark", cal.mbt_spark),
        ("ecu.egr.schedule", cal.egr_schedule),
    ):
        _check_covers(table.x, speed_lo, speed_hi, f"{path}.speed_rpm",
                      "0 rpm to ecu.fuel.rev_limit_rpm")
        _check_covers(table.y, *lim.map_kpa, f"{path}.map_kpa",
                      "the MAP plausibility range ecu.inputs.map_kpa")
    if cal.injector_dead_time_ms >= cal.max_pulse_width_ms:
        raise CalibrationError(
            f"ecu.injector.dead_time_ms: expected less than ecu.injector.max_pulse_width_ms "
            f"({cal.max_pulse_width_ms:g} ms), got {cal.injector_dead_time_ms:g} ms"
        )
    if cal.min_advance_deg >= cal.max_advance_deg:
        raise CalibrationError(
            f"ecu.spark.min_advance_deg: expected less than ecu.spark.max_advance_deg "
            f"({cal.max_advance_deg:g} deg), got {cal.min_advance_deg:g} deg"
        )
    if cal.rev_limit_hysteresis_rpm >= cal.rev_limit_rpm - cal.min_speed_rpm:
        raise CalibrationError(
            f"ecu.fuel.rev_limit_hysteresis_rpm: expected less than rev_limit_rpm - min_speed_rpm "
            f"({cal.rev_limit_rpm - cal.min_speed_rpm:g} rpm), got {cal.rev_limit_hysteresis_rpm:g}"
        )
    idle = cal.idle
    if idle.min_pct >= idle.max_pct:
        raise CalibrationError(
            f"ecu.idle.min_pct: expected less than ecu.idle.max_pct ({idle.max_pct:g} %), "
            f"got {idle.min_pct:g} %"
        )
    for key in ("feed_forward_pct", "hold_pct"):
        value = getattr(idle, key)
        if not idle.min_pct <= value <= idle.max_pct:
            raise CalibrationError(
                f"ecu.idle.{key}: expected within [ecu.idle.min_pct, ecu.idle.max_pct] = "
                f"[{idle.min_pct:g}, {idle.max_pct:g}] %, got {value:g} %"
            )
    if not lim.speed_rpm[0] <= idle.target_rpm <= lim.speed_rpm[1]:
        raise CalibrationError(
            f"ecu.idle.target_rpm: expected within ecu.inputs.speed_rpm "
            f"[{lim.speed_rpm[0]:g}, {lim.speed_rpm[1]:g}], got {idle.target_rpm:g}"
        )
    tlo, thi = lim.manifold_temp_degc
    if not tlo <= lim.default_manifold_temp_degc <= thi:
        raise CalibrationError(
            f"ecu.inputs.default_manifold_temp_degc: expected within ecu.inputs.manifold_temp_degc "
            f"[{tlo:g}, {thi:g}], got {lim.default_manifold_temp_degc:g}"
        )
    if tlo <= -273.15:
        raise CalibrationError(
            f"ecu.inputs.manifold_temp_degc: expected a low limit above -273.15 degC, got {tlo:g}"
        )


def calibration_from_config(tree: Mapping[str, Any]) -> EcuCalibration:
    """Build and cross-check the ECU calibration from a validated configuration tree.

    :param tree: the whole validated tree (``load_config().tree``); only ``tree["ecu"]`` is read,
        so the ECU never sees the plant's parameters.
    :raises CalibrationError: naming the key, the expected and the actual shape or value.
    """
    if "ecu" not in tree:
        raise CalibrationError("ecu: expected an 'ecu' section in the configuration, got none")
    try:
        return _build(tree["ecu"])
    except KeyError as err:
        raise CalibrationError(f"ecu: missing key {err} in the calibration tree") from None


def _build(ecu: Mapping[str, Any]) -> EcuCalibration:
    fuel, inj, spark, ego, idle = ecu["fuel"], ecu["injector"], ecu["spark"], ecu["ego"], ecu["idle"]
    if ecu["fuel_mode"] not in FUEL_MODES:
        raise CalibrationError(
            f"ecu.fuel_mode: expected one of {', '.join(FUEL_MODES)}, got {ecu['fuel_mode']!r}"
        )
    if not (0.0 < fuel["transient"]["fast_fraction"] <= 1.0):
        raise CalibrationError(
            "ecu.fuel.transient.fast_fraction: expected a fraction in (0, 1], got "
            f"{fuel['transient']['fast_fraction']!r}"
        )
    cal = EcuCalibration(
        period_s=float(ecu["period_s"]),
        fuel_mode=str(ecu["fuel_mode"]),
        trigger=str(ecu["trigger"]),
        displacement_m3=float(ecu["engine"]["displacement_m3"]),
        cylinders=int(ecu["engine"]["cylinders"]),
        gas_constant_j_kg_k=float(ecu["engine"]["gas_constant_j_kg_k"]),
        target_af=float(fuel["target_af"]),
        min_speed_rpm=float(fuel["min_speed_rpm"]),
        rev_limit_rpm=float(fuel["rev_limit_rpm"]),
        rev_limit_hysteresis_rpm=float(fuel["rev_limit_hysteresis_rpm"]),
        volumetric_efficiency=_table2d(fuel["volumetric_efficiency"],
                                       "ecu.fuel.volumetric_efficiency"),
        transient_enabled=bool(fuel["transient"]["enabled"]),
        fast_fraction=float(fuel["transient"]["fast_fraction"]),
        slow_tau_s=float(fuel["transient"]["slow_tau_s"]),
        injector_model=str(inj["model"]),
        injector_inverse=_injector_inverse(inj["fuel_per_pulse"]),
        injector_flow_g_s=float(inj["flow_g_s"]),
        injector_dead_time_ms=float(inj["dead_time_ms"]),
        max_pulse_width_ms=float(inj["max_pulse_width_ms"]),
        max_duty=float(inj["max_duty"]),
        soi_to_ivc_deg=float(inj["soi_to_ivc_deg"]),
        mbt_spark=_table2d(spark["mbt_spark"], "ecu.spark.mbt_spark"),
        egr_spark_correction=_table1d(spark["egr_correction"], "egr_pct", "spark_deg",
                                      "ecu.spark.egr_correction"),
        min_advance_deg=float(spark["min_advance_deg"]),
        max_advance_deg=float(spark["max_advance_deg"]),
        egr_schedule=_table2d(ecu["egr"]["schedule"], "ecu.egr.schedule"),
        ego=EgoTrim(bool(ego["enabled"]), **_floats(ego, EgoTrim)),
        idle=IdleControl(bool(idle["enabled"]), **_floats(idle, IdleControl)),
        inputs=_input_limits(ecu["inputs"]),
        diagnosis=DiagnosisCalibration.from_mapping(ecu.get("diagnosis")),
    )
    _cross_check(cal)
    return cal
