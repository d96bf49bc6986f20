"""Sensor models: transfer functions and lags against analytic values, ADC bounds, seeds."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from io_cases import make_y

from hil.config import load_config
from hil.engine import layout as L
from hil.io import sensor_kernel as sk
from hil.io.sensors import SensorModel

Q5_8 = 5.0 / 255.0
Q5_10 = 5.0 / 1023.0


def quiet(overrides: tuple[str, ...] = ()) -> SensorModel:
    """A sensor model with the ADC noise off."""
    return SensorModel(load_config(overrides=("sensors.adc.noise=false", *overrides)).tree, 0)


def sample(model: SensorModel) -> np.ndarray:
    counts = np.zeros(sk.N_C, dtype=np.int64)
    model.sample(counts)
    return counts


@pytest.fixture(scope="module")
def model() -> SensorModel:
    return quiet()


@pytest.mark.parametrize(
    ("map_kpa", "code"),
    [
        (10.0, 13),  # 0.25 V / (5/255) = 12.75
        (25.0, 49),  # 0.9605 V -> 48.99
        (101.325, 233),  # 4.5759 V -> 233.37
        (105.0, 242),  # 4.75 V -> 242.25
        (150.0, 255),  # beyond the range: the ADC saturates
    ],
)
def test_map_transfer_and_adc(model: SensorModel, map_kpa: float, code: int) -> None:
    model.reset(make_y(map_kpa=map_kpa))
    v = 0.25 + 4.5 * (map_kpa - 10.0) / 95.0
    assert model.state[sk.S_MAP_V] == pytest.approx(v, abs=1e-12)
    assert sample(model)[sk.C_MAP] == code
    decoded = model.values()["ManifoldPressure"]
    assert decoded == pytest.approx(10.0 + (code * Q5_8 - 0.25) * 95.0 / 4.5, abs=1e-9)


@pytest.mark.parametrize("dt_s", [5e-4, 1e-4])
def test_map_lag_is_the_analytic_step_response(model: SensorModel, dt_s: float) -> None:
    model.reset(make_y(map_kpa=30.0))
    y = make_y(map_kpa=80.0)
    for _ in range(round(2e-3 / dt_s)):  # one time constant
        model.step(y, dt_s)
    assert model.state[sk.S_MAP_KPA] == pytest.approx(80.0 - 50.0 * math.exp(-1.0), abs=1e-9)


def test_maf_transfer_lag_and_gain_error() -> None:
    m = quiet()
    m.reset(make_y(mdot_ai_kg_s=0.0152))
    v = 1.0 + 4.0 * math.sqrt(0.0152 / 0.25)
    assert m.state[sk.S_MAF_V] == pytest.approx(v, abs=1e-12)  # 1.986 V
    counts = sample(m)
    assert counts[sk.C_MAF_V] == round(v / Q5_8)  # 101
    # MassAirFlow carries the quantised voltage back through the transfer function, in 0.01 g/s
    flow_g_s = 250.0 * ((counts[sk.C_MAF_V] * Q5_8 - 1.0) / 4.0) ** 2
    assert counts[sk.C_MAF] == round(flow_g_s / 0.01)
    assert m.values()["MassAirFlow"] == pytest.approx(15.02, abs=1e-9)
    y = make_y(mdot_ai_kg_s=0.0662)
    for _ in range(10):  # 5 ms = AMStau
        m.step(y, 5e-4)
    assert m.state[sk.S_MAF_KG_S] == pytest.approx(
        0.0662 - (0.0662 - 0.0152) * math.exp(-1.0), abs=1e-12
    )
    biased = quiet(("disturbances.maf_gain_scale=1.1",))
    biased.reset(make_y(mdot_ai_kg_s=0.05))
    assert biased.state[sk.S_MAF_KG_S] == pytest.approx(0.055, abs=1e-15)


@pytest.mark.parametrize(("alpha_deg", "code"), [(0.0, 102), (5.0, 148), (20.0, 284), (90.0, 921)])
def test_tps_is_10_bit(model: SensorModel, alpha_deg: float, code: int) -> None:
    model.reset(make_y(throttle_deg=alpha_deg))
    v = 0.5 + 4.0 * alpha_deg / 90.0
    assert round(v / Q5_10) == code
    assert sample(model)[sk.C_TPS] == code
    # one 10-bit LSB is 0.11 deg
    assert model.values()["ThrottlePosition"] == pytest.approx(alpha_deg, abs=0.11 / 2 + 1e-9)


def test_temperatures_baro_and_speed(model: SensorModel) -> None:
    model.reset(make_y(tman_k=300.0, tamb_k=298.0, speed_rad_s=263.5))
    counts = sample(model)
    assert counts[sk.C_TMAN] == 67  # 26.85 degC + 40
    assert counts[sk.C_TCOOL] == 130  # engine.coolant_temperature_k 363.15 K = 90 degC
    assert counts[sk.C_TAMB] == 65
    assert counts[sk.C_SPEED] == 10065  # 2516.24 rpm / 0.25
    assert counts[sk.C_BARO] == 233
    values = model.values()
    assert values["CoolantTemp"] == 90.0
    assert values["EngineSpeed"] == 2516.25


def ego_static(lam: float) -> float:
    return 0.1 + 0.8 / (1.0 + math.exp(150.0 * (lam - 1.0)))


def test_ego_static_characteristic(model: SensorModel) -> None:
    for af, v in [(14.6, 0.5), (13.0, ego_static(13.0 / 14.6)), (16.0, ego_static(16.0 / 14.6))]:
        model.reset(make_y(af_exh=af))
        assert model.state[sk.S_EGO_V] == pytest.approx(v, abs=1e-12)
    assert ego_static(13.0 / 14.6) == pytest.approx(0.9, abs=1e-6)  # rich
    assert ego_static(16.0 / 14.6) == pytest.approx(0.1, abs=1e-5)  # lean


def test_ego_mixing_lag() -> None:
    m = quiet()
    m.reset(make_y(af_exh=14.6))
    y = make_y(af_exh=16.06)  # lambda 1.1
    for _ in range(100):  # 0.05 s
        m.step(y, 5e-4)
    assert m.state[sk.S_EGO_LAMBDA] == pytest.approx(1.0 + 0.1 * (1 - math.exp(-1.0)), abs=1e-12)


@pytest.mark.parametrize(
    ("af_from", "af_to", "tau_s"),
    [(16.0, 13.0, 0.05), (13.0, 16.0, 0.07)],  # lean -> rich, rich -> lean
)
def test_ego_switching_time_constants(af_from: float, af_to: float, tau_s: float) -> None:
    m = quiet(("sensors.ego.mix_tau_s=0.0",))  # isolate the cell's own response
    m.reset(make_y(af_exh=af_from))
    v0, v1 = ego_static(af_from / 14.6), ego_static(af_to / 14.6)
    y = make_y(af_exh=af_to)
    for _ in range(round(tau_s / 5e-4)):
        m.step(y, 5e-4)
    assert m.state[sk.S_EGO_V] == pytest.approx(v1 - (v1 - v0) * math.exp(-1.0), abs=1e-9)


def test_speed_firing_average() -> None:
    m = quiet(("sensors.speed.mode=firing_average",))
    m.reset(make_y(speed_rad_s=200.0))
    y = make_y(speed_rad_s=200.0)
    for _ in range(40):
        m.step(y, 5e-4)
    assert m.state[sk.S_SPEED_RPM] == pytest.approx(200.0 * 30 / math.pi, rel=1e-9)
    # a step to 300 rad/s: held until the next firing event, exact after two events (120 deg at
    # 300 rad/s = 6.98 ms)
    y = make_y(speed_rad_s=300.0)
    m.step(y, 5e-4)
    assert m.state[sk.S_SPEED_RPM] < 200.0 * 30 / math.pi + 1e-9
    for _ in range(40):  # 20 ms
        m.step(y, 5e-4)
    assert m.state[sk.S_SPEED_RPM] == pytest.approx(300.0 * 30 / math.pi, rel=1e-9)


def test_speed_firing_average_reads_a_stall_towards_zero() -> None:
    m = quiet(("sensors.speed.mode=firing_average",))
    m.reset(make_y(speed_rad_s=100.0))
    y = make_y(speed_rad_s=0.0)
    for _ in range(2000):  # 1 s without a firing event
        m.step(y, 5e-4)
    assert 0.0 < m.state[sk.S_SPEED_RPM] <= 120.0 / 6.0 / 1.0 + 1e-9  # 20 rpm: 120 deg in >= 1 s


def test_adc_error_bounded_by_half_lsb_plus_noise(tree: dict[str, Any]) -> None:
    noisy, clean = SensorModel(tree, 7), quiet()
    lsb_kpa = Q5_8 * 95.0 / 4.5
    rng = np.random.default_rng(3)
    err_noisy, err_clean = [], []
    for p in rng.uniform(12.0, 104.0, 500):
        for m, errs in ((noisy, err_noisy), (clean, err_clean)):
            m.reset(make_y(map_kpa=p))
            sample(m)
            errs.append(m.values()["ManifoldPressure"] - p)
    assert max(map(abs, err_clean)) <= lsb_kpa / 2 + 1e-9
    assert max(map(abs, err_noisy)) <= lsb_kpa / 2 + lsb_kpa / 2 + 1e-9
    # the dither really acts: errors beyond 1/2 LSB occur, and the mean error stays near zero
    assert max(map(abs, err_noisy)) > lsb_kpa / 2
    assert abs(float(np.mean(err_noisy))) < 0.1 * lsb_kpa


def test_same_seed_same_counts(tree: dict[str, Any]) -> None:
    def run(seed: int) -> np.ndarray:
        m = SensorModel(tree, seed)
        m.reset(make_y())
        out = np.zeros((200, sk.N_C), dtype=np.int64)
        for k in range(200):
            m.step(make_y(map_kpa=25.0 + 0.01 * k, af_exh=14.0 + 0.01 * k), 5e-4)
            m.sample(out[k])
        return out

    a, b, c = run(42), run(42), run(43)
    np.testing.assert_array_equal(a, b)
    assert (a != c).any()


def test_kernel_runs_without_y_time_or_crank() -> None:
    # the sensors keep their own clock: only the Y_* inputs they read matter
    m = quiet(("sensors.speed.mode=firing_average",))
    y = make_y()
    y[L.Y_TIME_S] = 123.0
    y[L.Y_CRANK_DEG] = -5.0
    m.reset(y)
    for _ in range(100):
        m.step(y, 5e-4)
    assert m.state[sk.S_TIME_S] == pytest.approx(0.05, abs=1e-12)
    assert m.state[sk.S_SPEED_RPM] == pytest.approx(263.5 * 30 / math.pi, rel=1e-9)


def test_packed_parameters_and_a_fused_njit_loop_agree(tree: dict[str, Any]) -> None:
    from numba import njit

    @njit
    def fused(ss: np.ndarray, sp: sk.SensorParams, ys: np.ndarray, dt_s: float) -> None:
        # what a runner does: the sensor kernel called from its own njit loop
        for k in range(ys.shape[0]):
            sk.sensor_step(ss, sp, ys[k], dt_s)

    a, b = SensorModel(tree, 5), SensorModel(tree, 5)
    assert sk.params_from_array(a.params_array) == a.params
    ys = np.array([make_y(map_kpa=25.0 + 0.1 * k, af_exh=13.0 + 0.02 * k,
                          speed_rad_s=260.0 + k) for k in range(300)])
    a.reset(ys[0])
    b.reset(ys[0])
    fused(a.state, a.params, ys, 5e-4)
    for yk in ys:
        b.step(yk, 5e-4)
    np.testing.assert_array_equal(a.state, b.state)
    # a ramp of 0.1 kPa per step through the 2 ms lag: the discrete steady lag behind the last
    # input is 0.1 e^-a / (1 - e^-a), a = dt/tau = 0.25 (0.35 kPa; 0.4 kPa in continuous time)
    g = math.exp(-0.25)
    assert a.state[sk.S_MAP_KPA] == pytest.approx(54.9 - 0.1 * g / (1 - g), abs=1e-9)


def test_measured_into_equals_values() -> None:
    """The dict-free per-tick path gives the same numbers as :meth:`SensorModel.values`."""
    model = SensorModel(load_config().tree, seed=5)
    y = np.zeros(L.N_Y)
    y[L.Y_MAP_KPA], y[L.Y_MDOT_AI_KG_S], y[L.Y_SPEED_RAD_S], y[L.Y_AF_EXH] = 43.0, 0.031, 420.0, 14.2
    model.reset(y)
    counts = np.zeros(sk.N_C, dtype=np.int64)
    model.sample(counts)
    out = np.zeros(5)
    model.measured_into(out, (0, 1, 2, 3, 4))
    v = model.values()
    names = ("ManifoldPressure", "MassAirFlow", "EngineSpeed", "ThrottlePosition", "EgoVoltage")
    assert out.tolist() == pytest.approx([v[n] for n in names], rel=1e-12, abs=1e-12)
