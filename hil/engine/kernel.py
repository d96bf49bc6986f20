"""The step kernel: one explicit-Euler step of the Weeks & Moskwa plant, and an offline run loop.

State (:class:`EngineState`, opaque to the layers above): the continuous states ``x[X_*]``, a
ring of past samples for the delay lines (fuel transport, induction-to-power, EGO event and
transport delays; see :mod:`hil.engine.delay`); the stall flag and the ring's head and count sit
in the state vector as exact integers, so the state is two arrays. ``step`` is ``@njit`` and takes
exactly ``(EngineState, EngineParams, float64[::1], float, float64[::1])`` so other layers can
call it from their own njit loops. It never allocates and returns a ``layout.STATUS_*`` code.

Speed and compile time: the physics is written once, in ``step`` itself; ``evaluate`` runs
``step`` and puts the states back, so the physics has one compiled copy, the one the runners call.
It calls the subsystem cores (``*_tab`` in flows, fuel and torque), functions of their own compiled
once and shared with the trim, which take the table array, their tables' offsets and the few
constants they use. They never take the whole :class:`~hil.engine.params.EngineParams`: a
non-inlined njit call passes a tuple field by field, and with the 56-field record each core call
cost more than its physics (``scripts/bench_kernel.py --root``: about 440 ns of CPU per step with
everything inlined, 750 ns with the cores called taking the record, 520 ns with slim cores, 450-480
ns with the physics inlined into the step as well, interleaved on a busy host).

Numba's IR inlining (``inline="always"``) is kept to the leaves of the hot path (table look-ups,
the delay ring's search), because it is what the first compile pays for: it copies the callee into
every call site and re-runs Numba's passes on the copy, and ``copy.deepcopy`` of a callee's IR
costs about its blocks times its variables, so a big callee is expensive to inline even once.
With the physics in a function ``_outputs`` inlined into ``step``, ``step`` took 11-12 s of CPU
to compile, 7 s of it in the inlining pass; with the physics in ``step``'s body 7 s; with one
search of the ring per distinct delay (four, :func:`~hil.engine.delay.ring_locate`) instead of
one per delayed channel (seven ``ring_read``) 3.5 s (``scripts/bench_coldstart.py --profile``).
A delay-ring read as a call of its own (no IR inlining) compiles fast but made the step about
1.4 times as slow (one interleaved run on a busy host): LLVM does not inline it (too big), and
each call passes two arrays field by field. Each kernel is compiled for one signature: a
literal argument (a module constant such as a delay channel ``H_*``) would compile a non-inlined
callee once per value. The numpy error model makes a division by zero an ``inf``/``nan`` that the
state guard reports instead of an exception.

Timing of ``y``: states (speed, MAP, x_egr, film, crank, time) are the values *after* the step;
flows and torques are the values the step used (evaluated at its start). At a steady state the two
coincide; in a transient they differ by one step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from hil.engine import layout as lay
from hil.engine.delay import ring_begin, ring_capacity, ring_locate, ring_reset
from hil.engine.flows import air_in_tab, exhaust_tab, orifice_tab, port_flow_tab
from hil.engine.fuel import gamma_fast_before_ivc, injection_tab
from hil.engine.params import EngineParams
from hil.engine.torque import friction_tab, indicated_tab, mbt_tab

# ---- continuous states x ---------------------------------------------------------------------
X_SPEED_RAD_S = 0
X_MAP_KPA = 1
X_EGR_FRACTION = 2  # EGR mass fraction in the manifold
X_FUEL_SLOW_KG_S = 3  # mdot_fs1: fuel leaving the wall film
X_CRANK_DEG = 4  # accumulated crank angle
X_TIME_S = 5
X_STALLED = 6  # 1.0 once the engine has stopped
X_RING = 7  # X_RING, X_RING + 1: the delay ring's newest row and sample count
N_X = 9

# ---- delay-line channels (columns of the ring) -----------------------------------------------
H_FI_BEFORE_IVC = 0  # mdot_fi * gamma (fast fuel that enters with this intake event)
H_FI_AFTER_IVC = 1  # mdot_fi * (1 - gamma) (fast fuel that waits two more revolutions)
H_FI = 2  # mdot_fi (the film's input)
H_AO = 3  # port air (induction-to-power)
H_AF = 4  # port A/F (induction-to-power and EGO)
H_MAP = 5  # Pman (induction-to-power)
N_H = 6
# their columns in the ring (column 0 is the time stamp)
C_FI_BEFORE_IVC = 1 + H_FI_BEFORE_IVC
C_FI_AFTER_IVC = 1 + H_FI_AFTER_IVC
C_FI = 1 + H_FI
C_AO = 1 + H_AO
C_AF = 1 + H_AF
C_MAP = 1 + H_MAP


#: A/F reported when no fuel reaches the port (beyond every AFI table: misfire)
AF_NO_FUEL = 99.0
#: the delay lines hold the longest delay down to this speed; below it delays are clamped
MIN_HISTORY_SPEED_RPM = 300.0


class EngineState(NamedTuple):
    """Opaque plant state: arrays only, so njit code can hold and pass it."""

    x: np.ndarray  # float64[::1] (N_X,) states X_*, the stall flag and the ring indices
    hist: np.ndarray  # float64[:, ::1] (capacity, 1 + N_H) delay ring: time, channels H_*


def history_seconds(p: EngineParams, min_speed_rpm: float = MIN_HISTORY_SPEED_RPM) -> float:
    """Longest delay the ring must hold: the longest crank-angle delay at ``min_speed_rpm``."""
    w_min = min_speed_rpm * math.pi / 30.0
    fuel_deg = p.cmd_to_soi_deg + p.soi_to_ivc_max_deg + 720.0
    deg = max(fuel_deg, p.induction_to_power_deg, p.ego_event_delay_deg)
    return deg * math.pi / (180.0 * w_min) + p.ego_transport_delay_s


def new_state(p: EngineParams, dt_s: float) -> EngineState:
    """A state at standstill, MAP at standard pressure, empty history. Trim it before running.

    The ring capacity is sized for step ``dt_s``; a smaller step later still works, with delays
    clamped sooner at low speed.
    """
    cap = ring_capacity(history_seconds(p), dt_s)
    st = EngineState(
        x=np.zeros(N_X),
        hist=np.zeros((cap, 1 + N_H)),
    )
    st.x[X_MAP_KPA] = p.pstd_kpa
    # run by Python: a call of the njit function from here would compile it for this one use
    ring_reset.py_func(st.hist, st.x, X_RING)
    return st


@njit(cache=True, error_model="numpy")
def evaluate(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float, y: np.ndarray) -> int:
    """Fill ``y`` at the current state without advancing it (``y[Y_TIME_S]`` = current time).

    It writes the current sample into the delay lines (the same one the next ``step`` writes).
    It runs :func:`step` and puts the states back (one compiled copy of the physics, the one the
    runners use, instead of a second one); the outputs that ``step`` sets from the new states are
    then set from the current ones, with the same expressions as in ``step``.
    """
    x = st.x
    w = x[X_SPEED_RAD_S]
    pman = x[X_MAP_KPA]
    x_egr = x[X_EGR_FRACTION]
    fs1 = x[X_FUEL_SLOW_KG_S]
    crank = x[X_CRANK_DEG]
    t = x[X_TIME_S]
    stalled = x[X_STALLED]
    step(st, p, u, dt_s, y)
    x[X_SPEED_RAD_S] = w
    x[X_MAP_KPA] = pman
    x[X_EGR_FRACTION] = x_egr
    x[X_FUEL_SLOW_KG_S] = fs1
    x[X_CRANK_DEG] = crank
    x[X_TIME_S] = t
    x[X_STALLED] = stalled
    y[lay.Y_TIME_S] = t
    y[lay.Y_SPEED_RAD_S] = w
    y[lay.Y_SPEED_RPM] = w * 30.0 / math.pi
    y[lay.Y_MAP_KPA] = pman
    y[lay.Y_X_EGR] = x_egr
    y[lay.Y_M_FILM_KG] = p.tau_film_s * fs1
    y[lay.Y_STALLED] = stalled
    y[lay.Y_CRANK_DEG] = crank
    return lay.STATUS_STALLED if stalled != 0.0 else lay.STATUS_OK


@njit(cache=True, error_model="numpy")
def step(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float, y: np.ndarray) -> int:
    """Advance the plant one explicit-Euler step of ``dt_s`` seconds and fill every ``y[Y_*]``.

    :param u: float64[::1] (N_U,) inputs, indexed by ``layout.U_*``.
    :param y: float64[::1] (N_Y,) outputs, indexed by ``layout.Y_*``; states after the step.
    :return: ``STATUS_OK``; ``STATUS_STALLED`` while the speed is held at zero;
        ``STATUS_NONFINITE`` / ``STATUS_PRESSURE_RANGE`` if the new state would be non-finite or
        MAP would leave [min_map_kpa, max_map_kpa] (the step is then not committed).
    """
    # the arrays are taken out of the state and parameter tuples once: every array taken out
    # of a tuple costs an atomic reference-count pair
    x = st.x
    hist = st.hist
    tab = p.tables
    # ---- the physics: y at the current state and the derivatives -------------------------
    w = x[X_SPEED_RAD_S]
    pman = x[X_MAP_KPA]
    x_egr = x[X_EGR_FRACTION]
    fs1 = x[X_FUEL_SLOW_KG_S]
    t = x[X_TIME_S]
    pamb = u[lay.U_PAMB_KPA]
    tamb = u[lay.U_TAMB_K]

    # air in (A) and out (B)
    m_thr, m_iac, m_leak = air_in_tab(
        tab, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, u[lay.U_THROTTLE_DEG], u[lay.U_IAC_FLOW_STD_KG_S],
        p.leak_area_m2 + u[lay.U_LEAK_AREA_M2], pamb, tamb, pman,
    )
    m_ai = m_thr + m_iac + m_leak
    m_port, eta_v = port_flow_tab(
        tab, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k, w, pman
    )
    m_ao = (1.0 - x_egr) * m_port
    m_egro = x_egr * m_port

    # injection (C): this step's sample, then the delayed fuel paths
    soi = u[lay.U_SOI_IVC_DEG]
    m_fi, pw_s = injection_tab(
        tab, p.inj_inv_at, p.inj_inv_n, p.ncyl, w, m_ao, u[lay.U_IDEAL_AF],
        u[lay.U_FUEL_PER_PULSE_KG], u[lay.U_PW_S],
    )
    gamma = gamma_fast_before_ivc(pw_s, w, soi)
    row = ring_begin(hist, x, X_RING, t)
    hist[row, 1 + H_FI_BEFORE_IVC] = m_fi * gamma
    hist[row, 1 + H_FI_AFTER_IVC] = m_fi * (1.0 - gamma)
    hist[row, 1 + H_FI] = m_fi
    hist[row, 1 + H_AO] = m_ao
    hist[row, 1 + H_MAP] = pman
    w_d = max(w, 1e-9)
    s_per_deg = math.pi / (180.0 * w_d)  # crank angle -> time at the current speed
    dt1 = (p.cmd_to_soi_deg + soi) * s_per_deg
    dt2 = 4.0 * math.pi / w_d
    # delayed values: one search of the ring per delay, shared by the channels read at it
    i, j, wt = ring_locate(hist, x, X_RING, dt1, dt_s)
    m_ff3 = p.eps_fast * (hist[i, C_FI_BEFORE_IVC]
                          + wt * (hist[j, C_FI_BEFORE_IVC] - hist[i, C_FI_BEFORE_IVC]))
    m_film_in = (1.0 - p.eps_fast) * (hist[i, C_FI] + wt * (hist[j, C_FI] - hist[i, C_FI]))
    i, j, wt = ring_locate(hist, x, X_RING, dt1 + dt2, dt_s)
    m_ff2 = p.eps_fast * (hist[i, C_FI_AFTER_IVC]
                          + wt * (hist[j, C_FI_AFTER_IVC] - hist[i, C_FI_AFTER_IVC]))
    m_fo = m_ff2 + m_ff3 + fs1
    af_port = m_ao / m_fo if m_fo > 1e-12 else AF_NO_FUEL
    if af_port > AF_NO_FUEL:
        af_port = AF_NO_FUEL
    hist[row, 1 + H_AF] = af_port

    # torque (D): air charge, A/F and MAP one induction-to-power delay back
    dt_it = p.induction_to_power_deg * s_per_deg
    i, j, wt = ring_locate(hist, x, X_RING, dt_it, dt_s)
    m_ao_d = hist[i, C_AO] + wt * (hist[j, C_AO] - hist[i, C_AO])
    af_d = hist[i, C_AF] + wt * (hist[j, C_AF] - hist[i, C_AF])
    pman_d = hist[i, C_MAP] + wt * (hist[j, C_MAP] - hist[i, C_MAP])
    if u[lay.U_SPARK_MBT] > 0.0:
        spark = mbt_tab(
            tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, w, pman, x_egr
        )
    else:
        spark = u[lay.U_SPARK_DEG]
    t_ind, afi, sigma_mbt = indicated_tab(
        tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, p.etaf_at, p.etaf_nx,
        p.etaf_ny, p.afi_at, p.afi_n, p.si_at, p.si_n, p.qlhv_j_kg, p.af_stoich,
        w, pman_d, m_ao_d, af_d, spark, x_egr,
    )
    t_fp = friction_tab(tab, p.tfp_at, p.tfp_nx, p.tfp_ny, w, pman)
    t_load = u[lay.U_LOAD_TORQUE_NM]

    # exhaust and EGR (E)
    pexh, texh = exhaust_tab(
        tab, p.texh_at, p.texh_nx, p.texh_ny, p.k_exh_kpa_s2_kg2, p.texh_ref_k, w, pman,
        m_port + m_fo, pamb,
    )
    m_egri = orifice_tab(
        tab, p.pri_at, p.pri_n, p.r_j_kg_k, p.psi_choked, u[lay.U_EGR_CDA_M2], pexh, texh, pman
    )
    dt_ego = p.ego_event_delay_deg * s_per_deg + p.ego_transport_delay_s
    i, j, wt = ring_locate(hist, x, X_RING, dt_ego, dt_s)
    af_exh = hist[i, C_AF] + wt * (hist[j, C_AF] - hist[i, C_AF])

    # derivatives (B, C, rotational dynamics)
    m_man = pman * 1e3 * p.vman_m3 / (p.r_j_kg_k * p.tman_k)
    d_pman = p.r_j_kg_k * p.tman_k / p.vman_m3 * (m_ai + m_egri - m_port) / 1000.0
    d_xegr = (m_egri * (1.0 - x_egr) - x_egr * m_ai) / m_man
    d_fs1 = (m_film_in - fs1) / p.tau_film_s
    d_w = (t_ind - t_fp - t_load) / p.inertia_kg_m2

    y[lay.Y_TIME_S] = t
    y[lay.Y_THROTTLE_DEG] = u[lay.U_THROTTLE_DEG]
    y[lay.Y_SPEED_RAD_S] = w
    y[lay.Y_SPEED_RPM] = w * 30.0 / math.pi
    y[lay.Y_MAP_KPA] = pman
    y[lay.Y_PEXH_KPA] = pexh
    y[lay.Y_TEXH_K] = texh
    y[lay.Y_TMAN_K] = p.tman_k
    y[lay.Y_MDOT_THROT_KG_S] = m_thr
    y[lay.Y_MDOT_IAC_KG_S] = m_iac
    y[lay.Y_MDOT_LEAK_KG_S] = m_leak
    y[lay.Y_MDOT_AI_KG_S] = m_ai
    y[lay.Y_MDOT_AO_KG_S] = m_ao
    y[lay.Y_MDOT_EGRI_KG_S] = m_egri
    y[lay.Y_MDOT_EGRO_KG_S] = m_egro
    y[lay.Y_MDOT_FI_KG_S] = m_fi
    y[lay.Y_MDOT_FO_KG_S] = m_fo
    y[lay.Y_AF_PORT] = af_port
    y[lay.Y_AF_EXH] = af_exh
    y[lay.Y_TORQUE_IND_NM] = t_ind
    y[lay.Y_TORQUE_FP_NM] = t_fp
    y[lay.Y_TORQUE_LOAD_NM] = t_load
    y[lay.Y_TORQUE_BRAKE_NM] = t_ind - t_fp
    y[lay.Y_SPARK_ADV_DEG] = spark
    y[lay.Y_SPARK_MBT_DEG] = sigma_mbt
    y[lay.Y_X_EGR] = x_egr
    y[lay.Y_GAMMA] = gamma
    y[lay.Y_M_FILM_KG] = p.tau_film_s * fs1
    y[lay.Y_ETA_V] = eta_v
    y[lay.Y_PAMB_KPA] = pamb
    y[lay.Y_TAMB_K] = tamb
    y[lay.Y_MISFIRE] = 1.0 if (afi <= 0.0 and w > 0.0) else 0.0
    y[lay.Y_STALLED] = x[X_STALLED]
    y[lay.Y_CRANK_DEG] = x[X_CRANK_DEG]
    # ---- the Euler step ----------------------------------------------------------------
    w_new = x[X_SPEED_RAD_S] + dt_s * d_w
    p_new = x[X_MAP_KPA] + dt_s * d_pman
    xe_new = x[X_EGR_FRACTION] + dt_s * d_xegr
    fs_new = x[X_FUEL_SLOW_KG_S] + dt_s * d_fs1
    if not (
        math.isfinite(w_new) and math.isfinite(p_new) and math.isfinite(xe_new) and math.isfinite(fs_new)
    ):
        return lay.STATUS_NONFINITE
    if p_new < p.min_map_kpa or p_new > p.max_map_kpa:
        return lay.STATUS_PRESSURE_RANGE
    status = lay.STATUS_OK
    if w_new <= 0.0:
        # a stalled engine stops; it does not run backwards (a restart sets the speed from outside)
        w_new = 0.0
        x[X_STALLED] = 1.0
        status = lay.STATUS_STALLED
    else:
        x[X_STALLED] = 0.0
    x[X_CRANK_DEG] += dt_s * x[X_SPEED_RAD_S] * 180.0 / math.pi
    x[X_SPEED_RAD_S] = w_new
    x[X_MAP_KPA] = p_new
    x[X_EGR_FRACTION] = min(max(xe_new, 0.0), 1.0)
    x[X_FUEL_SLOW_KG_S] = max(fs_new, 0.0)
    x[X_TIME_S] += dt_s
    y[lay.Y_TIME_S] = x[X_TIME_S]
    y[lay.Y_SPEED_RAD_S] = w_new
    y[lay.Y_SPEED_RPM] = w_new * 30.0 / math.pi
    y[lay.Y_MAP_KPA] = p_new
    y[lay.Y_X_EGR] = x[X_EGR_FRACTION]
    y[lay.Y_M_FILM_KG] = p.tau_film_s * x[X_FUEL_SLOW_KG_S]
    y[lay.Y_STALLED] = x[X_STALLED]
    y[lay.Y_CRANK_DEG] = x[X_CRANK_DEG]
    return status


@njit(cache=True, error_model="numpy")
def run(
    st: EngineState,
    p: EngineParams,
    u_rows: np.ndarray,
    dt_s: float,
    record_every: int,
    y_rec: np.ndarray,
) -> tuple[int, int, int]:
    """Run ``u_rows.shape[0]`` steps, input row k for step k, recording ``y`` every ``record_every``.

    :param u_rows: float64[:, ::1] (n_steps, N_U).
    :param y_rec: float64[:, ::1] (>= n_steps // record_every, N_Y), filled after every
        ``record_every``-th step.
    :return: (status, steps_done, rows_written). Stops at the first NONFINITE or PRESSURE_RANGE
        status; a stall is reported as the status but the run continues.
    """
    y = np.empty(lay.N_Y)
    status = lay.STATUS_OK
    rows = 0
    n = u_rows.shape[0]
    for k in range(n):
        s = step(st, p, u_rows[k], dt_s, y)
        if s == lay.STATUS_NONFINITE or s == lay.STATUS_PRESSURE_RANGE:
            return s, k, rows
        if s != lay.STATUS_OK:
            status = s
        if (k + 1) % record_every == 0 and rows < y_rec.shape[0]:
            y_rec[rows, :] = y
            rows += 1
    return status, n, rows


__all__ = [
    "AF_NO_FUEL",
    "MIN_HISTORY_SPEED_RPM",
    "N_H",
    "N_X",
    "X_CRANK_DEG",
    "X_EGR_FRACTION",
    "X_FUEL_SLOW_KG_S",
    "X_MAP_KPA",
    "X_RING",
    "X_SPEED_RAD_S",
    "X_STALLED",
    "X_TIME_S",
    "EngineState",
    "evaluate",
    "history_seconds",
    "new_state",
    "run",
    "step",
]
