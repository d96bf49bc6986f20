"""The diagnosis step as one ``@njit`` kernel on flat arrays (checks, debounce, substitutes).

:class:`hil.ecu.diagnosis.Diagnosis` packs its calibration with :func:`pack_diagnosis` and calls
:func:`diag_step` once per ECU step; the kernel allocates nothing and calls the controller kernel
:func:`hil.ecu.kernel.ecu_step` (speed-density mode, scratch state) for the ECU's own speed-density
air flow. The Python reference it is tested against is ``tests/ecu/test_diagnosis_reference.py``.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numba import njit

from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.diagnosis_cal import DTC_CODES, DiagnosisCalibration
from hil.ecu.kernel import ecu_step
from hil.ecu.packed import pack_calibration
from hil.ecu.tables import lookup2d

N_DTC: Final = len(DTC_CODES)
#: the slack of the debounce and heal comparisons, s (far below any step)
TIME_EPS_S: Final = 1e-9
(K_P0101, K_P0102, K_P0103, K_P0107, K_P0108, K_P0112, K_P0113, K_P0117, K_P0118, K_P0122,
 K_P0123, K_P0131, K_P0132, K_P0072, K_P0073, K_P2228, K_P2229, K_P0335, K_P0336, K_U1100,
 K_U1101, K_U1400, K_U1401) = range(N_DTC)
assert DTC_CODES[K_U1401] == "U1401" and DTC_CODES[K_P0336] == "P0336"

#: the MAP-model table, appended to the controller's packed tables at this table index
T_MAP_MODEL: Final = lay.N_TABLES

# ---- calibration scalars dc[D_*] ------------------------------------------------------------
D_ENABLED: Final = 0
D_HEAL_S: Final = 1
D_MAF_V: Final = 2  # (low, high) pairs from here on
D_MAP_KPA: Final = 4
D_BARO_KPA: Final = 6
D_TPS_DEG: Final = 8
D_EGO_V: Final = 10
D_MAT_DEGC: Final = 12
D_ECT_DEGC: Final = 14
D_AMB_DEGC: Final = 16
D_PLAUS_RATIO: Final = 18
D_SPEED_LOST_RPM: Final = 20
D_RUN_VACUUM: Final = 21
D_RUN_MAF_G_S: Final = 22
D_JUMP_RPM: Final = 23
D_JUMP_HOLD_S: Final = 24
D_PLAUS_MIN_RPM: Final = 25
D_FRAME_TIMEOUT_S: Final = 26
D_DEF_ECT: Final = 27
D_DEF_MAT: Final = 28
D_DEF_AMB: Final = 29
D_DEF_BARO: Final = 30
D_SD_EVERY: Final = 31
D_DEBOUNCE: Final = 32  # N_DTC debounce times, one per code
N_DCAL: Final = D_DEBOUNCE + N_DTC

# ---- state st[X_*] (scalars) and codes[R_*, k] (per code) ----------------------------------
X_LAST_RPM: Final = 0
X_JUMP_T: Final = 1
X_SD_COUNTDOWN: Final = 2
X_IMPLAUSIBLE: Final = 3
X_LIMP: Final = 4
X_SD_AIR_G_S: Final = 5
X_SEQ: Final = 6  # how many codes were ever set (the order number of the next)
X_BUSY: Final = 7
N_X: Final = 8 + lay.N_STATE + lay.N_OUT  # then the speed-density scratch state and outputs
X_SD_STATE: Final = 8
X_SD_OUT: Final = 8 + lay.N_STATE
R_SINCE: Final = 0  # when the condition began (NaN: absent)
R_ABSENT: Final = 1  # when it went away while set (NaN: present or not set)
R_ON: Final = 2  # 1.0 while set
R_SEQ: Final = 3  # order number of the latest set (to list codes in the order they were set)
R_EVER: Final = 4  # 1.0 once set since reset
N_R: Final = 5

# ---- limp-home flags -------------------------------------------------------------------------
LIMP_MAP_MODEL: Final = 1 << 0
LIMP_SPEED_DENSITY: Final = 1 << 1
LIMP_COOLANT_DEFAULT: Final = 1 << 2
LIMP_MANIFOLD_TEMP_DEFAULT: Final = 1 << 3
LIMP_AMBIENT_DEFAULT: Final = 1 << 4
LIMP_BARO_DEFAULT: Final = 1 << 5
LIMP_EGO_OPEN_LOOP: Final = 1 << 6
LIMP_NO_SPEED: Final = 1 << 7


def pack_diagnosis(cal: DiagnosisCalibration, ecu_cal: EcuCalibration, sd_every: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(dc, sd_cal, tables, offsets)``: the diagnosis scalars, the controller calibration in
    speed-density mode, and its tables with the MAP model appended as table ``T_MAP_MODEL``."""
    dc = np.zeros(N_DCAL)
    dc[D_ENABLED] = 1.0 if cal.enabled else 0.0
    dc[D_HEAL_S] = cal.heal_s
    for at, pair in ((D_MAF_V, cal.maf_v), (D_MAP_KPA, cal.map_kpa), (D_BARO_KPA, cal.baro_kpa),
                     (D_TPS_DEG, cal.throttle_deg), (D_EGO_V, cal.ego_v),
                     (D_MAT_DEGC, cal.manifold_temp_degc), (D_ECT_DEGC, cal.coolant_temp_degc),
                     (D_AMB_DEGC, cal.ambient_temp_degc), (D_PLAUS_RATIO, cal.plausibility_ratio)):
        dc[at], dc[at + 1] = pair
    dc[D_SPEED_LOST_RPM] = cal.speed_lost_rpm
    dc[D_RUN_VACUUM] = cal.running_vacuum_ratio
    dc[D_RUN_MAF_G_S] = cal.running_maf_g_s
    dc[D_JUMP_RPM] = cal.speed_jump_rpm
    dc[D_JUMP_HOLD_S] = cal.speed_jump_hold_s
    dc[D_PLAUS_MIN_RPM] = cal.plausibility_min_rpm
    dc[D_FRAME_TIMEOUT_S] = cal.frame_timeout_s
    dc[D_DEF_ECT] = cal.default_coolant_temp_degc
    dc[D_DEF_MAT] = cal.default_manifold_temp_degc
    dc[D_DEF_AMB] = cal.default_ambient_temp_degc
    dc[D_DEF_BARO] = cal.default_baro_kpa
    dc[D_SD_EVERY] = float(sd_every)
    dc[D_DEBOUNCE:] = cal.debounce_s
    dc[D_DEBOUNCE + K_P0101] = cal.plausibility_debounce_s
    sd_cal, tables, offsets = pack_calibration(ecu_cal)
    sd_cal[lay.C_SPEED_DENSITY] = 1.0
    extra = [*cal.map_model_speed_rpm, *cal.map_model_throttle_deg,
             *(z for row in cal.map_model_ratio for z in row)]
    nx, ny = len(cal.map_model_speed_rpm), len(cal.map_model_throttle_deg)
    start = len(tables)
    where = np.array([start, nx, start + nx, ny, start + nx + ny], dtype=np.int64)
    assert len(where) == lay.TB_STRIDE
    return (dc, sd_cal, np.concatenate([tables, np.array(extra, dtype=np.float64)]),
            np.concatenate([offsets, where]))


def reset_diagnosis(st: np.ndarray, codes: np.ndarray) -> None:
    """Power-on state: no code, no timer, the speed-density estimate due at the first step."""
    st[:] = 0.0
    st[X_LAST_RPM] = math.nan
    st[X_JUMP_T] = -math.inf
    st[X_SD_AIR_G_S] = math.nan
    codes[:] = 0.0
    codes[R_SINCE] = math.nan
    codes[R_ABSENT] = math.nan


@njit(cache=True, inline="always", error_model="numpy")
def _low(x: float, dc: np.ndarray, at: int) -> bool:
    return not x >= dc[at]  # NaN is low


@njit(cache=True, inline="always", error_model="numpy")
def _circuit(on: np.ndarray, cond: np.ndarray, k: int) -> bool:
    """The low/high circuit pair at ``k``: set, or its condition present in this step (the
    substitute takes over at the first out-of-range sample; only the code waits for the debounce,
    so a MAF shorted to Vref does not flood the engine for 0.1 s before the code sets)."""
    return on[k] != 0.0 or on[k + 1] != 0.0 or cond[k] != 0.0 or cond[k + 1] != 0.0


@njit(cache=True, error_model="numpy")
def diag_step(dc: np.ndarray, st: np.ndarray, codes: np.ndarray, cond: np.ndarray,
              sd_cal: np.ndarray, tables: np.ndarray, offsets: np.ndarray,
              inputs: np.ndarray, sub: np.ndarray, t_s: float, invalid_frames: int) -> None:
    """One diagnosis step (see :mod:`hil.ecu.diagnosis`): ``sub`` gets the substituted inputs.

    :param cond: float64[N_DTC] scratch, written with this step's conditions (1.0/0.0).
    Jit-compiled; allocates nothing.
    """
    sub[:] = inputs
    if dc[D_ENABLED] == 0.0:
        st[X_LIMP] = 0.0
        return
    rpm = inputs[lay.I_SPEED_RPM]
    map_kpa = inputs[lay.I_MAP_KPA]
    maf_g_s = inputs[lay.I_MAF_G_S]
    tps = inputs[lay.I_THROTTLE_DEG]
    baro = inputs[lay.I_BARO_KPA]
    cond[:] = 0.0
    pairs = ((K_P0102, lay.I_MAF_V, D_MAF_V), (K_P0107, lay.I_MAP_KPA, D_MAP_KPA),
             (K_P2228, lay.I_BARO_KPA, D_BARO_KPA), (K_P0122, lay.I_THROTTLE_DEG, D_TPS_DEG),
             (K_P0131, lay.I_EGO_V, D_EGO_V))
    for lo_code, slot, at in pairs:  # "low" code first, "high" code next
        x = inputs[slot]
        if _low(x, dc, at):
            cond[lo_code] = 1.0
        elif x > dc[at + 1]:
            cond[lo_code + 1] = 1.0
    temps = ((K_P0112, lay.I_MANIFOLD_TEMP_DEGC, D_MAT_DEGC),
             (K_P0117, lay.I_COOLANT_TEMP_DEGC, D_ECT_DEGC),
             (K_P0072, lay.I_AMBIENT_TEMP_DEGC, D_AMB_DEGC))
    for hot_code, slot, at in temps:  # "low" (voltage) code = hot, "high" code = cold
        x = inputs[slot]
        if x > dc[at + 1]:
            cond[hot_code] = 1.0
        elif _low(x, dc, at):
            cond[hot_code + 1] = 1.0
    map_ok = cond[K_P0107] == 0.0 and cond[K_P0108] == 0.0
    maf_ok = cond[K_P0102] == 0.0 and cond[K_P0103] == 0.0
    baro_ok = cond[K_P2228] == 0.0 and cond[K_P2229] == 0.0
    running = ((map_ok and baro_ok and map_kpa < dc[D_RUN_VACUUM] * baro)
               or (maf_ok and maf_g_s > dc[D_RUN_MAF_G_S]))
    lost = dc[D_SPEED_LOST_RPM]
    if _low(rpm, dc, D_SPEED_LOST_RPM) and running:
        cond[K_P0335] = 1.0
    last = st[X_LAST_RPM]
    if rpm >= lost and last >= lost and abs(rpm - last) > dc[D_JUMP_RPM]:
        st[X_JUMP_T] = t_s
    st[X_LAST_RPM] = rpm
    if t_s - st[X_JUMP_T] < dc[D_JUMP_HOLD_S]:
        cond[K_P0336] = 1.0
    timeout = dc[D_FRAME_TIMEOUT_S]
    for code, slot in ((K_U1100, lay.I_ENGINE1_AGE_S), (K_U1101, lay.I_ENGINE2_AGE_S)):
        age = inputs[slot]
        if timeout < age < math.inf:
            cond[code] = 1.0
    if invalid_frames & 1:
        cond[K_U1400] = 1.0
    if invalid_frames & 2:
        cond[K_U1401] = 1.0
    cond[K_P0101] = st[X_IMPLAUSIBLE]  # the latest speed-density evaluation (below)

    # ---- debounce -----------------------------------------------------------------------
    any_cond = False
    for k in range(N_DTC):
        if cond[k] != 0.0:
            any_cond = True
            break
    if any_cond or st[X_BUSY] != 0.0:
        heal = dc[D_HEAL_S]
        busy = any_cond
        for k in range(N_DTC):
            if cond[k] != 0.0:
                codes[R_ABSENT, k] = math.nan
                if math.isnan(codes[R_SINCE, k]):
                    codes[R_SINCE, k] = t_s
                # TIME_EPS_S: 20 steps of 5 ms are 0.1 s, whatever the rounding of k * 0.005
                if (codes[R_ON, k] == 0.0
                        and t_s - codes[R_SINCE, k] >= dc[D_DEBOUNCE + k] - TIME_EPS_S):
                    codes[R_ON, k] = 1.0
                    codes[R_EVER, k] = 1.0
                    codes[R_SEQ, k] = st[X_SEQ]
                    st[X_SEQ] += 1.0
            else:
                codes[R_SINCE, k] = math.nan
                if codes[R_ON, k] != 0.0:
                    if math.isnan(codes[R_ABSENT, k]):
                        codes[R_ABSENT, k] = t_s
                    if t_s - codes[R_ABSENT, k] >= heal - TIME_EPS_S:
                        codes[R_ON, k] = 0.0
                        codes[R_ABSENT, k] = math.nan
            if codes[R_ON, k] != 0.0:
                busy = True
        st[X_BUSY] = 1.0 if busy else 0.0

    # ---- substitutes ----------------------------------------------------------------------
    on = codes[R_ON]
    limp = 0
    if _circuit(on, cond, K_P2228):
        baro = dc[D_DEF_BARO]
        sub[lay.I_BARO_KPA] = baro
        limp |= LIMP_BARO_DEFAULT
    if _circuit(on, cond, K_P0107):
        sub[lay.I_MAP_KPA] = baro * lookup2d(tables, offsets, T_MAP_MODEL, rpm, tps)
        limp |= LIMP_MAP_MODEL
    for hot_code, slot, flag, at in ((K_P0112, lay.I_MANIFOLD_TEMP_DEGC,
                                      LIMP_MANIFOLD_TEMP_DEFAULT, D_DEF_MAT),
                                     (K_P0117, lay.I_COOLANT_TEMP_DEGC, LIMP_COOLANT_DEFAULT,
                                      D_DEF_ECT),
                                     (K_P0072, lay.I_AMBIENT_TEMP_DEGC, LIMP_AMBIENT_DEFAULT,
                                      D_DEF_AMB)):
        if _circuit(on, cond, hot_code):
            sub[slot] = dc[at]
            limp |= flag
    if _circuit(on, cond, K_P0131):
        sub[lay.I_EGO_V] = math.nan  # the controller's conditioning: implausible, loop open
        limp |= LIMP_EGO_OPEN_LOOP
    if on[K_P0335] != 0.0:
        limp |= LIMP_NO_SPEED

    # ---- the ECU's own speed-density air flow: every step while it replaces the MAF, else
    # every D_SD_EVERY steps for the plausibility check (its 1 s debounce needs no more)
    maf_sub = _circuit(on, cond, K_P0102) or on[K_P0101] != 0.0
    st[X_SD_COUNTDOWN] -= 1.0
    if maf_sub or st[X_SD_COUNTDOWN] <= 0.0:
        st[X_SD_COUNTDOWN] = dc[D_SD_EVERY]
        sd_state = st[X_SD_STATE:X_SD_OUT]
        sd_out = st[X_SD_OUT:]
        sd_state[lay.S_FIRST] = 1.0
        ecu_step(sd_state, sd_cal, tables, offsets, sub, sd_out, t_s)
        sd = sd_out[lay.O_AIR_G_S]
        st[X_SD_AIR_G_S] = sd
        implausible = False
        if map_ok and maf_ok and rpm >= dc[D_PLAUS_MIN_RPM] and sd > 0.0:
            ratio = maf_g_s / sd
            implausible = not (dc[D_PLAUS_RATIO] <= ratio <= dc[D_PLAUS_RATIO + 1])
        st[X_IMPLAUSIBLE] = 1.0 if implausible else 0.0
    if maf_sub:
        sub[lay.I_MAF_G_S] = st[X_SD_AIR_G_S]
        limp |= LIMP_SPEED_DENSITY
    st[X_LIMP] = float(limp)


@njit(cache=True, error_model="numpy")
def ecu_diag_step(state: np.ndarray, cal: np.ndarray, inputs: np.ndarray, out: np.ndarray,
                  t_s: float, dc: np.ndarray, st: np.ndarray, codes: np.ndarray,
                  cond: np.ndarray, sd_cal: np.ndarray, tables: np.ndarray,
                  offsets: np.ndarray, sub: np.ndarray, invalid_frames: int) -> None:
    """One ECU step with diagnosis in front: :func:`diag_step` on ``inputs``, then the controller
    :func:`~hil.ecu.kernel.ecu_step` on the substituted inputs ``sub``, in one call.

    ``tables``/``offsets`` are the diagnosis' (:func:`pack_diagnosis`): the controller's tables
    with the MAP model appended, so the controller reads the same values at the same offsets.
    While no code is set ``sub`` equals ``inputs`` bit for bit and the outputs are those of
    ``ecu_step`` alone. Jit-compiled; allocates nothing.
    """
    diag_step(dc, st, codes, cond, sd_cal, tables, offsets, inputs, sub, t_s, invalid_frames)
    ecu_step(state, cal, tables, offsets, sub, out, t_s)
