"""Schema of the ``actuators`` section (owned by ``hil/io``): injector, IAC, EGR, ignition, open loop.

It builds :class:`hil.io.actuators.ActuatorModel` (the limits a command is clamped to, the
injector and IAC tables, the EGR orifices). The plant reads two parts of it as well: the
injector table (:func:`hil.engine.params.params_from_config`, for the ideal fuelling of
plant-only runs) and ``open_loop`` (:func:`hil.engine.model.default_inputs`, the actuator
positions when no ECU drives them). Cross-checks (min <= max) are done by ``ActuatorModel``.
"""

from __future__ import annotations

from typing import Any

from hil.config.fields import Custom, Int, Num, NumList, Table1D, config_error


def _spark_mode(value: Any, path: str, origin: str) -> float | str:
    """``"mbt"`` or a fixed advance in degrees BTDC."""
    if value == "mbt":
        return "mbt"
    if isinstance(value, int | float) and not isinstance(value, bool) and -30 <= value <= 70:
        return float(value)
    raise config_error(origin, path, '"mbt" or a fixed advance in [-30, 70] deg BTDC', value)


ACTUATORS: dict[str, Any] = {
    "injector": {
        "fuel_per_pulse": Table1D("pulse_width_ms", "fuel_mg", Num(0.0, 200.0), Num(0.0, 1000.0)),
        "min_pulse_width_ms": Num(0.0, 200.0, unit="ms"),
        "max_pulse_width_ms": Num(0.0, 200.0, unit="ms", lo_open=True),
        "soi_to_ivc_min_deg": Num(0.0, 720.0, unit="deg"),
        "soi_to_ivc_max_deg": Num(0.0, 720.0, unit="deg"),
    },
    "iac": {
        "full_travel_counts": Int(1, 10000, unit="counts"),
        "flow": Table1D("position_counts", "flow_g_s", Num(0.0, 10000.0), Num(0.0, 200.0)),
    },
    "egr": {
        "orifice_cda_mm2": NumList(Num(0.0, 2000.0, unit="mm^2"), min_len=1),
    },
    "ignition": {
        "min_advance_deg": Num(-60.0, 70.0, unit="deg"),
        "max_advance_deg": Num(-60.0, 90.0, unit="deg"),
    },
    "open_loop": {
        "iac_pct": Num(0.0, 100.0, unit="%"),
        "egr_pct": Num(0.0, 100.0, unit="%"),
        "soi_to_ivc_deg": Num(0.0, 720.0, unit="deg"),
        "target_af": Num(5.0, 30.0),
        "spark": Custom(_spark_mode),
    },
}

__all__ = ["ACTUATORS"]
