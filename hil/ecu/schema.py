"""Schema of the ``ecu`` section: the reference ECU's own calibration (owned by ``hil/ecu``).

It builds :class:`hil.ecu.calibration.EcuCalibration` (:func:`~hil.ecu.calibration_from_config`).

The ECU has its own copies of everything it assumes about the engine (displacement, VE and MBT
tables, injector slope and dead time, wall-film estimates), so it can be mis-calibrated against
the plant on purpose. Cross-checks between keys (table axes covering the sensor ranges, dead
time below the maximum pulse width, ...) are done by :func:`hil.ecu.calibration_from_config`.
This module needs only the generic field types of :mod:`hil.config.fields`.
"""

from __future__ import annotations

from typing import Any

from hil.config.fields import Choice, Custom, Flag, Int, Num, NumList, Table1D, Table2D
from hil.errors import ConfigError

_FRACTION = Num(0.0, 1.0)
_PCT = Num(0.0, 100.0, unit="%")
_SPEED_AXIS = Num(0.0, 20000.0, unit="rpm")
_MAP_AXIS = Num(0.0, 400.0, unit="kPa", lo_open=True)


def _map2d(z: Num) -> Table2D:
    return Table2D("speed_rpm", "map_kpa", x_range=_SPEED_AXIS, y_range=_MAP_AXIS, z_range=z)


def _range(unit: str, lo: float, hi: float) -> NumList:
    """A plausibility range ``[low, high]`` of one sensor input."""
    return NumList(Num(lo, hi, unit=unit), min_len=2, increasing=True)


def _diagnosis(value: Any, path: str, origin: str) -> dict[str, Any]:
    """``ecu.diagnosis``: null (every default) or a mapping checked by the ECU's own
    :meth:`~hil.ecu.diagnosis_cal.DiagnosisCalibration.from_mapping` (its keys and limits live
    with the diagnosis, docs/faults.md)."""
    from hil.ecu.diagnosis_cal import DiagnosisCalibration  # the ECU owns the section's keys

    try:
        DiagnosisCalibration.from_mapping(value)
    except ConfigError as err:
        raise ConfigError(f"{origin}: {err}") from None
    return dict(value or {})


ECU: dict[str, Any] = {
    "period_s": Num(0.0005, 0.1, unit="s"),
    "fuel_mode": Choice(("ams", "speed-density")),
    "trigger": Choice(("timer", "frame")),
    "engine": {
        "displacement_m3": Num(1e-4, 2e-2, unit="m^3"),
        "cylinders": Int(1, 16),
        "gas_constant_j_kg_k": Num(200.0, 400.0, unit="J/(kg K)"),
    },
    "fuel": {
        "target_af": Num(5.0, 30.0),
        "min_speed_rpm": Num(0.0, 2000.0, unit="rpm"),
        "rev_limit_rpm": Num(500.0, 20000.0, unit="rpm"),
        "rev_limit_hysteresis_rpm": Num(0.0, 2000.0, unit="rpm"),
        "volumetric_efficiency": _map2d(Num(0.0, 1.5)),
        "transient": {
            "enabled": Flag(),
            "fast_fraction": Num(0.0, 1.0, lo_open=True),
            "slow_tau_s": Num(0.0, 10.0, unit="s", lo_open=True),
        },
    },
    "injector": {
        "model": Choice(("linear", "table")),
        "flow_g_s": Num(0.0, 100.0, unit="g/s", lo_open=True),
        "dead_time_ms": Num(0.0, 20.0, unit="ms"),
        "max_pulse_width_ms": Num(0.0, 65.5, unit="ms", lo_open=True),
        "max_duty": Num(0.0, 1.0, lo_open=True),
        "soi_to_ivc_deg": Num(0.0, 720.0, unit="deg"),
        "fuel_per_pulse": Table1D("pulse_width_ms", "fuel_mg", Num(0.0, 200.0, unit="ms"),
                                  Num(0.0, 1000.0, unit="mg")),
    },
    "spark": {
        "mbt_spark": _map2d(Num(-20.0, 70.0, unit="deg")),
        "egr_correction": Table1D("egr_pct", "spark_deg", _PCT, Num(-20.0, 60.0)),
        "min_advance_deg": Num(-20.0, 70.0, unit="deg"),
        "max_advance_deg": Num(-20.0, 90.0, unit="deg"),
    },
    "egr": {
        "schedule": _map2d(_PCT),
    },
    "ego": {
        "enabled": Flag(),
        "switch_voltage_v": Num(0.0, 5.0, unit="V", lo_open=True),
        "proportional": Num(0.0, 0.5),
        "integral_per_s": Num(0.0, 10.0, unit="1/s"),
        "integral_limit": Num(0.0, 0.9),
        "min_coolant_degc": Num(-40.0, 150.0, unit="degC"),
        "min_speed_rpm": Num(0.0, 20000.0, unit="rpm"),
        "enable_delay_s": Num(0.0, 600.0, unit="s"),
        "max_throttle_rate_deg_s": Num(0.0, 10000.0, unit="deg/s", lo_open=True),
        "throttle_filter_s": Num(0.0, 10.0, unit="s", lo_open=True),
        "transient_hold_s": Num(0.0, 60.0, unit="s"),
        "stoich_afr": Num(1.0, 40.0),
        "wideband_kp": Num(0.0, 10.0),
        "wideband_ki_per_s": Num(0.0, 100.0, unit="1/s"),
    },
    "idle": {
        "enabled": Flag(),
        "target_rpm": Num(100.0, 3000.0, unit="rpm"),
        "throttle_threshold_deg": Num(-10.0, 90.0, unit="deg"),
        "feed_forward_pct": _PCT,
        "kp_pct_per_rpm": Num(0.0, 10.0, unit="%/rpm"),
        "ki_pct_per_rpm_s": Num(0.0, 100.0, unit="%/(rpm s)"),
        "integral_band_rpm": Num(0.0, 20000.0, unit="rpm"),
        "max_close_rate_pct_s": Num(0.0, 1e6, unit="%/s", lo_open=True),
        "min_pct": _PCT,
        "max_pct": _PCT,
        "hold_pct": _PCT,
    },
    "inputs": {
        "timeout_s": Num(0.0, 10.0, unit="s", lo_open=True),
        "speed_rpm": _range("rpm", 0.0, 20000.0),
        "map_kpa": _range("kPa", 0.0, 400.0),
        "maf_g_s": _range("g/s", 0.0, 1000.0),
        "throttle_deg": _range("deg", -20.0, 110.0),
        "ego_v": _range("V", 0.0, 5.0),
        "ego_lambda": _range("lambda", 0.0, 100.0),
        "manifold_temp_degc": _range("degC", -40.0, 215.0),
        "coolant_temp_degc": _range("degC", -40.0, 215.0),
        "default_manifold_temp_degc": Num(-40.0, 215.0, unit="degC"),
    },
    "diagnosis": Custom(_diagnosis),
}

__all__ = ["ECU"]
