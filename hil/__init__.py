"""hil: a Python hardware-in-the-loop real-time target for engine control units.

The plant is the Weeks & Moskwa (SAE 950417) mean-torque-predictive model of a port-fuel-injected
spark-ignition engine (default: naturally aspirated 3.8 L V6), stepped by a Numba kernel. It talks to
a real or virtual ECU over CAN frames defined in ``dbc/hil_engine.dbc``, either in wall-clock real
time (``hil run``) or in a bit-reproducible lockstep virtual clock (``hil sim``).

Layers (dependencies point one way): ``hil.cli`` -> ``hil.rt`` / ``hil.ecu`` -> ``hil.io`` ->
``hil.engine``. The plant knows nothing of CAN or clocks; the ECU knows only the DBC.
"""

__version__ = "0.1.0"
