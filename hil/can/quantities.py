"""The quantities of the HIL <-> ECU contract, their units, and the map of the shipped DBC.

What :mod:`hil.can.signal_map` resolves a map against: the sensor, status and command quantities
(each kept in one unit, the unit in its name), the keys a map may use, and :data:`DEFAULT_MAP`
for ``dbc/hil_engine.dbc``. Import them from :mod:`hil.can.signal_map`, which re-exports them.
"""

from __future__ import annotations

from typing import Any, Final

from hil.can.dtc import DIAGNOSIS

#: HIL -> ECU sensor quantities and their units (the reference ECU's input names)
SENSORS: Final[dict[str, str]] = {
    "speed_rpm": "rpm",
    "map_kpa": "kPa",
    "maf_g_s": "g/s",
    "maf_v": "V",
    "throttle_deg": "deg",
    "ego_v": "V",  # narrowband (switching) EGO voltage
    "ego_lambda": "lambda",  # wideband EGO, as lambda ...
    "ego_afr": "AFR",  # ... or as air/fuel ratio
    "manifold_temp_degc": "degC",
    "coolant_temp_degc": "degC",
    "ambient_temp_degc": "degC",
    "baro_kpa": "kPa",
}
#: at most one EGO quantity per map
EGO_QUANTITIES: Final = ("ego_v", "ego_lambda", "ego_afr")

#: HIL -> ECU status quantities (counts and flags, no unit)
STATUS: Final[dict[str, str]] = {
    "tick_count": "",
    "overrun_count": "",
    "fail_safe": "",
    "engine_stalled": "",
    "rejected_frames": "",
}

#: ECU -> HIL command quantities and their units, in the order of ``hil.io.actuators.Commands``
#: (the one ordering of the commands in hil)
COMMANDS: Final[dict[str, str]] = {
    "pulse_width_ms": "ms",
    "soi_to_ivc_deg": "deg",
    "spark_adv_deg": "deg",
    "egr_pct": "%",
    "iac_pct": "%",
}

SECTIONS: Final = {"sensors": SENSORS, "status": STATUS, "commands": COMMANDS,
                   "diagnosis": DIAGNOSIS}
FRAME_KEYS: Final = ("alive_counter", "period_ms", "e2e")
TARGET_KEYS: Final = ("signal", "unit", "page")

#: the map of the shipped ``dbc/hil_engine.dbc`` (its ``diagnosis`` section: hil.can.dtc)
DEFAULT_MAP: Final[dict[str, Any]] = {
    "nodes": {"hil": "HIL", "ecu": "ECU"},
    "sensors": {
        "speed_rpm": "HIL_Engine1.EngineSpeed",
        "map_kpa": "HIL_Engine1.ManifoldPressure",
        "maf_g_s": "HIL_Engine1.MassAirFlow",
        "throttle_deg": "HIL_Engine1.ThrottlePosition",
        "maf_v": "HIL_Engine1.MafSensorVoltage",
        "ego_v": "HIL_Engine2.EgoVoltage",
        "manifold_temp_degc": "HIL_Engine2.ManifoldTemp",
        "coolant_temp_degc": "HIL_Engine2.CoolantTemp",
        "ambient_temp_degc": "HIL_Engine2.AmbientTemp",
        "baro_kpa": "HIL_Engine2.BaroPressure",
    },
    "status": {
        "tick_count": "HIL_Status.TickCount",
        "overrun_count": "HIL_Status.OverrunCount",
        "fail_safe": "HIL_Status.FailSafeActive",
        "engine_stalled": "HIL_Status.EngineStalled",
        "rejected_frames": "HIL_Status.RejectedFrames",
    },
    "commands": {
        "pulse_width_ms": "ECU_Command.InjectorPulseWidth",
        "soi_to_ivc_deg": "ECU_Command.SoiToIvc",
        "spark_adv_deg": "ECU_Command.SparkAdvance",
        "egr_pct": "ECU_Command.EgrValveCmd",
        "iac_pct": "ECU_Command.IacValveCmd",
    },
    "frames": {
        "HIL_Engine1": {"alive_counter": "Engine1Counter"},
        "HIL_Engine2": {"alive_counter": "Engine2Counter"},
        "HIL_Status": {"alive_counter": "StatusCounter"},
        "ECU_Command": {"alive_counter": "AliveCounter"},
    },
}
