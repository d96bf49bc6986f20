"""The HIL target: one data path (actuators -> plant -> sensors -> CAN) under two clocks.

``offline``/``lockstep`` run it in virtual time; ``realtime`` runs it on the wall clock.
"""
