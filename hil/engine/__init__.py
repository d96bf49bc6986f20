"""The plant: the Weeks & Moskwa mean-torque SI engine model. Pure numpy + numba: no I/O, no clock, no CAN."""
