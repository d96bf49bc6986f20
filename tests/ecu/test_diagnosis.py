"""Diagnosis of the reference ECU on synthetic input sequences: what the ECU decodes from faulted
frames, computed by hand from the shipped transfer functions and the DBC scaling.

MAP/baro: code 0 (0 V) decodes to 4.7222 kPa, code 255 (5 V) to 110.2778 kPa. TPS: 0 V = -11.25 deg,
5 V = 101.25 deg. MAF: 0 V = 0 g/s, 5 V = 250 g/s (1 + 4 sqrt(mdot/250)). EGO: 0 V / 5 V. An open
NTC (pull-up) reads -40 degC, a shorted one 215 degC.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.ecu import ReferenceEcu
from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.diagnosis import (
    DTC_CODES,
    DTC_COLUMNS,
    INVALID_ENGINE1,
    LIMP_COOLANT_DEFAULT,
    LIMP_EGO_OPEN_LOOP,
    LIMP_MAP_MODEL,
    LIMP_NO_SPEED,
    LIMP_SPEED_DENSITY,
    Diagnosis,
    DiagnosisCalibration,
    dtc_code,
    dtc_number,
)
from hil.ecu.signals import FAULT_EGO
from hil.errors import ConfigError

DT = 0.005
MAP_GND, MAP_SUP = 4.72222222222222, 110.277777777778


def healthy() -> np.ndarray:
    """Part load, 2500 rpm, 50 kPa, warm; MAF set to the speed-density value later."""
    i = np.zeros(lay.N_IN)
    i[lay.I_SPEED_RPM], i[lay.I_MAP_KPA], i[lay.I_THROTTLE_DEG] = 2500.0, 50.0, 8.0
    i[lay.I_MAF_V], i[lay.I_EGO_V] = 2.2, 0.45
    i[lay.I_MANIFOLD_TEMP_DEGC], i[lay.I_COOLANT_TEMP_DEGC] = 27.0, 90.0
    i[lay.I_AMBIENT_TEMP_DEGC], i[lay.I_BARO_KPA] = 25.0, 101.3
    i[lay.I_ENGINE1_AGE_S], i[lay.I_ENGINE2_AGE_S] = 0.004, 0.02
    return i


@pytest.fixture
def diag(cal: EcuCalibration) -> Diagnosis:
    return Diagnosis(DiagnosisCalibration(), cal)


def plausible(diag: Diagnosis, i: np.ndarray) -> np.ndarray:
    """``i`` with MAF at the ECU's own speed-density estimate (a healthy meter)."""
    probe = Diagnosis(diag.cal, diag.ecu_cal)
    probe.step(i, 0.0)
    i[lay.I_MAF_G_S] = probe.sd_air_g_s
    return i


def run(diag: Diagnosis, i: np.ndarray, t0: float, t1: float, invalid: int = 0) -> float:
    """Step from t0 to t1 (exclusive); returns the end time."""
    n = round((t1 - t0) / DT)
    for k in range(n):
        diag.step(i, t0 + k * DT, invalid)
    return t0 + n * DT


def set_time(diag: Diagnosis, code: str, i: np.ndarray, t0: float, limit_s: float,
             invalid: int = 0) -> float:
    """The time ``code`` sets, stepping ``i`` from ``t0`` for at most ``limit_s``."""
    for k in range(round(limit_s / DT) + 1):
        diag.step(i, t0 + k * DT, invalid)
        if diag.is_active(code):
            return k * DT
    return math.inf


# (code, input slot, faulted value): one per sensor x fault that sets a code
CASES = [
    ("P0107", lay.I_MAP_KPA, MAP_GND),  # MAP short to ground / open (pull-down)
    ("P0108", lay.I_MAP_KPA, MAP_SUP),  # MAP short to supply
    ("P2228", lay.I_BARO_KPA, MAP_GND),
    ("P2229", lay.I_BARO_KPA, MAP_SUP),
    ("P0102", lay.I_MAF_V, 0.0),  # MAF short to ground / open
    ("P0103", lay.I_MAF_V, 5.0),  # MAF short to supply
    ("P0122", lay.I_THROTTLE_DEG, -11.25),
    ("P0123", lay.I_THROTTLE_DEG, 101.25),
    ("P0131", lay.I_EGO_V, 0.0),
    ("P0132", lay.I_EGO_V, 5.0),
    ("P0112", lay.I_MANIFOLD_TEMP_DEGC, 215.0),  # IAT short to ground: reads hot
    ("P0113", lay.I_MANIFOLD_TEMP_DEGC, -40.0),  # IAT open: reads cold
    ("P0117", lay.I_COOLANT_TEMP_DEGC, 215.0),
    ("P0118", lay.I_COOLANT_TEMP_DEGC, -40.0),
    ("P0072", lay.I_AMBIENT_TEMP_DEGC, 215.0),
    ("P0073", lay.I_AMBIENT_TEMP_DEGC, -40.0),
    ("P0335", lay.I_SPEED_RPM, 0.0),  # speed lost while the manifold shows vacuum
    ("U1100", lay.I_ENGINE1_AGE_S, 0.2),
    ("U1101", lay.I_ENGINE2_AGE_S, 0.2),
]


@pytest.mark.parametrize(("code", "slot", "value"), CASES, ids=[c[0] for c in CASES])
def test_code_sets_within_debounce_and_heals(diag: Diagnosis, code: str, slot: int,
                                             value: float) -> None:
    good = plausible(diag, healthy())
    t = run(diag, good, 0.0, 1.0)
    assert diag.active_codes() == []
    bad = good.copy()
    bad[slot] = value
    dt_set = set_time(diag, code, bad, t, 0.5)
    assert 0.1 <= dt_set <= 0.1 + DT + 1e-9
    t = run(diag, bad, t + dt_set + DT, t + 2.0)
    assert diag.is_active(code)  # stays while the fault does
    t = run(diag, good, t, t + 0.995)
    assert diag.is_active(code)  # heal time 1 s not yet over
    run(diag, good, t, t + 0.01)
    assert not diag.is_active(code) and code in diag.history()


def test_map_short_to_ground_substitutes_the_estimate(diag: Diagnosis) -> None:
    good = plausible(diag, healthy())
    t = run(diag, good, 0.0, 0.5)
    bad = good.copy()
    bad[lay.I_MAP_KPA] = MAP_GND
    sub = diag.step(bad, t)
    # the substitute takes over at the first sample out of range; the code waits for the debounce
    ratio = diag.map_estimate_kpa(2500.0, 8.0, 1.0)
    assert sub[lay.I_MAP_KPA] == pytest.approx(101.3 * ratio) and diag.limp & LIMP_MAP_MODEL
    assert not diag.is_active("P0107")
    run(diag, bad, t + DT, t + 0.2)
    sub = diag.step(bad, t + 0.2)
    ratio = diag.map_estimate_kpa(2500.0, 8.0, 1.0)
    assert sub[lay.I_MAP_KPA] == pytest.approx(101.3 * ratio)
    assert diag.limp & LIMP_MAP_MODEL and not diag.is_active("P0101")
    assert bad[lay.I_MAP_KPA] == MAP_GND  # the caller's inputs stay as decoded


def test_maf_fault_gives_speed_density_fuelling(diag: Diagnosis, cal: EcuCalibration) -> None:
    good = plausible(diag, healthy())
    bad = good.copy()
    bad[lay.I_MAF_V], bad[lay.I_MAF_G_S] = 5.0, 250.0  # short to supply
    run(diag, bad, 0.0, 0.2)
    sub = diag.step(bad, 0.2)
    assert diag.limp & LIMP_SPEED_DENSITY
    assert sub[lay.I_MAF_G_S] == pytest.approx(good[lay.I_MAF_G_S])
    ecu = ReferenceEcu(cal)  # an ams ECU fuels the substituted (speed-density) air
    out = ecu.step_into(sub, 0.2)
    assert out[lay.O_AIR_G_S] == pytest.approx(good[lay.I_MAF_G_S])


def test_maf_plausibility_against_speed_density(diag: Diagnosis) -> None:
    good = plausible(diag, healthy())
    low = good.copy()
    low[lay.I_MAF_G_S] *= 0.4  # a gain fault: in range, but 40 % of the air the MAP implies
    t = run(diag, good, 0.0, 0.5)
    dt_set = set_time(diag, "P0101", low, t, 2.0)
    assert 1.0 <= dt_set <= 1.0 + DT + 1e-9
    assert diag.substituted[lay.I_MAF_G_S] == pytest.approx(good[lay.I_MAF_G_S])


def test_coolant_and_ego_substitutes(diag: Diagnosis, cal: EcuCalibration) -> None:
    bad = plausible(diag, healthy())
    bad[lay.I_COOLANT_TEMP_DEGC], bad[lay.I_EGO_V] = -40.0, 0.0
    run(diag, bad, 0.0, 0.2)
    sub = diag.step(bad, 0.2)
    assert sub[lay.I_COOLANT_TEMP_DEGC] == 90.0 and math.isnan(sub[lay.I_EGO_V])
    assert diag.limp & LIMP_COOLANT_DEFAULT and diag.limp & LIMP_EGO_OPEN_LOOP
    out = ReferenceEcu(cal).step_into(sub, 0.2)  # NaN: the controller opens the EGO loop
    assert int(out[lay.O_FAULTS]) & FAULT_EGO and out[lay.O_EGO_ACTIVE] == 0.0


def test_speed_lost_sets_p0335_not_p0336(diag: Diagnosis) -> None:
    good = plausible(diag, healthy())
    t = run(diag, good, 0.0, 0.5)
    bad = good.copy()
    bad[lay.I_SPEED_RPM] = 0.0
    run(diag, bad, t, t + 0.3)
    assert diag.is_active("P0335") and not diag.is_active("P0336")
    assert diag.limp & LIMP_NO_SPEED
    # engine stopped (no vacuum, no air): no speed is no fault
    stopped = bad.copy()
    stopped[lay.I_MAP_KPA], stopped[lay.I_MAF_G_S] = 101.3, 0.0
    d2 = Diagnosis(diag.cal, diag.ecu_cal)
    run(d2, stopped, 0.0, 1.0)
    assert d2.active_codes() == []


def test_erratic_speed_sets_p0336(diag: Diagnosis) -> None:
    good = plausible(diag, healthy())
    t = run(diag, good, 0.0, 0.5)
    rng = np.random.default_rng(1)
    for k in range(100):  # an erratic sensor: a jump of ~800 rpm in a third of the frames
        i = good.copy()
        if rng.random() < 0.33:
            i[lay.I_SPEED_RPM] += 800.0 * rng.choice([-1.0, 1.0])
        diag.step(i, t + k * DT)
    assert diag.is_active("P0336") and not diag.is_active("P0335")


def test_invalid_frames_set_u_codes(diag: Diagnosis) -> None:
    good = plausible(diag, healthy())
    assert set_time(diag, "U1400", good, 0.0, 0.5, INVALID_ENGINE1) == pytest.approx(0.1)
    assert not diag.is_active("U1401")


def test_no_u_code_before_the_first_frame(diag: Diagnosis) -> None:
    i = plausible(diag, healthy())
    i[lay.I_ENGINE1_AGE_S] = i[lay.I_ENGINE2_AGE_S] = math.inf
    run(diag, i, 0.0, 1.0)
    assert not diag.is_active("U1100") and not diag.is_active("U1101")


def test_fault_free_60_s_part_load_drive_sets_no_dtc(diag: Diagnosis) -> None:
    """The false-positive check: 60 s of part-load driving with sensor noise at ADC resolution,
    the EGO switching, the speed and throttle moving, frames arriving with jitter."""
    rng = np.random.default_rng(60)
    i = healthy()
    sd = None
    for k in range(round(60.0 / DT)):
        t = k * DT
        rpm = 2200.0 + 800.0 * math.sin(2 * math.pi * t / 20.0)
        tps = 10.0 + 6.0 * math.sin(2 * math.pi * t / 13.0)
        i[lay.I_SPEED_RPM] = rpm + rng.normal(0, 5.0)
        i[lay.I_THROTTLE_DEG] = tps + rng.normal(0, 0.11)
        i[lay.I_MAP_KPA] = diag.map_estimate_kpa(rpm, tps, 101.3) + rng.normal(0, 0.4)
        if sd is not None:
            i[lay.I_MAF_G_S] = sd * (1.0 + 0.08 * math.sin(2 * math.pi * t / 7.0))
            i[lay.I_MAF_V] = 1.0 + 4.0 * math.sqrt(i[lay.I_MAF_G_S] / 250.0)
        i[lay.I_EGO_V] = 0.1 + 0.8 * (math.sin(2 * math.pi * t) > 0) + rng.normal(0, 0.01)
        i[lay.I_ENGINE1_AGE_S] = rng.uniform(0.0, 0.015)
        i[lay.I_ENGINE2_AGE_S] = rng.uniform(0.0, 0.035)
        diag.step(i, t)
        sd = diag.sd_air_g_s
    assert diag.history() == []


def test_dtc_row_frame_and_encoding(diag: Diagnosis) -> None:
    assert dtc_number("P0107") == 0x0107 and dtc_number("U1100") == 0xD100
    assert dtc_number("C0035") == 0x4035 and dtc_number("B1234") == 0x9234
    assert dtc_code(0xD100) == "U1100" and dtc_code(0x0107) == "P0107"
    with pytest.raises(ValueError,
                       match=r"^DTC 'P4107': expected P/C/B/U, a digit 0-3 and three hex digits$"):
        dtc_number("P4107")
    assert DTC_COLUMNS[DTC_CODES.index("P0107")] == "dtc_P0107"
    bad = plausible(diag, healthy())
    bad[lay.I_MAP_KPA], bad[lay.I_COOLANT_TEMP_DEGC] = MAP_GND, 215.0
    run(diag, bad, 0.0, 0.3)
    row = np.zeros(len(DTC_COLUMNS))
    diag.dtc_row(row)
    assert {DTC_CODES[k] for k in np.flatnonzero(row)} == {"P0107", "P0117"}
    f = diag.frame()
    assert f.dtc_count == 2 and f.mil and set(f.dtcs) == {0x0107, 0x0117, 0}


def test_calibration_errors() -> None:
    c = DiagnosisCalibration.from_mapping({"debounce_s": 0.2, "map_kpa": [8, 106]})
    assert c.debounce_s == 0.2 and c.map_kpa == (8.0, 106.0)
    cases = {
        "ecu.diagnosis.debounce_s = -1: expected a number >= 0": {"debounce_s": -1},
        "ecu.diagnosis.map_kpa = [9, 5]: expected [low, high] with low < high": {"map_kpa": [9, 5]},
        "ecu.diagnosis.enabled = 'yes': expected true or false": {"enabled": "yes"},
        "ecu.diagnosis.map_model_speed_rpm = [0, 0]: expected at least 2 increasing numbers":
            {"map_model_speed_rpm": [0, 0]},
        "ecu.diagnosis.map_model_ratio: expected 6 rows of 7 values (map_model_speed_rpm x "
        "map_model_throttle_deg), got [2]": {"map_model_ratio": [[0.5, 0.5]]},
    }
    for message, mapping in cases.items():
        with pytest.raises(ConfigError) as e:
            DiagnosisCalibration.from_mapping(mapping)
        assert str(e.value) == message
    with pytest.raises(ConfigError,
                       match=r"^ecu\.diagnosis\.debounce: unknown key \(expected one of enabled, "):
        DiagnosisCalibration.from_mapping({"debounce": 1})


def test_substitute_applies_in_the_step_the_code_sets(diag: Diagnosis) -> None:
    bad = plausible(diag, healthy())
    bad[lay.I_MAP_KPA] = MAP_GND
    for k in range(40):
        sub = diag.step(bad, k * DT)
        if diag.is_active("P0107"):
            break
    assert diag.limp & LIMP_MAP_MODEL and sub[lay.I_MAP_KPA] > 20.0


def test_diagnosis_imports_no_engine_io_or_runner() -> None:
    """The ECU layer knows only its inputs: a fresh interpreter imports hil.ecu.diagnosis and
    none of hil.engine, hil.io, hil.runner comes with it."""
    import subprocess
    import sys

    code = ("import sys, hil.ecu.diagnosis; "
            "print(sorted(m for m in sys.modules if m.split('.')[:2] in "
            "(['hil', 'engine'], ['hil', 'io'], ['hil', 'runner'])))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_kernel_matches_the_python_reference(diag: Diagnosis) -> None:
    """30 s of inputs with faults coming and going on every input: the kernel's substituted
    inputs, codes and limp flags equal the pure-Python reference's at every step."""
    from test_diagnosis_reference import ReferenceDiagnosis

    ref = ReferenceDiagnosis(diag.cal, diag.ecu_cal)
    rng = np.random.default_rng(30)
    base = plausible(diag, healthy())
    faulted = {slot: value for _, slot, value in CASES}
    slots = list(faulted)
    active: dict[int, float] = {}
    for k in range(round(30.0 / DT)):
        t = k * DT
        if k % 40 == 0:  # every 0.2 s: a fault starts or ends
            slot = slots[rng.integers(len(slots))]
            if slot in active:
                del active[slot]
            else:
                active[slot] = faulted[slot]
        i = base.copy()
        i[lay.I_SPEED_RPM] += rng.normal(0.0, 5.0)
        if rng.random() < 0.02:
            i[lay.I_MAF_G_S] *= 0.3
        for slot, value in active.items():
            i[slot] = value
        invalid = int(rng.random() < 0.01)
        a = diag.step(i, t, invalid)
        b = ref.step(i, t, invalid)
        np.testing.assert_array_equal(a, b)
        assert diag.active_codes() == ref.active_codes() and diag.limp == ref.limp, t
    assert len(diag.history()) >= 10 and diag.history() == ref.history()
