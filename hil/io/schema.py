"""Schema of the ``sensors`` section (owned by ``hil/io``): transfer functions, lags, ADC, EGO.

Every analog sensor is a voltage that an ADC of ``adc_bits`` bits over ``sensors.adc.vref_v``
quantises; the raw count travels on CAN (``dbc/hil_engine.dbc``, whose factor is one LSB). A
resolution the DBC cannot carry is rejected when the codec is built
(:func:`hil.can.resolution.check_resolution`).
"""

from __future__ import annotations

from typing import Any

from hil.config.fields import Choice, Flag, Int, Num

TAU = Num(0.0, 10.0, unit="s")  # 0 = no lag
VOLT = Num(0.0, 30.0, unit="V")
BITS = Int(1, 24, unit="bits")

#: a linear pressure sensor: V = v_lo + (v_hi - v_lo) * (P - p_lo) / (p_hi - p_lo)
_PRESSURE: dict[str, Any] = {
    "tau_s": TAU,
    "p_lo_kpa": Num(0.0, 1000.0, unit="kPa"),
    "p_hi_kpa": Num(0.0, 1000.0, unit="kPa", lo_open=True),
    "v_lo_v": VOLT,
    "v_hi_v": VOLT,
    "adc_bits": BITS,
}

SENSORS: dict[str, Any] = {
    "adc": {
        "vref_v": Num(0.0, 30.0, unit="V", lo_open=True),
        "noise": Flag(),  # uniform dither of +-1/2 LSB before quantisation
    },
    "map": dict(_PRESSURE),
    "baro": dict(_PRESSURE),
    "maf": {
        "tau_s": TAU,
        "v_zero_v": VOLT,  # V at zero flow
        "v_span_v": VOLT,  # V rise at full_scale_kg_s: V = v_zero + v_span * sqrt(mdot / full_scale)
        "full_scale_kg_s": Num(0.0, 10.0, unit="kg/s", lo_open=True),
        "adc_bits": BITS,
        "linearised_lsb_g_s": Num(0.0, 100.0, unit="g/s", lo_open=True),  # MassAirFlow resolution
    },
    "tps": {
        "angle_lo_deg": Num(-90.0, 180.0, unit="deg"),
        "angle_hi_deg": Num(-90.0, 180.0, unit="deg"),
        "v_lo_v": VOLT,
        "v_hi_v": VOLT,
        "adc_bits": BITS,
    },
    "speed": {
        "mode": Choice(("exact", "firing_average")),
        "firing_interval_deg": Num(0.0, 720.0, unit="deg", lo_open=True),
        "lsb_rpm": Num(0.0, 100.0, unit="rpm", lo_open=True),
    },
    "ego": {
        "mix_tau_s": TAU,
        "lean_to_rich_tau_s": TAU,
        "rich_to_lean_tau_s": TAU,
        "v_lean_v": VOLT,
        "v_rich_v": VOLT,
        "slope_per_lambda": Num(0.0, 10000.0, lo_open=True),
        "adc_bits": BITS,
        "wideband_tau_s": TAU,  # a wideband sensor's own lag, when the map sends lambda/AFR
    },
    "temperature": {  # manifold, coolant and ambient temperature: digital, lsb and offset as in the DBC
        "tau_s": TAU,
        "lsb_k": Num(0.0, 100.0, unit="K", lo_open=True),
        "offset_degc": Num(-273.15, 1000.0, unit="degC"),
    },
}

__all__ = ["SENSORS"]
