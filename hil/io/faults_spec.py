"""The sensor and actuator fault catalogue and its validation (the non-``can.*`` scenario faults).

A scenario's one ``faults:`` list is split by :func:`hil.can.bus_faults_schedule.parse_can_faults`
into the ``can.*`` faults and the ``(index, entry)`` pairs of every other target;
:func:`parse_io_faults` takes those pairs, so error messages keep the entry's index in the list::

    faults:
      - {at_s: 1.5, until_s: 3.0, target: sensors.map, kind: short_to_ground}
      - {at_s: 2.0, target: actuators.egr, kind: stuck, value_pct: 40}

A fault is active on ``[at_s, until_s)`` (``until_s`` omitted: to the end of the run), as the bus
faults are. The catalogue with every parameter and what the ECU sees is in ``docs/faults.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Final

from hil.can.fault_entry import REQUIRED, parse_entry, parse_value
from hil.errors import ConfigError

# ---- the FIU channel array v (float64[N_FIU]) one call of the injector works on ---------------
# the five ADC inputs in the order of hil.io.sensor_kernel.A_* (volts at the ADC input), the
# three temperature inputs as the NTC divider voltage (docs/faults.md), and the speed in rpm
F_MAP: Final = 0
F_BARO: Final = 1
F_MAF: Final = 2
F_TPS: Final = 3
F_EGO: Final = 4
F_MANIFOLD_AIR: Final = 5
F_COOLANT: Final = 6
F_AMBIENT: Final = 7
F_SPEED: Final = 8
N_FIU: Final = 9

#: analog sensor target -> (FIU channel, default pull of an open circuit)
ANALOG_TARGETS: Final[dict[str, tuple[int, str]]] = {
    # the MAP, MAF, TPS, baro and EGO signal inputs have a pull-down (an open wire reads 0 V, the
    # "circuit low" code, as on GM-style ECUs); the NTC inputs are the lower leg of a divider
    # from Vref, so an open NTC reads Vref (the coldest temperature, "circuit high")
    "sensors.map": (F_MAP, "down"),
    "sensors.baro": (F_BARO, "down"),
    "sensors.maf": (F_MAF, "down"),
    "sensors.tps": (F_TPS, "down"),
    "sensors.ego": (F_EGO, "down"),
    "sensors.manifold_air": (F_MANIFOLD_AIR, "up"),
    "sensors.coolant": (F_COOLANT, "up"),
    "sensors.ambient": (F_AMBIENT, "up"),
}
SPEED_TARGET: Final = "sensors.speed"
ACTUATOR_TARGETS: Final = (
    "actuators.injector", "actuators.egr", "actuators.iac", "actuators.spark", "engine.vacuum_leak"
)
#: every target in log-column order
TARGETS: Final = (*ANALOG_TARGETS, SPEED_TARGET, *ACTUATOR_TARGETS)

#: the kind code of every kind (the value of a ``fault_<target>`` log column; 0 = no fault)
KIND_CODES: Final[dict[str, int]] = {
    name: code for code, name in enumerate((
        "open_circuit", "short_to_ground", "short_to_supply", "stuck", "stuck_at", "offset",
        "gain", "drift", "noise", "intermittent", "slow", "lost", "erratic", "flow_error",
        "cut", "step"), start=1)
}

# parameter -> (default, check): the checks of hil.can.fault_entry.CHECKS, the one parser of the
# common part of an entry (window, unknown keys, values) that the bus faults use too
_ANALOG_KINDS: Final[dict[str, dict[str, tuple[Any, str]]]] = {
    "open_circuit": {"pull": (None, "pull")},
    "short_to_ground": {},
    "short_to_supply": {},
    "stuck": {},
    "stuck_at": {"value_v": (REQUIRED, "volt")},
    "offset": {"offset_v": (REQUIRED, "num")},
    "gain": {"gain": (REQUIRED, "nonneg")},
    "drift": {"rate_v_per_s": (REQUIRED, "num")},
    "noise": {"sigma_v": (REQUIRED, "pos")},
    "slow": {"tau_s": (REQUIRED, "pos")},
}
_INTERMITTENT: Final[dict[str, tuple[Any, str]]] = {"duty": (0.5, "duty"), "period_s": (0.1, "pos")}
_KINDS_BY_TARGET: Final[dict[str, dict[str, dict[str, tuple[Any, str]]]]] = {
    **{t: {**_ANALOG_KINDS, "intermittent": _INTERMITTENT} for t in ANALOG_TARGETS},
    SPEED_TARGET: {
        "lost": {},
        "erratic": {"sigma_rpm": (500.0, "pos"), "probability": (0.2, "prob")},
    },
    "actuators.injector": {"flow_error": {"fraction": (REQUIRED, "flow")}},
    "actuators.egr": {"stuck": {"value_pct": (None, "pct")}},
    "actuators.iac": {"stuck": {"value_pct": (None, "pct")}},
    "actuators.spark": {"cut": {}},
    "engine.vacuum_leak": {"step": {"area_m2": (REQUIRED, "nonneg")}},
}


@dataclass(frozen=True)
class IoFault:
    """One scheduled sensor or actuator fault; parameters not used by ``kind`` keep their defaults.

    :param index: position of the entry in the scenario's ``faults`` list (for messages and events).
    :param target: e.g. ``sensors.map`` (see :data:`TARGETS`).
    :param kind: e.g. ``short_to_ground`` (see :data:`KIND_CODES`).
    :param at_s: start of the window (inclusive), s on the run's clock.
    :param until_s: end of the window (exclusive), or None for the rest of the run.
    """

    index: int
    target: str
    kind: str
    at_s: float
    until_s: float | None = None
    pull: str | None = None  # open_circuit: "up" (Vref) or "down" (0 V); None: the sensor's default
    value_v: float = 0.0  # stuck_at
    offset_v: float = 0.0  # offset
    gain: float = 1.0  # gain
    rate_v_per_s: float = 0.0  # drift
    sigma_v: float = 0.0  # noise
    inner: str | None = None  # intermittent: the kind applied during the on part
    duty: float = 0.5  # intermittent: on fraction of each period
    period_s: float = 0.1  # intermittent
    tau_s: float = 0.0  # slow: the extra first-order lag
    sigma_rpm: float = 500.0  # erratic speed: size of a jump
    probability: float = 0.2  # erratic speed: chance of a jump per sample
    fraction: float = 0.0  # injector flow_error: +0.1 = 10 % more fuel than commanded
    value_pct: float | None = None  # egr/iac stuck: at this command, % (None: where it was)
    area_m2: float = 0.0  # vacuum-leak step: extra leak area into the manifold, m^2

    @property
    def code(self) -> int:
        """The kind code (:data:`KIND_CODES`)."""
        return KIND_CODES[self.kind]

    def active(self, t_s: float) -> bool:
        """True for ``at_s <= t_s < until_s``."""
        return self.at_s <= t_s and (self.until_s is None or t_s < self.until_s)

    def where(self) -> str:
        """``faults[i] (kind on target)`` for messages."""
        return f"faults[{self.index}] ({self.kind} on {self.target})"


def _inner(value: Any) -> tuple[bool, Any, str]:
    return value in _ANALOG_KINDS, value, f"one of {', '.join(_ANALOG_KINDS)}"


def parse_io_fault(i: int, entry: Any) -> IoFault:
    """Validate one ``faults`` entry of a sensor or actuator target.

    :param i: the entry's index in the scenario's ``faults`` list.
    :raises ConfigError: ``faults[i]: key 'k' = v: expected ...`` or ``faults[i]: missing key 'k'``.
    """
    if not isinstance(entry, Mapping):
        raise ConfigError(f"faults[{i}] = {entry!r}: expected a mapping with at_s, target, kind")
    if "target" not in entry:
        raise ConfigError(f"faults[{i}]: missing key 'target'")
    target = entry["target"]
    kinds = _KINDS_BY_TARGET.get(target) if isinstance(target, str) else None
    if kinds is None:
        raise ConfigError(
            f"faults[{i}]: key 'target' = {target!r}: expected can.<FrameName> or one of "
            f"{', '.join(TARGETS)}"
        )
    if "kind" not in entry:
        raise ConfigError(f"faults[{i}]: missing key 'kind'")
    kind = entry["kind"]
    if kind not in kinds:
        raise ConfigError(
            f"faults[{i}]: key 'kind' = {kind!r}: expected one of {', '.join(kinds)} "
            f"for target {target}"
        )
    params: dict[str, tuple[Any, Any]] = dict(kinds[kind])
    note = ""
    if kind == "intermittent":
        inner = parse_value(i, "inner", entry["inner"], _inner) if "inner" in entry else None
        if inner is None:
            raise ConfigError(f"faults[{i}]: missing key 'inner' (required by kind intermittent)")
        params["inner"] = (REQUIRED, _inner)
        params.update(_ANALOG_KINDS[inner])
        note = f" (inner {inner})"
    at_s, until_s, values = parse_entry(i, entry, kind, params, kind_note=note)
    return IoFault(
        index=i, target=target, kind=kind, at_s=at_s, until_s=until_s, **values,
    )


def parse_io_faults(pairs: Iterable[tuple[int, Any]]) -> list[IoFault]:
    """Validate the non-CAN entries of a scenario's ``faults`` list.

    :param pairs: the ``(index, entry)`` pairs ``parse_can_faults(entries)[1]`` returns.
    :returns: the faults, in entry order.
    :raises ConfigError: for the first bad entry (see :func:`parse_io_fault`).
    """
    return [parse_io_fault(i, entry) for i, entry in pairs]
