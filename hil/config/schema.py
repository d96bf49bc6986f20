"""The whole configuration schema: one section per subsystem, each from the package that owns it.

Each section's schema lives beside the typed record it builds, in its own package:

=================  ===================================  ==========================================
section            schema                               record / reader
=================  ===================================  ==========================================
``ambient``        :mod:`hil.engine.schema`             :class:`~hil.engine.params.EngineParams`
``engine``         :mod:`hil.engine.schema`             :class:`~hil.engine.params.EngineParams`
``actuators``      :mod:`hil.io.actuator_schema`        :class:`~hil.io.actuators.ActuatorModel`
``disturbances``   :mod:`hil.engine.schema`             the plant's errors (engine, actuators, MAF)
``sensors``        :mod:`hil.io.schema`                 :class:`~hil.io.sensors.SensorModel`
``ecu``            :mod:`hil.ecu.schema`                :class:`~hil.ecu.calibration.EcuCalibration`
``io``             :mod:`hil.io.policy`                 :class:`~hil.io.policy.IoPolicy`
``realtime``       :mod:`hil.rt.schema`                 :class:`~hil.rt.settings.RtSettings`
``can``            :mod:`hil.can.settings`              :class:`~hil.can.settings.CanSettings`
=================  ===================================  ==========================================

The dependencies point one way: each schema module needs only the generic field types of
:mod:`hil.config.fields` (which imports no ``hil`` package but :mod:`hil.errors`), and this
module, the one place that knows every section, is imported by
:func:`hil.config.loader.load_config` when it is called, never when :mod:`hil.config` is
imported. So ``hil/ecu`` (or any package) may import :mod:`hil.config` without a cycle.
The order here is the order of validation (the first error wins) and of ``hil config``.
"""

from __future__ import annotations

from typing import Any

from hil.can.settings import CAN
from hil.ecu.schema import ECU
from hil.engine.schema import AMBIENT, DISTURBANCES, ENGINE
from hil.io.actuator_schema import ACTUATORS
from hil.io.policy import IO
from hil.io.schema import SENSORS
from hil.rt.schema import REALTIME

SCHEMA: dict[str, Any] = {
    "ambient": AMBIENT,
    "engine": ENGINE,
    "actuators": ACTUATORS,
    "disturbances": DISTURBANCES,
    "sensors": SENSORS,
    "ecu": ECU,
    "io": IO,
    "realtime": REALTIME,
    "can": CAN,
}
