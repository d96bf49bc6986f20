"""Schema of the plant's sections: ``ambient``, ``engine`` and ``disturbances`` (owned by ``hil/engine``).

They build the plant's parameter record :class:`hil.engine.params.EngineParams`
(:func:`~hil.engine.params.params_from_config`, which also reads ``actuators.injector``) and its
open-loop inputs (:func:`hil.engine.model.default_inputs`). ``engine.step_s`` is the Euler step
of offline and lockstep runs (:func:`hil.runner.offline.simulate`); a real-time run steps once
per tick, ``realtime.period_s``. Two of the three ``disturbances`` are read by ``hil/io`` (the
injector flow and the MAF gain errors), but they are errors of the plant the ECU does not know
of, so they sit with it. The actuators' schema is :mod:`hil.io.actuator_schema`.

This module needs only the generic field types of :mod:`hil.config.fields`; the whole schema
is put together in :mod:`hil.config.schema`.
"""

from __future__ import annotations

from typing import Any

from hil.config.fields import Int, Num, Table1D, Table2D

POS = Num(0.0, None, lo_open=True)
FRACTION = Num(0.0, 1.0)
SPEED_AXIS = Num(0.0, 20000.0, unit="rpm")
MAP_AXIS = Num(0.0, 400.0, unit="kPa", lo_open=True)


def _map2d(z: Num) -> Table2D:
    return Table2D("speed_rpm", "map_kpa", x_range=SPEED_AXIS, y_range=MAP_AXIS, z_range=z)


AMBIENT: dict[str, Any] = {
    "pressure_kpa": Num(20.0, 120.0, unit="kPa"),
    "temperature_k": Num(220.0, 340.0, unit="K"),
    "std_pressure_kpa": Num(20.0, 120.0, unit="kPa"),
    "std_temperature_k": Num(220.0, 340.0, unit="K"),
}

#: the steps :class:`hil.engine.model.EngineModel` accepts (``DT_MIN_S``, ``DT_MAX_S``): below,
#: the delay rings grow large; above, Euler loses the manifold
STEP = Num(1e-6, 5e-3, unit="s")

ENGINE: dict[str, Any] = {
    "displacement_m3": Num(1e-4, 2e-2, unit="m^3"),
    "cylinders": Int(1, 16),
    "inertia_kg_m2": Num(0.0, 10.0, unit="kg m^2", lo_open=True),
    "gas_constant_j_kg_k": Num(200.0, 400.0, unit="J/(kg K)"),
    "fuel_lhv_j_kg": Num(1e6, 1.5e8, unit="J/kg"),
    "af_stoich": Num(1.0, 40.0),
    "coolant_temperature_k": Num(220.0, 420.0, unit="K"),
    "min_map_kpa": Num(0.0, 50.0, unit="kPa", lo_open=True),
    "max_map_kpa": Num(100.0, 1000.0, unit="kPa"),
    "throttle": {
        "bore_m": Num(0.005, 0.2, unit="m"),
        "discharge_coefficient": Num(0.0, 1.2, lo_open=True),
        "extra_leak_area_m2": Num(0.0, 1e-3, unit="m^2"),
        "characteristic": Table1D("angle_deg", "tc", Num(0.0, 90.0, unit="deg"), FRACTION),
        "pressure_ratio_influence": Table1D("pressure_ratio", "pri", FRACTION, FRACTION),
    },
    "manifold": {
        "volume_m3": Num(1e-5, 0.1, unit="m^3", lo_open=True),
        "temperature_k": Num(220.0, 420.0, unit="K"),
    },
    "fuel": {
        "fast_fraction": FRACTION,
        "slow_tau_s": Num(0.0, 10.0, unit="s", lo_open=True),
        "cmd_to_soi_deg": Num(0.0, 720.0, unit="deg"),
    },
    "torque": {
        "induction_to_power_deg": Num(0.0, 1440.0, unit="deg"),
        "spark_influence": Table1D("spark_offset_deg", "si", Num(-90.0, 90.0), Num(0.0, 1.5)),
        "af_influence": Table1D("af", "afi", Num(1.0, 60.0), Num(0.0, 1.5)),
        "egr_mbt_correction": Table1D("egr_fraction", "spark_deg", FRACTION, Num(-20.0, 60.0)),
        "fuel_conversion_efficiency": _map2d(Num(0.0, 0.6)),
        "mbt_spark": _map2d(Num(-20.0, 70.0, unit="deg")),
        "friction_pumping": _map2d(Num(-500.0, 2000.0, unit="N m")),
    },
    "volumetric_efficiency": _map2d(Num(0.0, 1.5)),
    "exhaust": {
        "back_pressure_kpa_s2_kg2": Num(0.0, 1e5, unit="kPa/(kg/s)^2"),
        "back_pressure_ref_temp_k": POS,
        "ego_event_delay_deg": Num(0.0, 1440.0, unit="deg"),
        "ego_transport_delay_s": Num(0.0, 1.0, unit="s"),
        "temperature": _map2d(Num(250.0, 1500.0, unit="K")),
    },
    "step_s": STEP,
}

DISTURBANCES: dict[str, Any] = {
    "injector_flow_scale": Num(0.0, 5.0, lo_open=True),
    "maf_gain_scale": Num(0.0, 5.0, lo_open=True),
    "vacuum_leak_area_m2": Num(0.0, 1e-3, unit="m^2"),
}

__all__ = ["AMBIENT", "DISTURBANCES", "ENGINE", "STEP"]
