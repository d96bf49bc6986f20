"""The EGO as the map says (narrowband volts, wideband lambda or AFR) and multiplexed sensor frames,
on the generic EMS example: golden bytes against cantools, pages round-robin on the HIL side, the
reference ECU decoding by selector, and the errors."""

from __future__ import annotations

import copy
from typing import Any

import can
import numpy as np
import pytest

from hil.can.settings import load_can
from hil.config import load_config
from hil.ecu.calibration import calibration_from_config
from hil.ecu.node import EcuNode
from hil.errors import DbcError
from hil.io import sensor_kernel as sk
from hil.io.codec import Codec
from hil.resources import resource_path

WIDEBAND = resource_path("configs/examples/generic_ems_wideband.yaml")


@pytest.fixture(scope="module")
def wb_tree() -> dict[str, Any]:
    return load_config([WIDEBAND]).tree


def with_ego(tree: dict[str, Any], ego: dict[str, Any]) -> dict[str, Any]:
    """``tree`` with the map's EGO replaced by ``ego`` (quantity -> target)."""
    t = copy.deepcopy(tree)
    sensors = t["can"]["signal_map"]["sensors"]
    for q in ("ego_v", "ego_lambda", "ego_afr"):
        sensors.pop(q, None)
    sensors.update(ego)
    return t


def counts_of(**values: int) -> np.ndarray:
    counts = np.zeros(sk.N_C, dtype=np.int64)
    for name, v in values.items():
        counts[getattr(sk, name)] = v
    return counts


def frame_index(codec: Codec, name: str) -> int:
    return next(i for i, f in enumerate(codec.sensor_frames) if f.name == name)


#: (map EGO, frame, raw values, pages sent in turn: payload hex) -- checked against cantools below
GOLDEN = {
    "ego_v": ({"ego_v": "EngSensors2.LambdaSensVolt"}, "EngSensors2", {"C_EGO": 77},
              ["4d000000003c0000"]),
    "ego_lambda": ({"ego_lambda": "EngSensors3.LambdaAct"}, "EngSensors3", {"C_EGO_WB": 1003},
                   ["1003eb0000000000", "1100000000000010", "1200000000000020",
                    "1003eb0000000030"]),
    "ego_afr": ({"ego_afr": "EngSensors3.AirFuelRatio"}, "EngSensors3", {"C_EGO_WB": 1464},
                ["1000000000000000", "1105b80000000010", "1200000000000020"]),
}


@pytest.mark.parametrize("quantity", list(GOLDEN))
def test_ego_golden_bytes(wb_tree: dict[str, Any], quantity: str) -> None:
    ego, frame, raws, payloads = GOLDEN[quantity]
    t = with_ego(wb_tree, ego)
    codec = Codec(load_can(t), t)
    assert codec.ego[0] == quantity
    i = frame_index(codec, frame)
    message = codec.db.db.get_message_by_name(frame)
    counts = counts_of(**raws)
    for k, want in enumerate(payloads):
        data = bytes(codec.encode_sensor_frame(i, counts).data)
        assert data.hex() == want, f"frame {k}"
        decoded = message.decode(data)
        if frame == "EngSensors3":
            assert decoded["EngSens3Page"] == k % 3 and decoded["EngSensors3Cnt"] == k
            assert decoded["LambdaHeaterOk"] == 1  # its start value, on every page
        want_values = {"ego_v": ("LambdaSensVolt", 77 * 5 / 255),
                       "ego_lambda": ("LambdaAct", 1.003),
                       "ego_afr": ("AirFuelRatio", 14.64)}[quantity]
        if want_values[0] in decoded:
            assert decoded[want_values[0]] == pytest.approx(want_values[1], rel=1e-12)


def test_wideband_saturates_at_the_signal_range(wb_tree: dict[str, Any]) -> None:
    codec = Codec(load_can(wb_tree), wb_tree)
    assert codec.ego == ("ego_lambda", pytest.approx(0.001), 0.0, (0, 16000))
    # the sensor model reads free air as the top of LambdaAct's DBC range [0|16]
    t = with_ego(wb_tree, {"ego_afr": "EngSensors3.AirFuelRatio"})
    assert Codec(load_can(t), t).ego == ("ego_afr", pytest.approx(0.01), 0.0, (0, 23360))


def test_multiplexed_frame_decoded_by_selector_on_the_ecu(wb_tree: dict[str, Any]) -> None:
    cmap = load_can(wb_tree)
    node = EcuNode(cmap, calibration_from_config(wb_tree))
    assert node.ego_quantity == "ego_lambda" and node.ecu.wideband_ego
    message = cmap.dbc.db.get_message_by_name("EngSensors3")
    fid = message.frame_id

    def send(values: dict[str, float], t_s: float) -> None:
        node.on_frame(can.Message(arbitration_id=fid, is_extended_id=False,
                                  data=message.encode(values)), t_s)

    base = {"LambdaHeaterOk": 1, "EngSensors3Cnt": 0}
    send({**base, "EngSens3Page": 0, "LambdaAct": 0.95}, 0.0)
    assert node.inputs(0.0).ego_lambda == pytest.approx(0.95, rel=1e-12)
    send({**base, "EngSens3Page": 1, "AirFuelRatio": 20.0}, 0.01)  # another page: not mapped
    send({**base, "EngSens3Page": 2, "ExhGasTemp": 700.0}, 0.02)
    slow = cmap.dbc.db.get_message_by_name("EngSensors2")
    node.on_frame(can.Message(arbitration_id=slow.frame_id, is_extended_id=False, data=slow.encode(
        {"LambdaSensVolt": 0.5, "IntakeAirTemp": 20, "CoolantTempK": 350, "AmbAirTemp": 20,
         "AmbPress": 1000, "OilPress": 3, "EngSensors2Cnt": 0})), 0.025)
    got = node.inputs(0.03)
    assert got.ego_lambda == pytest.approx(0.95, rel=1e-12)
    assert got.engine2_age_s == pytest.approx(0.03)  # the lambda's page is 30 ms old
    # a selector value the DBC defines no page for is rejected, nothing decoded
    before = dict(node.counts)
    data = bytearray(message.encode({**base, "EngSens3Page": 0, "LambdaAct": 1.2}))
    data[0] = (data[0] & 0xF0) | 5
    node.on_frame(can.Message(arbitration_id=fid, is_extended_id=False, data=data), 0.04)
    assert node.counts["rejected"] == before["rejected"] + 1
    assert node.inputs(0.04).ego_lambda == pytest.approx(0.95, rel=1e-12)


def test_hil_pages_decode_on_the_ecu(wb_tree: dict[str, Any]) -> None:
    """Both directions through our own packers: HIL pages in turn, the ECU decodes each."""
    for ego, lam in (({"ego_lambda": "EngSensors3.LambdaAct"}, 1.003),
                     ({"ego_afr": "EngSensors3.AirFuelRatio"}, 14.64 / 14.6)):
        t = with_ego(wb_tree, ego)
        cmap = load_can(t)
        codec, node = Codec(cmap, t), EcuNode(cmap, calibration_from_config(t))
        i = frame_index(codec, "EngSensors3")
        raw = 1003 if "ego_lambda" in ego else 1464
        for k in range(3):  # pages 0, 1, 2: one of them carries the EGO
            node.on_frame(codec.encode_sensor_frame(i, counts_of(C_EGO_WB=raw)), 0.01 * k)
        assert node.inputs(0.03).ego_lambda == pytest.approx(lam, rel=1e-12)
        assert node.counts["received"] == 3 and node.counts["rejected"] == 0


def test_a_float_wideband_signal_is_refused(wb_tree: dict[str, Any]) -> None:
    t = with_ego(wb_tree, {"ego_lambda": {"signal": "EngSensors3.LambdaAct", "page": 1}})
    with pytest.raises(DbcError) as err:
        load_can(t)
    assert str(err.value) == (
        f'{resource_path("dbc/examples/generic_ems.dbc")}: signal "LambdaAct" of message '
        '"EngSensors3" (0x3a1) is on page(s) 0 of selector "EngSens3Page": '
        "sensors.ego_lambda.page = 1 does not exist there")


def test_wideband_sensor_lags_and_quantises_at_the_signal(wb_tree: dict[str, Any]) -> None:
    """AFR = lambda * engine.af_stoich through the wideband lag, at the signal's 0.01 AFR."""
    import math

    from hil.engine import layout as elay
    from hil.io.sensors import SensorModel

    model = SensorModel(wb_tree, seed=0)
    model.configure_ego("ego_afr", 0.01, 0.0, (0, 23360))
    stoich = float(wb_tree["engine"]["af_stoich"])
    tau = float(wb_tree["sensors"]["ego"]["wideband_tau_s"])
    y = np.zeros(elay.N_Y)
    y[elay.Y_AF_EXH], y[elay.Y_MAP_KPA], y[elay.Y_PAMB_KPA] = 0.9 * stoich, 40.0, 101.3
    y[elay.Y_TMAN_K] = y[elay.Y_TAMB_K] = 298.0
    model.reset(y)
    counts = np.zeros(sk.N_C, dtype=np.int64)
    model.sample(counts)
    assert counts[sk.C_EGO_WB] == round(0.9 * stoich / 0.01)
    assert model.measured[sk.M_EGO] == pytest.approx(counts[sk.C_EGO_WB] * 0.01, rel=1e-12)
    y[elay.Y_AF_EXH] = 1.1 * stoich  # a lean step: mixing lag, then the sensor's own
    model.step(y, 1e-4)
    mixed = model.state[sk.S_EGO_LAMBDA]
    assert model.state[sk.S_EGO_WB_LAMBDA] == pytest.approx(
        0.9 + (mixed - 0.9) * (1.0 - math.exp(-1e-4 / tau)), rel=1e-9)
    for _ in range(200):  # 2 s: both lags settled (exact discretisation: any step works)
        model.step(y, 1e-2)
    model.sample(counts)
    assert counts[sk.C_EGO_WB] == round(1.1 * stoich / 0.01)
    y[elay.Y_AF_EXH] = math.inf  # fuel cut: free air reads as the top of the DBC range
    for _ in range(100):
        model.step(y, 1e-3)
    model.sample(counts)
    assert counts[sk.C_EGO_WB] == 23360


def test_a_multiplexed_rest_bus_frame_cycles_its_pages() -> None:
    tree = load_config([resource_path("configs/examples/generic_ems.yaml")],
                       overrides=["can.rest_bus=true"]).tree
    codec = Codec(load_can(tree), tree)
    i = frame_index(codec, "EngSensors3")
    message = codec.db.db.get_message_by_name("EngSensors3")
    pages = [message.decode(bytes(codec.encode_sensor_frame(i, counts_of()).data))
             for _ in range(4)]
    assert [p["EngSens3Page"] for p in pages] == [0, 1, 2, 0]
    assert pages[0] == {"EngSens3Page": 0, "LambdaHeaterOk": 1, "LambdaAct": 0.0,
                        "EngSensors3Cnt": 0}
