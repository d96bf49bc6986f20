"""What the reference ECU reads and writes, in engineering units (the DBC's scaled values).

:class:`EcuInputs` holds the sensor values as decoded from HIL_Engine1/HIL_Engine2 (counts already
turned into units by the DBC factor and offset) and the age of each frame. :class:`EcuOutputs`
holds the actuator commands of ECU_Command plus the controller's internal variables, which a test
or a log can read. Both are ``NamedTuple``: immutable, cheap to build every step, ``_asdict()``.
"""

from __future__ import annotations

from typing import Final, NamedTuple

# ---- fault bits of EcuOutputs.faults (input conditioning) ---------------------------------------
FAULT_ENGINE1_STALE: Final = 1 << 0  # no HIL_Engine1 within ecu.inputs.timeout_s
FAULT_ENGINE2_STALE: Final = 1 << 1  # no HIL_Engine2 within ecu.inputs.timeout_s
FAULT_SPEED: Final = 1 << 2  # EngineSpeed outside ecu.inputs.speed_rpm
FAULT_MAP: Final = 1 << 3  # ManifoldPressure outside ecu.inputs.map_kpa
FAULT_MAF: Final = 1 << 4  # MassAirFlow outside ecu.inputs.maf_g_s
FAULT_TPS: Final = 1 << 5  # ThrottlePosition outside ecu.inputs.throttle_deg
FAULT_EGO: Final = 1 << 6  # the EGO outside ecu.inputs.ego_v (narrowband) or .ego_lambda (wideband)
FAULT_MAT: Final = 1 << 7  # ManifoldTemp outside ecu.inputs.manifold_temp_degc
FAULT_ECT: Final = 1 << 8  # CoolantTemp outside ecu.inputs.coolant_temp_degc

FAULT_NAMES: Final = (
    "engine1_stale",
    "engine2_stale",
    "speed",
    "map",
    "maf",
    "tps",
    "ego",
    "manifold_temp",
    "coolant_temp",
)


def fault_names(faults: int) -> list[str]:
    """The names of the fault bits set in ``faults``."""
    return [name for bit, name in enumerate(FAULT_NAMES) if faults & (1 << bit)]


class EcuInputs(NamedTuple):
    """Sensor values as the ECU sees them on CAN, in engineering units.

    The EGO is ``ego_v`` (narrowband volts) or ``ego_lambda`` (wideband), whichever the signal
    map carries; an AFR signal arrives as lambda (divided by ``ecu.ego.stoich_afr``).

    ``engine1_age_s`` / ``engine2_age_s`` are the ages of the latest HIL_Engine1 / HIL_Engine2
    frame (``inf`` before the first one); the controller treats a frame older than
    ``ecu.inputs.timeout_s`` as stale.
    """

    speed_rpm: float = 0.0
    map_kpa: float = 101.3
    maf_g_s: float = 0.0
    throttle_deg: float = 0.0
    maf_v: float = 1.0
    ego_v: float = 0.45
    ego_lambda: float = 1.0  # a wideband EGO (the map's ego_lambda, or ego_afr / stoich_afr)
    manifold_temp_degc: float = 27.0
    coolant_temp_degc: float = 90.0
    ambient_temp_degc: float = 25.0
    baro_kpa: float = 101.3
    engine1_age_s: float = 0.0
    engine2_age_s: float = 0.0


class EcuOutputs(NamedTuple):
    """One controller step: the ECU_Command values and the variables behind them."""

    pulse_width_ms: float  # InjectorPulseWidth, including the dead time; 0 = no injection
    spark_adv_deg: float  # SparkAdvance, deg BTDC
    soi_to_ivc_deg: float  # SoiToIvc
    egr_pct: float  # EgrValveCmd
    iac_pct: float  # IacValveCmd
    air_g_s: float  # air flow the fuel is computed from (MAF or speed-density)
    fuel_desired_g_s: float  # air/target_af * EGO multiplier: what should reach the cylinders
    fuel_cmd_g_s: float  # injector flow after transient compensation and fuel cut
    fuel_per_pulse_mg: float  # fuel_cmd as mass per injection
    film_est_g_s: float  # the ECU's estimate of the slow (film) fuel flow mdot_fs1
    ego_multiplier: float  # closed-loop fuel multiplier (1 = open loop)
    idle_active: bool  # the idle-speed PI drives the IAC
    ego_active: bool  # the EGO trim integrates
    fuel_cut: bool  # rev limit, no speed signal, or stale speed frame
    faults: int  # FAULT_* bits of the input conditioning
