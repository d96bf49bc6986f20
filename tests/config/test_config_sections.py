"""Each configuration section's schema lives in the package that owns its record (issue 8, item 7).

hil.config.schema only gathers them; the checks that the schema modules are leaves and that the
loader reaches them only when called are in tests/test_layers.py.
"""

from __future__ import annotations

import pytest

from hil.config import load_config
from hil.config.schema import SCHEMA
from hil.errors import ConfigError


def test_every_section_comes_from_its_owner_in_the_documented_order() -> None:
    from hil.can.settings import CAN
    from hil.ecu.schema import ECU
    from hil.engine.schema import AMBIENT, DISTURBANCES, ENGINE
    from hil.io.actuator_schema import ACTUATORS
    from hil.io.policy import IO
    from hil.io.schema import SENSORS
    from hil.rt.schema import REALTIME

    owners = {"ambient": AMBIENT, "engine": ENGINE, "actuators": ACTUATORS,
              "disturbances": DISTURBANCES, "sensors": SENSORS, "ecu": ECU, "io": IO,
              "realtime": REALTIME, "can": CAN}
    assert list(SCHEMA) == list(owners)  # the order of validation and of `hil config`
    for name, schema in owners.items():
        assert SCHEMA[name] is schema, name
    assert list(load_config().tree) == list(owners)


def test_the_engine_step_accepts_what_the_plant_accepts() -> None:
    from hil.engine.model import DT_MAX_S, DT_MIN_S
    from hil.engine.schema import STEP

    assert (STEP.lo, STEP.hi) == (DT_MIN_S, DT_MAX_S)
    assert load_config().get("engine.step_s") == 0.0005
    with pytest.raises(ConfigError) as err:
        load_config(overrides=["engine.step_s=0.01"])
    assert str(err.value) == "--set: engine.step_s: expected a number >= 1e-06 and <= 0.005 s, got 0.01"

