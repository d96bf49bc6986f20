"""Shared cases of the hil.io tests: synthetic plant output vectors."""

from __future__ import annotations

import numpy as np

from hil.engine import layout as L


def make_y(**values: float) -> np.ndarray:
    """A synthetic plant output vector: the paper's 5 deg point, with keyword overrides by Y name
    (``make_y(map_kpa=40.0)``)."""
    y = np.zeros(L.N_Y)
    base = {
        "map_kpa": 25.0, "pamb_kpa": 101.325, "mdot_ai_kg_s": 0.0152, "speed_rad_s": 263.5,
        "throttle_deg": 5.0, "af_exh": 14.6, "tman_k": 300.0, "tamb_k": 298.0,
    }
    base.update(values)
    for name, v in base.items():
        y[L.Y_NAMES.index(name)] = v
    y[L.Y_SPEED_RPM] = y[L.Y_SPEED_RAD_S] * 30.0 / np.pi
    return y
