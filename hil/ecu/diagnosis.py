"""On-board diagnosis of the reference ECU: range and plausibility checks, DTCs, substitutes.

:class:`Diagnosis` knows only what the ECU knows: its inputs in engineering units as decoded from
CAN (``inputs[I_*]`` of :mod:`hil.ecu.layout`), the frame ages, and (optionally) which sensor
frames failed their E2E check. Every step (every ``ecu.period_s``, in front of the controller):

1. **Checks.** Each analog input against its range (:class:`~hil.ecu.diagnosis_cal.DiagnosisCalibration`);
   the speed signal lost while the engine visibly runs (manifold vacuum or air flow), or jumping
   further than the crank can in one step; MAF against the speed-density estimate; each sensor
   frame lost (older than ``frame_timeout_s``, after it was once received) or invalid.
2. **Debounce.** A code is set once its condition held for ``debounce_s`` (``plausibility_debounce_s``
   for P0101) and healed once it was absent for ``heal_s``. Codes keep the order they were set in.
3. **Substitutes and limp home.** While a code is set, and for a circuit (range) code already
   from the first sample out of range (the code waits for the debounce, the substitute does not:
   a MAF shorted to Vref would otherwise flood the engine for 0.1 s), its input is replaced:
   MAP by the estimate
   ``baro * ratio(speed, TPS)`` (the ``map_model_*`` table), MAF by the speed-density air flow
   (so an ``ams`` ECU fuels by speed-density), coolant / intake / ambient temperature and baro by
   their defaults, and the EGO voltage by NaN, which the controller's input conditioning treats
   as implausible, so the EGO trim opens its loop. :attr:`Diagnosis.limp` says which (``LIMP_*``).

The speed-density air flow is the ECU's own: the controller kernel :func:`hil.ecu.kernel.ecu_step`
run on scratch arrays with ``fuel_mode`` speed-density reports it as ``out[O_AIR_G_S]`` (the same
formula, table and input conditioning as the controller's; see docs/faults.md "wiring" for the
function the kernel should expose instead).
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

from hil.ecu import diagnosis_kernel as dk
from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.diagnosis_cal import (
    DTC_CODES,
    DTC_COLUMNS,
    DTCS,
    DiagnosisCalibration,
    dtc_code,
    dtc_number,
)
from hil.lookup import Lookup2D

__all__ = [
    "DTCS",
    "DTC_CODES",
    "DTC_COLUMNS",
    "DiagFrame",
    "Diagnosis",
    "DiagnosisCalibration",
    "dtc_code",
    "dtc_number",
]

F64Array = npt.NDArray[np.float64]

# ---- limp-home flags of Diagnosis.limp ------------------------------------------------------------
LIMP_MAP_MODEL: Final = dk.LIMP_MAP_MODEL  # MAP replaced by the TPS/speed estimate
LIMP_SPEED_DENSITY: Final = dk.LIMP_SPEED_DENSITY  # MAF replaced by the speed-density air flow
LIMP_COOLANT_DEFAULT: Final = dk.LIMP_COOLANT_DEFAULT
LIMP_MANIFOLD_TEMP_DEFAULT: Final = dk.LIMP_MANIFOLD_TEMP_DEFAULT
LIMP_AMBIENT_DEFAULT: Final = dk.LIMP_AMBIENT_DEFAULT
LIMP_BARO_DEFAULT: Final = dk.LIMP_BARO_DEFAULT
LIMP_EGO_OPEN_LOOP: Final = dk.LIMP_EGO_OPEN_LOOP  # EGO input marked invalid: no closed-loop trim
LIMP_NO_SPEED: Final = dk.LIMP_NO_SPEED  # no usable speed signal: the controller cuts fuel
LIMP_NAMES: Final = ("map_model", "speed_density", "coolant_default", "manifold_temp_default",
                     "ambient_default", "baro_default", "ego_open_loop", "no_speed")

#: the E2E-invalid bits of :meth:`Diagnosis.step`'s ``invalid_frames``
INVALID_ENGINE1: Final = 1 << 0
INVALID_ENGINE2: Final = 1 << 1

_IDX: Final = {c: i for i, c in enumerate(DTC_CODES)}
N_DTC: Final = len(DTC_CODES)
#: the speed-density estimate runs every SD_EVERY steps while it does not replace the MAF
SD_EVERY: Final = 4


class DiagFrame(NamedTuple):
    """The content of the proposed ``ECU_Diag`` frame (docs/faults.md)."""

    dtc_count: int  # active codes
    mil: bool  # malfunction indicator lamp: on while any code is active
    limp: int  # the LIMP_* flags
    dtcs: tuple[int, ...]  # the first ``mil_codes`` active codes as J2012 numbers, 0 = none


class Diagnosis:
    """Range/plausibility checks, debounced DTCs and substitute values in front of the controller.

    The step is the njit kernel :func:`hil.ecu.diagnosis_kernel.diag_step`; this class owns its
    arrays and reads them for the log, the frame and the report.

    :param cal: the diagnosis calibration,
        ``DiagnosisCalibration.from_mapping(tree["ecu"].get("diagnosis"))``.
    :param ecu_cal: the controller's calibration (speed-density constants, volumetric efficiency,
        input ranges), for the speed-density estimate.
    """

    def __init__(self, cal: DiagnosisCalibration, ecu_cal: EcuCalibration) -> None:
        self.cal = cal
        self.ecu_cal = ecu_cal
        self._dc, self._sd_cal, self._tables, self._offsets = dk.pack_diagnosis(
            cal, ecu_cal, SD_EVERY)
        self._st = np.zeros(dk.N_X)
        self._codes = np.zeros((dk.N_R, N_DTC))
        self._cond = np.zeros(N_DTC)
        self._map_model = Lookup2D(cal.map_model_speed_rpm, cal.map_model_throttle_deg,
                                   cal.map_model_ratio)
        self._numbers = tuple(dtc_number(c) for c in DTC_CODES)
        #: the substituted inputs of the latest step (``I_*``), the same array every call
        self.substituted: F64Array = np.zeros(lay.N_IN)
        self.reset()

    def reset(self) -> None:
        """Clear every code and timer (power-on)."""
        dk.reset_diagnosis(self._st, self._codes)

    def step(self, inputs: F64Array, t_s: float, invalid_frames: int = 0) -> F64Array:
        """Check ``inputs`` at ECU time ``t_s``, update the codes, return the substituted inputs.

        :param inputs: float64[N_IN], the decoded inputs (``I_*``), as ``ReferenceEcu.step_into``
            takes them; not changed.
        :param t_s: controller time, s (non-decreasing).
        :param invalid_frames: ``INVALID_ENGINE1 | INVALID_ENGINE2`` bits: the frame's E2E state
            machine is not VALID (the node knows it; 0 without E2E).
        :returns: :attr:`substituted` (float64[N_IN]), to pass to ``ReferenceEcu.step_into``.
        """
        dk.diag_step(self._dc, self._st, self._codes, self._cond, self._sd_cal, self._tables,
                     self._offsets, inputs, self.substituted, float(t_s), int(invalid_frames))
        return self.substituted

    def step_controller(self, state: F64Array, cal: F64Array, inputs: F64Array, out: F64Array,
                        t_s: float, invalid_frames: int = 0) -> None:
        """:meth:`step`, then the controller kernel on the substituted inputs, in one njit call
        (:func:`hil.ecu.diagnosis_kernel.ecu_diag_step`): the per-step path of
        :class:`~hil.ecu.controller.ReferenceEcu` with diagnosis.

        :param state: the controller state ``S_*``, updated in place.
        :param cal: the controller's packed calibration scalars ``C_*`` (the tables are this
            object's: the controller's with the MAP model appended).
        :param inputs: float64[N_IN], the decoded inputs; not changed.
        :param out: float64[N_OUT], written with the controller outputs ``O_*``.
        :param t_s: controller time, s.
        :param invalid_frames: as for :meth:`step`.
        """
        dk.ecu_diag_step(state, cal, inputs, out, float(t_s), self._dc, self._st, self._codes,
                         self._cond, self._sd_cal, self._tables, self._offsets, self.substituted,
                         int(invalid_frames))

    @property
    def signature(self) -> tuple[int, int]:
        """``(codes set so far, codes active)``: changes whenever the set of active codes does (a
        set adds one to the first, a heal takes one from the second), for "send on change"."""
        return int(self._st[dk.X_SEQ]), int(np.count_nonzero(self._codes[dk.R_ON]))

    @property
    def limp(self) -> int:
        """The LIMP_* flags of the latest step."""
        return int(self._st[dk.X_LIMP])

    @property
    def sd_air_g_s(self) -> float:
        """The latest speed-density air flow, g/s (NaN before the first)."""
        return float(self._st[dk.X_SD_AIR_G_S])

    def map_estimate_kpa(self, speed_rpm: float, throttle_deg: float, baro_kpa: float) -> float:
        """The MAP substitute ``baro * ratio(speed, TPS)`` (the kernel's table, in Python)."""
        return baro_kpa * self._map_model(speed_rpm, throttle_deg)

    # ---- what the log, the frame and the report read ------------------------------------------------
    def _order(self) -> list[int]:
        on, seq = self._codes[dk.R_ON], self._codes[dk.R_SEQ]
        return sorted((k for k in range(N_DTC) if on[k] != 0.0), key=lambda k: seq[k])

    def active_codes(self) -> list[str]:
        """The active codes, in the order they were set."""
        return [DTC_CODES[k] for k in self._order()]

    def history(self) -> list[str]:
        """Every code set since :meth:`reset` (healed ones too), in :data:`DTC_CODES` order."""
        ever = self._codes[dk.R_EVER]
        return [c for k, c in enumerate(DTC_CODES) if ever[k] != 0.0]

    def is_active(self, code: str) -> bool:
        """Whether ``code`` (e.g. ``"P0107"``) is set."""
        return bool(self._codes[dk.R_ON, _IDX[code]] != 0.0)

    def dtc_row(self, row: F64Array) -> None:
        """Fill ``row`` (float64[N_DTC]) with 1.0/0.0 per code, in :data:`DTC_COLUMNS` order."""
        row[:N_DTC] = self._codes[dk.R_ON]

    def frame(self) -> DiagFrame:
        """The ``ECU_Diag`` content: count, MIL, limp flags and the first codes as J2012 numbers."""
        n = self.cal.mil_codes
        order = self._order()
        first = [self._numbers[k] for k in order[:n]]
        return DiagFrame(len(order), bool(order), self.limp,
                         tuple(first + [0] * (n - len(first))))
