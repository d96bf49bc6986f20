"""The pure-Python diagnosis (the former implementation): the slow reference the njit kernel of
:mod:`hil.ecu.diagnosis_kernel` is tested against, as ``reference_controller.py`` is for the
controller. No tests in this module."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.diagnosis import (
    INVALID_ENGINE1,
    INVALID_ENGINE2,
    LIMP_AMBIENT_DEFAULT,
    LIMP_BARO_DEFAULT,
    LIMP_COOLANT_DEFAULT,
    LIMP_EGO_OPEN_LOOP,
    LIMP_MANIFOLD_TEMP_DEFAULT,
    LIMP_MAP_MODEL,
    LIMP_NO_SPEED,
    LIMP_SPEED_DENSITY,
    N_DTC,
    SD_EVERY,
    DiagFrame,
)
from hil.ecu.diagnosis_cal import DTC_CODES, DiagnosisCalibration, dtc_number
from hil.ecu.kernel import ecu_step
from hil.ecu.packed import pack_calibration
from hil.lookup import Lookup2D

F64Array = npt.NDArray[np.float64]
_IDX = {c: i for i, c in enumerate(DTC_CODES)}
(_P0101, _P0102, _P0103, _P0107, _P0108, _P0112, _P0113, _P0117, _P0118, _P0122, _P0123,
 _P0131, _P0132, _P0072, _P0073, _P2228, _P2229, _P0335, _P0336, _U1100, _U1101, _U1400,
 _U1401) = range(len(DTC_CODES))


class ReferenceDiagnosis:
    """The pure-Python diagnosis step that :class:`hil.ecu.diagnosis.Diagnosis`'s kernel must match.

    :param cal: the diagnosis calibration,
        ``DiagnosisCalibration.from_mapping(tree["ecu"].get("diagnosis"))``.
    :param ecu_cal: the controller's calibration (speed-density constants, volumetric efficiency,
        input ranges), for the speed-density estimate.
    """

    def __init__(self, cal: DiagnosisCalibration, ecu_cal: EcuCalibration) -> None:
        self.cal = cal
        self.ecu_cal = ecu_cal
        self._sd_cal, self._tables, self._offsets = pack_calibration(ecu_cal)
        self._sd_cal[lay.C_SPEED_DENSITY] = 1.0
        self._sd_state = np.zeros(lay.N_STATE)
        self._sd_out = np.zeros(lay.N_OUT)
        self._map_model = Lookup2D(cal.map_model_speed_rpm, cal.map_model_throttle_deg,
                                   cal.map_model_ratio)
        self._debounce = [cal.debounce_s] * N_DTC
        self._debounce[_P0101] = cal.plausibility_debounce_s
        self._numbers = tuple(dtc_number(c) for c in DTC_CODES)
        #: the substituted inputs of the latest step (``I_*``), the same array every call
        self.substituted: F64Array = np.zeros(lay.N_IN)
        self.reset()

    def reset(self) -> None:
        """Clear every code and timer (power-on)."""
        nan = math.nan
        self._since = [nan] * N_DTC  # when the condition began (NaN: absent)
        self._absent = [nan] * N_DTC  # when it was last seen to go away (NaN: present or healed)
        self._on = [False] * N_DTC
        self._order: list[int] = []  # active codes in the order they were set
        self._ever: set[int] = set()
        self._last_rpm = nan
        self._jump_t = -math.inf
        self._sd_countdown = 0
        self._implausible = False
        self._busy = False  # some condition present or pending, or some code set
        #: the LIMP_* flags of the latest step
        self.limp = 0
        #: the speed-density air flow of the latest step (g/s; NaN when not computed)
        self.sd_air_g_s = nan

    # ---- the step ----------------------------------------------------------------------------------
    def step(self, inputs: F64Array, t_s: float, invalid_frames: int = 0) -> F64Array:
        """Check ``inputs`` at ECU time ``t_s``, update the codes, return the substituted inputs.

        :param inputs: float64[N_IN], the decoded inputs (``I_*``), as ``ReferenceEcu.step_into``
            takes them; not changed.
        :param t_s: controller time, s (non-decreasing).
        :param invalid_frames: ``INVALID_ENGINE1 | INVALID_ENGINE2`` bits: the frame's E2E state
            machine is not VALID (the node knows it; 0 without E2E).
        :returns: :attr:`substituted` (float64[N_IN]), to pass to ``ReferenceEcu.step_into``.
        """
        c = self.cal
        sub = self.substituted
        sub[:] = inputs
        if not c.enabled:
            self.limp = 0
            return sub
        (rpm, map_kpa, maf_g_s, tps, maf_v, ego_v, _ego_lambda, mat, ect, amb, baro, age1,
         age2) = inputs.tolist()
        cond = [False] * N_DTC
        cond[_P0102] = not maf_v >= c.maf_v[0]
        cond[_P0103] = maf_v > c.maf_v[1]
        cond[_P0107] = not map_kpa >= c.map_kpa[0]
        cond[_P0108] = map_kpa > c.map_kpa[1]
        cond[_P0112] = mat > c.manifold_temp_degc[1]
        cond[_P0113] = not mat >= c.manifold_temp_degc[0]
        cond[_P0117] = ect > c.coolant_temp_degc[1]
        cond[_P0118] = not ect >= c.coolant_temp_degc[0]
        cond[_P0122] = not tps >= c.throttle_deg[0]
        cond[_P0123] = tps > c.throttle_deg[1]
        cond[_P0131] = not ego_v >= c.ego_v[0]
        cond[_P0132] = ego_v > c.ego_v[1]
        cond[_P0072] = amb > c.ambient_temp_degc[1]
        cond[_P0073] = not amb >= c.ambient_temp_degc[0]
        cond[_P2228] = not baro >= c.baro_kpa[0]
        cond[_P2229] = baro > c.baro_kpa[1]
        map_ok = not (cond[_P0107] or cond[_P0108])
        maf_ok = not (cond[_P0102] or cond[_P0103])
        baro_ok = not (cond[_P2228] or cond[_P2229])
        running = ((map_ok and baro_ok and map_kpa < c.running_vacuum_ratio * baro)
                   or (maf_ok and maf_g_s > c.running_maf_g_s))
        cond[_P0335] = not rpm >= c.speed_lost_rpm and running
        last = self._last_rpm
        if (rpm >= c.speed_lost_rpm and last >= c.speed_lost_rpm
                and abs(rpm - last) > c.speed_jump_rpm):
            self._jump_t = t_s
        self._last_rpm = rpm
        cond[_P0336] = t_s - self._jump_t < c.speed_jump_hold_s
        timeout = c.frame_timeout_s
        cond[_U1100] = timeout < age1 < math.inf
        cond[_U1101] = timeout < age2 < math.inf
        cond[_U1400] = bool(invalid_frames & INVALID_ENGINE1)
        cond[_U1401] = bool(invalid_frames & INVALID_ENGINE2)

        # P0101 is judged on the latest speed-density evaluation (below, every SD_EVERY steps)
        cond[_P0101] = self._implausible
        self._debounce_all(cond, t_s)
        on = self._on
        # the substitutes of the codes set (including those set in this step), and of a circuit
        # whose condition is present now (before its code sets)
        limp = 0
        if on[_P2228] or on[_P2229] or cond[_P2228] or cond[_P2229]:
            baro = c.default_baro_kpa
            sub[lay.I_BARO_KPA] = baro
            limp |= LIMP_BARO_DEFAULT
        if on[_P0107] or on[_P0108] or cond[_P0107] or cond[_P0108]:
            sub[lay.I_MAP_KPA] = baro * self._map_model(rpm, tps)
            limp |= LIMP_MAP_MODEL
        if on[_P0112] or on[_P0113] or cond[_P0112] or cond[_P0113]:
            sub[lay.I_MANIFOLD_TEMP_DEGC] = c.default_manifold_temp_degc
            limp |= LIMP_MANIFOLD_TEMP_DEFAULT
        if on[_P0117] or on[_P0118] or cond[_P0117] or cond[_P0118]:
            sub[lay.I_COOLANT_TEMP_DEGC] = c.default_coolant_temp_degc
            limp |= LIMP_COOLANT_DEFAULT
        if on[_P0072] or on[_P0073] or cond[_P0072] or cond[_P0073]:
            sub[lay.I_AMBIENT_TEMP_DEGC] = c.default_ambient_temp_degc
            limp |= LIMP_AMBIENT_DEFAULT
        if on[_P0131] or on[_P0132] or cond[_P0131] or cond[_P0132]:
            sub[lay.I_EGO_V] = math.nan
            limp |= LIMP_EGO_OPEN_LOOP
        if on[_P0335]:
            limp |= LIMP_NO_SPEED

        # the ECU's own speed-density air flow, on the substituted MAP and temperature: every
        # step while it replaces the MAF, else every SD_EVERY steps for the plausibility check
        # (its 1 s debounce does not need more; the controller call is most of a step's cost)
        maf_sub = on[_P0102] or on[_P0103] or cond[_P0102] or cond[_P0103] or on[_P0101]
        self._sd_countdown -= 1
        if maf_sub or self._sd_countdown <= 0:
            self._sd_countdown = SD_EVERY
            self._sd_state[lay.S_FIRST] = 1.0
            ecu_step(self._sd_state, self._sd_cal, self._tables, self._offsets, sub,
                     self._sd_out, float(t_s))
            sd = float(self._sd_out[lay.O_AIR_G_S])
            self.sd_air_g_s = sd
            if map_ok and maf_ok and rpm >= c.plausibility_min_rpm and sd > 0.0:
                ratio = maf_g_s / sd
                self._implausible = not (c.plausibility_ratio[0] <= ratio
                                         <= c.plausibility_ratio[1])
            else:
                self._implausible = False

        if maf_sub:
            sub[lay.I_MAF_G_S] = self.sd_air_g_s
            limp |= LIMP_SPEED_DENSITY
        self.limp = limp
        return sub

    def _debounce_all(self, cond: list[bool], t_s: float) -> None:
        if not self._busy and True not in cond:
            return  # the fault-free step: nothing present, pending or set
        since, absent, on, debounce, heal = (self._since, self._absent, self._on, self._debounce,
                                             self.cal.heal_s)
        for k in range(N_DTC):
            if cond[k]:
                absent[k] = math.nan
                if since[k] != since[k]:  # NaN: the condition begins now
                    since[k] = t_s
                if not on[k] and t_s - since[k] >= debounce[k] - 1e-9:
                    on[k] = True
                    self._order.append(k)
                    self._ever.add(k)
            else:
                since[k] = math.nan
                if on[k]:
                    if absent[k] != absent[k]:
                        absent[k] = t_s
                    if t_s - absent[k] >= heal - 1e-9:
                        on[k] = False
                        absent[k] = math.nan
                        self._order.remove(k)
        self._busy = bool(self._order) or True in cond

    # ---- what the log, the frame and the report read ------------------------------------------------
    def active_codes(self) -> list[str]:
        """The active codes, in the order they were set."""
        return [DTC_CODES[k] for k in self._order]

    def history(self) -> list[str]:
        """Every code set since :meth:`reset` (healed ones too), in :data:`DTC_CODES` order."""
        return [DTC_CODES[k] for k in sorted(self._ever)]

    def is_active(self, code: str) -> bool:
        """Whether ``code`` (e.g. ``"P0107"``) is set."""
        return self._on[_IDX[code]]

    def dtc_row(self, row: F64Array) -> None:
        """Fill ``row`` (float64[N_DTC]) with 1.0/0.0 per code, in :data:`DTC_COLUMNS` order."""
        for k, v in enumerate(self._on):
            row[k] = 1.0 if v else 0.0

    def frame(self) -> DiagFrame:
        """The ``ECU_Diag`` content: count, MIL, limp flags and the first codes as J2012 numbers."""
        n = self.cal.mil_codes
        first = [self._numbers[k] for k in self._order[:n]]
        return DiagFrame(len(self._order), bool(self._order), self.limp,
                         tuple(first + [0] * (n - len(first))))

