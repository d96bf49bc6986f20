"""Index constants of the plant's input vector ``u`` and output vector ``y`` (both ``float64[::1]``).

These are the contract between the plant and everything above it (actuator and sensor models, the
runners, the signal log): a layer above the plant writes ``u[U_...]`` and reads ``y[Y_...]`` and
never looks inside the plant state. Units are in the names.
"""

from __future__ import annotations

from typing import Final

# ---- inputs u: what drives the plant during one step -------------------------------------------
U_THROTTLE_DEG: Final = 0  # throttle plate angle above closed, deg
U_LOAD_TORQUE_NM: Final = 1  # external load torque on the crankshaft, N m
U_PAMB_KPA: Final = 2  # ambient (upstream of throttle) pressure, kPa
U_TAMB_K: Final = 3  # ambient temperature, K
U_FUEL_PER_PULSE_KG: Final = 4  # fuel mass per injection from the injector model, kg
#   (ignored if U_IDEAL_AF > 0); the plant makes it a flow: mdot_fi = m_inj * ncyl * w / (4 pi),
#   so a held command tracks speed
U_PW_S: Final = 5  # injector pulse width per injection, s (for gamma; ignored if U_IDEAL_AF > 0)
U_SOI_IVC_DEG: Final = 6  # start of injection to intake valve closing, crank deg
U_SPARK_DEG: Final = 7  # spark advance, deg BTDC (ignored if U_SPARK_MBT > 0)
U_SPARK_MBT: Final = 8  # 1.0: spark at sigma_MBT(N, Pman) + EGR correction from the true state
U_IAC_FLOW_STD_KG_S: Final = 9  # IAC choked flow at std conditions (from the IAC table), kg/s
U_EGR_CDA_M2: Final = 10  # effective open area of the EGR valve, m^2
U_IDEAL_AF: Final = 11  # > 0: ideal feed-forward fuel, mdot_fi = true port air / U_IDEAL_AF
U_LEAK_AREA_M2: Final = 12  # unmetered leak area into the manifold (a disturbance), m^2
N_U: Final = 13

U_NAMES: Final = (
    "throttle_deg",
    "load_torque_nm",
    "pamb_kpa",
    "tamb_k",
    "fuel_per_pulse_kg",
    "pw_s",
    "soi_to_ivc_deg",
    "spark_cmd_deg",
    "spark_mbt",
    "iac_flow_std_kg_s",
    "egr_cda_m2",
    "ideal_af",
    "leak_area_m2",
)

# ---- outputs y: the engine variables after a step ----------------------------------------------
Y_TIME_S: Final = 0
Y_THROTTLE_DEG: Final = 1
Y_SPEED_RAD_S: Final = 2
Y_SPEED_RPM: Final = 3
Y_MAP_KPA: Final = 4
Y_PEXH_KPA: Final = 5
Y_TEXH_K: Final = 6
Y_TMAN_K: Final = 7
Y_MDOT_THROT_KG_S: Final = 8  # through the throttle plate (includes its clearance leak)
Y_MDOT_IAC_KG_S: Final = 9
Y_MDOT_LEAK_KG_S: Final = 10  # extra leak / vacuum leak
Y_MDOT_AI_KG_S: Final = 11  # total air into the manifold = throttle + IAC + leak
Y_MDOT_AO_KG_S: Final = 12  # air out through the ports
Y_MDOT_EGRI_KG_S: Final = 13
Y_MDOT_EGRO_KG_S: Final = 14
Y_MDOT_FI_KG_S: Final = 15  # injected fuel
Y_MDOT_FO_KG_S: Final = 16  # fuel entering the cylinders
Y_AF_PORT: Final = 17
Y_AF_EXH: Final = 18  # A/F arriving at the EGO site (event + transport delay)
Y_TORQUE_IND_NM: Final = 19
Y_TORQUE_FP_NM: Final = 20  # friction + pumping
Y_TORQUE_LOAD_NM: Final = 21
Y_TORQUE_BRAKE_NM: Final = 22
Y_SPARK_ADV_DEG: Final = 23
Y_SPARK_MBT_DEG: Final = 24
Y_X_EGR: Final = 25  # EGR mass fraction in the manifold
Y_GAMMA: Final = 26  # fraction of fast fuel injected before IVC
Y_M_FILM_KG: Final = 27  # wall film mass
Y_ETA_V: Final = 28
Y_PAMB_KPA: Final = 29
Y_TAMB_K: Final = 30
Y_MISFIRE: Final = 31  # 1.0 while AFI = 0 (lean or rich misfire)
Y_STALLED: Final = 32  # 1.0 once the engine has stopped
Y_CRANK_DEG: Final = 33  # accumulated crank angle, deg
N_Y: Final = 34

Y_NAMES: Final = (
    "time_s",
    "throttle_deg",
    "speed_rad_s",
    "speed_rpm",
    "map_kpa",
    "pexh_kpa",
    "texh_k",
    "tman_k",
    "mdot_throt_kg_s",
    "mdot_iac_kg_s",
    "mdot_leak_kg_s",
    "mdot_ai_kg_s",
    "mdot_ao_kg_s",
    "mdot_egri_kg_s",
    "mdot_egro_kg_s",
    "mdot_fi_kg_s",
    "mdot_fo_kg_s",
    "af_port",
    "af_exh",
    "torque_ind_nm",
    "torque_fp_nm",
    "torque_load_nm",
    "torque_brake_nm",
    "spark_adv_deg",
    "spark_mbt_deg",
    "x_egr",
    "gamma",
    "m_film_kg",
    "eta_v",
    "pamb_kpa",
    "tamb_k",
    "misfire",
    "stalled",
    "crank_deg",
)

assert len(U_NAMES) == N_U and len(Y_NAMES) == N_Y

# ---- kernel status codes (returned by the step kernel; the Python layer raises or reports) -----
STATUS_OK: Final = 0
STATUS_STALLED: Final = 1  # speed reached zero; state held at zero speed (reported, not an error)
STATUS_NONFINITE: Final = 2  # a state became NaN or infinite (the step was not committed)
STATUS_PRESSURE_RANGE: Final = 3  # manifold pressure left [engine.min_map_kpa, engine.max_map_kpa]
STATUS_NAMES: Final = ("ok", "stalled", "non-finite state", "manifold pressure out of range")
