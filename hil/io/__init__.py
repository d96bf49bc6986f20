"""hil.io: the boundary between the plant and the bus.

Sensor models (lags, transfer functions, ADC quantisation, noise), actuator models (injector,
ignition, EGR, IAC), the DBC contract and codec (cantools), bounded receive and scheduled
transmit (python-can), and bus opening.
"""

from hil.io.actuators import ActuatorModel, Commands
from hil.io.bus import open_bus, vcan_available
from hil.io.codec import Codec
from hil.io.contract import check_resolution, load_dbc
from hil.io.rx import CommandReceiver
from hil.io.sensors import SensorModel
from hil.io.tx import SensorTransmitter

__all__ = [
    "ActuatorModel",
    "Codec",
    "CommandReceiver",
    "Commands",
    "SensorModel",
    "SensorTransmitter",
    "check_resolution",
    "load_dbc",
    "open_bus",
    "vcan_available",
]
