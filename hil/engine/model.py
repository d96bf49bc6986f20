"""Python front of the plant: :class:`EngineModel` validates, owns the state and raises on errors.

The kernel functions (:mod:`hil.engine.kernel`, :mod:`hil.engine.trim`) return status codes; this
class alone turns the fatal ones into :class:`hil.errors.ModelError` with the status name, the
time and the offending values, and records the first stall in :attr:`EngineModel.stall_time_s`,
whether the steps ran here (:meth:`EngineModel.step`, :meth:`EngineModel.run`) or in a runner's
fused loop (which hands its status to :meth:`EngineModel.check`). It keeps ``u`` and ``y`` as
plain numpy vectors indexed by :mod:`hil.engine.layout`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hil.engine import layout as lay
from hil.engine.kernel import X_STALLED, X_TIME_S, EngineState, new_state, run, step
from hil.engine.params import EngineParams
from hil.engine.tables import interp1_py
from hil.engine.trim import trim, trim_at_speed
from hil.errors import ModelError
from hil.lookup import nearest_code

#: accepted step sizes, s: below, the delay rings grow large; above, Euler loses the manifold
DT_MIN_S = 1e-6
DT_MAX_S = 5e-3


def default_inputs(tree: Mapping[str, Any]) -> np.ndarray:
    """Plant inputs from the config's ``ambient`` and ``actuators.open_loop`` (plant-only runs).

    IAC at ``iac_pct`` of full travel through the IAC table (32.5 % of 160 = 52 counts -> 4.9 g/s
    at std conditions), EGR closed unless ``egr_pct`` selects orifices (the code rounded by
    :func:`hil.lookup.nearest_code`, as the actuator model does), ideal fuelling at
    ``target_af``, spark at MBT (or the fixed advance given), throttle 0, no load.

    :param tree: the validated configuration tree.
    :returns: float64[N_U].
    """
    amb = tree["ambient"]
    act = tree["actuators"]
    ol = act["open_loop"]
    iac = act["iac"]
    u = np.zeros(lay.N_U)
    u[lay.U_PAMB_KPA] = float(amb["pressure_kpa"])
    u[lay.U_TAMB_K] = float(amb["temperature_k"])
    counts = float(ol["iac_pct"]) / 100.0 * float(iac["full_travel_counts"])
    u[lay.U_IAC_FLOW_STD_KG_S] = 1e-3 * interp1_py(
        np.asarray(iac["flow"]["position_counts"], dtype=np.float64),
        np.asarray(iac["flow"]["flow_g_s"], dtype=np.float64),
        counts,
    )
    # the digital EGR valve: the percentage selects the binary code of the orifices (as hil/io)
    cda_mm2 = [float(a) for a in act["egr"]["orifice_cda_mm2"]]
    n_codes = 2 ** len(cda_mm2)
    code = nearest_code(float(ol["egr_pct"]) / 100.0 * (n_codes - 1), n_codes)
    u[lay.U_EGR_CDA_M2] = 1e-6 * sum(a for i, a in enumerate(cda_mm2) if code >> i & 1)
    u[lay.U_SOI_IVC_DEG] = float(ol["soi_to_ivc_deg"])
    u[lay.U_IDEAL_AF] = float(ol["target_af"])
    spark = ol["spark"]
    if spark == "mbt":
        u[lay.U_SPARK_MBT] = 1.0
    else:
        u[lay.U_SPARK_DEG] = float(spark)
    return u


class EngineModel:
    """The plant with its state, input vector ``u`` and output vector ``y``.

    :param params: the parameter record (:func:`hil.engine.params.params_from_config`).
    :param dt_s: Euler step, s (default 0.5 ms).
    """

    def __init__(self, params: EngineParams, dt_s: float = 5e-4) -> None:
        if not (isinstance(dt_s, int | float) and DT_MIN_S <= dt_s <= DT_MAX_S):
            raise ModelError(f"EngineModel: dt_s must be in [{DT_MIN_S:g}, {DT_MAX_S:g}] s, "
                             f"got {dt_s!r}")
        self.params = params
        self.dt_s = float(dt_s)
        self.u = np.zeros(lay.N_U)
        self.y = np.zeros(lay.N_Y)
        self.stall_time_s: float | None = None
        self.st: EngineState = new_state(params, self.dt_s)

    def reset(self) -> None:
        """Back to a fresh state at time 0 (standstill, empty history); ``u`` is kept."""
        self.st = new_state(self.params, self.dt_s)
        self.y[:] = 0.0
        self.stall_time_s = None

    @property
    def time_s(self) -> float:
        """Plant time, s."""
        return float(self.st.x[X_TIME_S])

    @property
    def stalled(self) -> bool:
        """True while the engine is stopped after a stall."""
        return bool(self.st.x[X_STALLED] != 0.0)

    def _inputs(self, u: np.ndarray | None) -> np.ndarray:
        if u is None:
            return self.u
        arr = np.ascontiguousarray(u, dtype=np.float64)
        if arr.shape != (lay.N_U,):
            raise ModelError(f"EngineModel: u must have shape ({lay.N_U},), got {arr.shape}")
        self.u[:] = arr
        return self.u

    def trim(self, u: np.ndarray | None = None) -> None:
        """Set the steady state of the constant inputs ``u`` (default: the current ``self.u``).

        :raises ModelError: if no steady state exists, naming the inputs.
        """
        trim(self.st, self.params, self._inputs(u), self.dt_s)
        self.stall_time_s = None

    def trim_at_speed(self, speed_rad_s: float, u: np.ndarray | None = None) -> None:
        """Steady manifold, fuel and delay lines at a fixed speed (the torques need not balance)."""
        trim_at_speed(self.st, self.params, self._inputs(u), speed_rad_s, self.dt_s)

    def _raise(self, status: int, y: np.ndarray) -> None:
        names = ("speed_rad_s", "map_kpa", "mdot_ai_kg_s", "torque_ind_nm")
        values = ", ".join(f"{n}={y[lay.Y_NAMES.index(n)]:.6g}" for n in names)
        raise ModelError(
            f"plant: {lay.STATUS_NAMES[status]} at t={self.time_s:.6f} s "
            f"(MAP limits [{self.params.min_map_kpa:g}, {self.params.max_map_kpa:g}] kPa; "
            f"{values}; throttle_deg={self.u[lay.U_THROTTLE_DEG]:.6g})"
        )

    def check(self, status: int) -> bool:
        """Account for the worst status of steps run outside this class (a fused loop).

        :param status: a ``hil.engine.layout.STATUS_*`` code.
        :returns: True when this call recorded the first stall (:attr:`stall_time_s` is set to
            the plant time at the end of those steps).
        :raises ModelError: for ``STATUS_NONFINITE`` or worse (the state is at the last good step).
        """
        if status >= lay.STATUS_NONFINITE:
            self._raise(status, self.y)
        if status == lay.STATUS_STALLED and self.stall_time_s is None:
            self.stall_time_s = self.time_s
            return True
        return False

    def clear_stall(self) -> None:
        """Forget a recorded stall (a runner that restored the state after a warm-up)."""
        self.stall_time_s = None

    def step(self, n: int = 1) -> np.ndarray:
        """Advance ``n`` steps with the current ``self.u``; return ``self.y`` (after the last one).

        :raises ModelError: on a non-finite state or MAP out of range (the state stays at the
            last good step). A stall is recorded in :attr:`stall_time_s` and the run goes on.
        """
        for _ in range(n):
            self.check(step(self.st, self.params, self.u, self.dt_s, self.y))
        return self.y

    def run(self, u_rows: np.ndarray, record_every: int = 1) -> np.ndarray:
        """Run one step per row of ``u_rows`` (n_steps, N_U); return the recorded ``y`` rows.

        :return: float64 array (n_steps // record_every, N_Y), row i = ``y`` after step
            ``(i + 1) * record_every``.
        :raises ModelError: as :meth:`step` (with the rows recorded so far lost).
        """
        rows_in = np.ascontiguousarray(u_rows, dtype=np.float64)
        if rows_in.ndim != 2 or rows_in.shape[1] != lay.N_U:
            raise ModelError(f"EngineModel.run: u_rows must have shape (n, {lay.N_U}), "
                             f"got {rows_in.shape}")
        if not (isinstance(record_every, int) and record_every >= 1):
            raise ModelError(f"EngineModel.run: record_every must be an int >= 1, "
                             f"got {record_every!r}")
        y_rec = np.zeros((rows_in.shape[0] // record_every, lay.N_Y))
        status, _done, rows = run(self.st, self.params, rows_in, self.dt_s, record_every, y_rec)
        if status >= lay.STATUS_NONFINITE:
            self._raise(status, y_rec[rows - 1] if rows else self.y)
        self.check(status)
        if rows:
            self.y[:] = y_rec[rows - 1]
        if len(rows_in) and not math.isfinite(self.time_s):
            self._raise(lay.STATUS_NONFINITE, self.y)
        self.u[:] = rows_in[-1] if len(rows_in) else self.u
        return y_rec[:rows]


__all__ = ["DT_MAX_S", "DT_MIN_S", "EngineModel", "default_inputs"]
