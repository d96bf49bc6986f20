"""The E2E link from the signal map: DBC facts filled in, the counter-only fallback stated, and
the receiver mode the runs use (a frame that fails its CRC is counted, never applied, never moves
the counter reference and cannot push a good stream out of VALID)."""

from __future__ import annotations

import copy

import pytest

from hil.can.dbc import load_dbc
from hil.can.e2e import E2eProtector, E2eReceiver
from hil.can.e2e_link import E2eLink, frame_config
from hil.can.e2e_sm import SmState
from hil.can.e2e_status import E2eStatus
from hil.can.signal_map import DEFAULT_MAP, resolve
from hil.errors import ConfigError
from hil.resources import resource_path


def _e2e_map() -> tuple[object, dict]:
    smap = copy.deepcopy(DEFAULT_MAP)
    frames = smap["frames"]
    frames["HIL_Engine1"]["e2e"] = {"profile": "P11", "data_id": 0x100}
    frames["HIL_Engine2"]["e2e"] = {"profile": "P11", "data_id": 0x101, "data_id_mode": "nibble"}
    frames["HIL_Status"]["e2e"] = {"profile": "P11", "data_id": 0x110}
    frames["ECU_Command"]["e2e"] = {"profile": "P11", "data_id": 0x200, "data_id_mode": "nibble"}
    return load_dbc(resource_path("dbc/hil_engine_e2e.dbc")), smap


def test_positions_from_the_dbc_and_counter_only_stated() -> None:
    dbc, smap = _e2e_map()
    cmap = resolve(dbc, smap)
    hil, ecu = E2eLink(cmap, "hil"), E2eLink(cmap, "ecu")
    cmd = hil.configs["ECU_Command"]
    assert (cmd.crc_signal, cmd.counter_signal) == ("CommandCRC", "AliveCounter")
    assert (cmd.crc.start_bit, cmd.counter.start_bit, cmd.length_bytes) == (0, 8, 8)
    assert cmd.timeout_s == pytest.approx(0.010)  # two 5 ms periods
    assert set(hil.receivers) == {(0x200, False)} and len(hil.protectors) == 3
    assert len(ecu.receivers) == 3 and set(ecu.protectors) == {(0x200, False)}
    status = hil.summary()["HIL_Status"]
    assert status["protection"] == "counter only"
    assert status["note"] == ("counter only: the DBC gives HIL_Status no CRC signal, so its P11 "
                              "protection falls back to the alive counter")
    assert hil.summary()["HIL_Engine1"]["protection"] == "P11 (CRC + counter)"


def test_shipped_dbc_is_counter_only() -> None:
    smap = copy.deepcopy(DEFAULT_MAP)
    smap["frames"]["ECU_Command"]["e2e"] = {"profile": "P11", "data_id": 0x200}
    link = E2eLink(resolve(load_dbc(), smap), "hil")
    s = link.summary()["ECU_Command"]
    assert s["protection"] == "counter only" and "no CRC signal" in s["note"]
    assert link.configs["ECU_Command"].counter.start_bit == 48  # the alive counter of the DBC


def test_bad_mapping_named() -> None:
    dbc, smap = _e2e_map()
    smap["frames"]["ECU_Command"]["e2e"] = {"profile": "P11", "data_id": 0x200,
                                            "crc_signal": "Nope"}
    with pytest.raises(ConfigError, match=r"^e2e frame 'ECU_Command': no signal 'Nope' in the DBC"):
        E2eLink(resolve(dbc, smap), "hil")
    cf = resolve(dbc, _e2e_map()[1]).command_frame
    assert cf is not None and frame_config(cf)[1] is None


def _pair() -> tuple[E2eProtector, E2eReceiver]:
    dbc, smap = _e2e_map()
    cf = resolve(dbc, smap).command_frame
    assert cf is not None
    config, _ = frame_config(cf)
    return E2eProtector(config), E2eReceiver(config, errors_to_sm=False)


def _good(p: E2eProtector) -> bytearray:
    data = bytearray(8)
    p.protect(data)
    return data


def test_crc_failed_frames_never_touch_the_reference_nor_the_window() -> None:
    p, r = _pair()
    t = 0
    for _ in range(5):
        assert r.receive(_good(p), t) or r.sm.state is not SmState.VALID
        t += 5_000_000
    assert r.valid
    ref = r.checker.last_counter
    for junk in (bytes(8), b"\xff" * 8, b"\x01\x02", bytes(range(8))):  # CRC or length wrong
        assert not r.receive(junk, t)
        assert r.checker.last_counter == ref and r.valid
    # a flood of them between good frames: every good frame still applied, VALID throughout
    for _ in range(20):
        for _ in range(10):
            r.receive(bytes(8), t)
        assert r.receive(_good(p), t)
        r.poll(t)
        t += 5_000_000
    assert r.valid and r.checker.status_counts[E2eStatus.ERROR] == 4 + 200


def test_a_wholly_corrupt_stream_goes_invalid_through_error_checks() -> None:
    p, r = _pair()
    t = 0
    for _ in range(5):
        r.receive(_good(p), t)
        t += 5_000_000
    assert r.valid
    for _ in range(8):  # 40 ms of frames whose CRC is wrong: one ERROR per 10 ms timeout
        bad = _good(p)
        bad[0] ^= 0xFF
        r.receive(bad, t)
        r.poll(t)
        t += 5_000_000
    assert r.sm.state is SmState.INVALID
    assert r.summary()["transitions"]["VALID->INVALID"] == 1
