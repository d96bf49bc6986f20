"""The diagnosis calibration (``ecu.diagnosis``), the DTC list and the SAE J2012 DTC number.

Every limit is in the ECU's units (what it decodes from CAN), derived from the shipped sensor
transfer functions (``configs/v6_3800.yaml`` ``sensors``); ``docs/faults.md`` explains each one.
A limit sits between the farthest value a healthy sensor gives and the value a wire fault gives
(0 V or Vref at the ADC input), so neither noise nor a healthy extreme can reach it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from hil.can.dtc import DTC_CODES, DTC_COLUMNS, DTCS, dtc_code, dtc_number
from hil.errors import ConfigError

#: the DTC list and the J2012 number live with the CAN contract (the HIL decodes ECU_Diag too)
__all__ = ["DTCS", "DTC_CODES", "DTC_COLUMNS", "DiagnosisCalibration", "dtc_code", "dtc_number"]


@dataclass(frozen=True)
class DiagnosisCalibration:
    """``ecu.diagnosis``: debounce, range limits, plausibility and substitutes. Ranges are
    ``(low, high)``: below low sets the "low" code, above high the "high" code (for temperatures
    the "low" code is the *hot* reading: the NTC voltage is low when hot)."""

    enabled: bool = True
    debounce_s: float = 0.1  # a condition must hold this long to set its code
    heal_s: float = 1.0  # ... and be absent this long to heal it
    # MAP 0.25 + 4.5 (P - 10)/95 V: 0.15 V = 7.9 kPa, 4.85 V = 107.1 kPa; a wire fault reads
    # 4.72 kPa (0 V) or 110.3 kPa (5 V), a healthy sensor 10-105 kPa (0.25-4.75 V)
    map_kpa: tuple[float, float] = (7.9, 107.1)
    baro_kpa: tuple[float, float] = (7.9, 107.1)  # the same sensor type as MAP
    # MAF 1 + 4 sqrt(mdot/250 g/s): zero flow reads 1.0 V, 246 g/s (beyond the 235 g/s of WOT at
    # the 7000 rpm limit) 4.97 V; the voltage is on CAN (MafSensorVoltage), so check that
    maf_v: tuple[float, float] = (0.5, 4.97)
    # TPS 0.5 + 4 alpha/90: 0.25 V = -5.6 deg, 4.75 V = 95.6 deg; 0 V reads -11.25, 5 V 101.25
    throttle_deg: tuple[float, float] = (-5.6, 95.6)
    # EGO 0.1 V lean to 0.9 V rich (8-bit, 19.6 mV): < 0.03 V is codes 0-1 (a short to ground,
    # lean reads code 5), > 1.1 V is beyond any zirconia cell
    ego_v: tuple[float, float] = (0.03, 1.1)
    # temperatures: 1 K steps from -40 degC; an open NTC reads -40 (Vref), a short 215 (0 V)
    manifold_temp_degc: tuple[float, float] = (-39.5, 150.0)
    coolant_temp_degc: tuple[float, float] = (-39.5, 150.0)
    ambient_temp_degc: tuple[float, float] = (-39.5, 100.0)
    # P0335: speed below this while the engine visibly runs (manifold vacuum or air flow)
    speed_lost_rpm: float = 50.0
    running_vacuum_ratio: float = 0.9  # MAP below this times baro: the engine pumps
    running_maf_g_s: float = 2.0  # or this much air flows
    # P0336: a jump larger than any the crank can make in one step (300 N m / 0.10 kg m^2 is
    # ~140 rpm per 5 ms), remembered for jump_hold_s so sporadic jumps hold the condition
    speed_jump_rpm: float = 500.0
    speed_jump_hold_s: float = 0.2
    # P0101: MAF / speed-density outside this ratio, above plausibility_min_rpm, for this long
    plausibility_ratio: tuple[float, float] = (0.6, 1.6)
    plausibility_min_rpm: float = 500.0
    plausibility_debounce_s: float = 1.0
    # U-codes: a frame older than this is lost (the ECU's own stale limit is ecu.inputs.timeout_s)
    frame_timeout_s: float = 0.05
    # substitutes
    default_coolant_temp_degc: float = 90.0
    default_manifold_temp_degc: float = 27.0
    default_ambient_temp_degc: float = 25.0
    default_baro_kpa: float = 101.325
    # the MAP estimate: MAP = baro * ratio(speed, TPS), bilinear in this table (rows speed)
    map_model_speed_rpm: tuple[float, ...] = (0.0, 700.0, 1500.0, 2500.0, 4000.0, 6000.0)
    map_model_throttle_deg: tuple[float, ...] = (0.0, 2.0, 5.0, 10.0, 20.0, 40.0, 90.0)
    map_model_ratio: tuple[tuple[float, ...], ...] = (
        (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        (0.33, 0.45, 0.75, 0.95, 0.98, 0.99, 0.99),
        (0.25, 0.32, 0.52, 0.82, 0.96, 0.98, 0.99),
        (0.22, 0.27, 0.40, 0.66, 0.92, 0.97, 0.98),
        (0.20, 0.23, 0.31, 0.50, 0.83, 0.95, 0.97),
        (0.18, 0.20, 0.25, 0.39, 0.70, 0.91, 0.95),
    )
    mil_codes: int = 3  # how many codes the diagnostic frame carries

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None) -> DiagnosisCalibration:
        """The calibration from an ``ecu.diagnosis`` section; missing keys keep their defaults.

        :raises ConfigError: ``ecu.diagnosis.<key> = <value>: expected <what>``.
        """
        if mapping is None:
            return cls()
        if not isinstance(mapping, Mapping):
            raise ConfigError(f"ecu.diagnosis = {mapping!r}: expected a mapping")
        known = {f.name: f for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, value in mapping.items():
            if key not in known:
                raise ConfigError(f"ecu.diagnosis.{key}: unknown key (expected one of "
                                  f"{', '.join(known)})")
            values[key] = _convert(key, value, getattr(cls(), key))
        cal = cls(**values)
        _cross_check(cal)
        return cal


def _bad(key: str, value: Any, expected: str) -> ConfigError:
    return ConfigError(f"ecu.diagnosis.{key} = {value!r}: expected {expected}")


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _convert(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _bad(key, value, "true or false")
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 3:
            raise _bad(key, value, "an integer in 0..3")
        return value
    if isinstance(default, float):
        if not _finite(value) or value < 0:
            raise _bad(key, value, "a number >= 0")
        return float(value)
    if key == "map_model_ratio":
        if (not isinstance(value, list | tuple) or not value
                or not all(isinstance(r, list | tuple) and all(_finite(x) and x > 0 for x in r)
                           for r in value)):
            raise _bad(key, value, "a list of rows of numbers > 0")
        return tuple(tuple(float(x) for x in r) for r in value)
    if len(default) == 2 and key not in ("map_model_speed_rpm", "map_model_throttle_deg"):
        if (not isinstance(value, list | tuple) or len(value) != 2
                or not all(_finite(x) for x in value) or not value[0] < value[1]):
            raise _bad(key, value, "[low, high] with low < high")
        return (float(value[0]), float(value[1]))
    if (not isinstance(value, list | tuple) or len(value) < 2
            or not all(_finite(x) for x in value)
            or not all(a < b for a, b in itertools.pairwise(value))):
        raise _bad(key, value, "at least 2 increasing numbers")
    return tuple(float(x) for x in value)


def _cross_check(cal: DiagnosisCalibration) -> None:
    rows, cols = len(cal.map_model_speed_rpm), len(cal.map_model_throttle_deg)
    if len(cal.map_model_ratio) != rows or any(len(r) != cols for r in cal.map_model_ratio):
        raise ConfigError(
            f"ecu.diagnosis.map_model_ratio: expected {rows} rows of {cols} values "
            f"(map_model_speed_rpm x map_model_throttle_deg), got "
            f"{[len(r) for r in cal.map_model_ratio]}")
