"""``hil demo`` on SocketCAN vcan0: target and reference ECU as two processes, seen by third parties.

One demo run (no bus options: the demo must choose vcan0 itself and start ``hil ecu`` as its own
process) with ``candump`` and ``python -m can.logger`` recording the bus beside it. While it
runs, the test injects CAN error frames and frames of an id nobody uses. Then:

- the two processes exchanged commands through the kernel (the ECU's sent against the target's
  received and accepted);
- the readers saw every frame the target says it sent (its own ``sent`` counter), and every
  command the ECU says it sent: the kernel delivered each frame to each socket;
- cantools decodes the logger's recording of ``HIL_Engine1`` into exactly the values the target
  encoded: its signal log's ``meas_*`` columns (logged at every model step) hold each one, and
  the first, sent from the scenario's trimmed start, is a plausible running engine;
- the target counted the injected error frames (``error_frames`` of the socket, as python-can
  enables them) and the foreign frames as unknown ids;
- the report explains itself: ``valid`` with its reasons, every figure a number or absent with
  a reason (no null).

No rate or period is asserted: under the VM's emulated CPU the target executes only part of its
releases and the engine may well stall in fail-safe (the ECU's commands arrive late), so counts
are compared with the target's own counters and values with its own log, not with the physics.
"""

from __future__ import annotations

import json
import re
import signal
import threading
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from .conftest import (
    DB,
    FRAME_ID,
    START_TIMEOUT_S,
    Proc,
    Timeline,
    candump,
    candump_counts,
    frame_counts,
    hil,
    logged_frames,
    need,
    target_settings,
    tx_sent,
    wait_for_frame,
)

pytestmark = [pytest.mark.vcan, pytest.mark.timeout(1800)]

#: the demo starts its loop once the ECU process sends (however long that takes when emulated);
#: a few seconds give thousands of frames, and every second more costs the emulated readers,
#: the report and the log another ten
DURATION_S = 8.0
#: the signal log at every model step (0.5 ms), so each value the target encoded is in it
RECORD_PERIOD_S = 0.0005
#: HIL_Engine1's signals and the signal-log columns of what the target encoded into them
ENGINE1_MEAS = {"EngineSpeed": "meas_speed_rpm", "ManifoldPressure": "meas_map_kpa",
                "MassAirFlow": "meas_maf_g_s", "ThrottlePosition": "meas_tps_deg"}
N_ERROR_FRAMES = 7
N_FOREIGN = 5
FOREIGN_ID = 0x7A5  # in no frame of the DBC


def _inject(stop: threading.Event, done: list[str]) -> None:
    """Once the target sends, put error frames and foreign frames on vcan0."""
    try:
        wait_for_frame("vcan0", FRAME_ID["HIL_Engine1"])
        with can.Bus(interface="socketcan", channel="vcan0") as bus:
            for i in range(N_ERROR_FRAMES):
                # CAN_ERR_CRTL | CAN_ERR_PROT: what a controller reports for a bit error
                bus.send(can.Message(arbitration_id=0x004 | 0x008, is_error_frame=True,
                                     is_extended_id=False, data=bytes([0, 0x04, 0x01, 0, 0, 0, 0,
                                                                      i])))
                stop.wait(0.05)
            for i in range(N_FOREIGN):
                bus.send(can.Message(arbitration_id=FOREIGN_ID, is_extended_id=False,
                                     data=bytes([i] * 8)))
                stop.wait(0.05)
        done.append("injected")
    except BaseException as err:  # reported by the test
        done.append(f"injection failed: {err!r}")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Run ``hil demo`` once with the readers and the injector; hand over what they produced."""
    from hil.can.bus import vcan_available

    need(vcan_available("vcan0"), "no SocketCAN vcan0 here (sudo scripts/setup_vcan.sh, or "
         "scripts/test-vcan for a VM)")
    tmp = tmp_path_factory.mktemp("demo")
    timeline = Timeline("demo fixture")
    dump = candump("vcan0", tmp / "candump.log", tmp)
    logger = Proc([*hil()[:2], "can.logger", "-i", "socketcan", "-c", "vcan0", "-f", "bus.asc"],
                  tmp / "logger.out", tmp)
    stop = threading.Event()
    done: list[str] = []
    injector = threading.Thread(target=_inject, args=(stop, done), daemon=True)
    try:
        injector.start()
        # the demo starts beside the logger: its first frame (the ECU's) comes a minute later
        # when emulated, seconds later natively; the fixture checks the logger was first
        demo = Proc(hil("demo", "--duration", str(DURATION_S), "--report", "report.json",
                        "--log", "log.csv", "--record-period", str(RECORD_PERIOD_S),
                        *target_settings()),
                    tmp / "demo.out", tmp)
        started = logger.wait_for(r"Can Logger \(Started on ([^)]+)\)")
        logger_started_s = datetime.fromisoformat(started.group(1)).timestamp()  # local time
        timeline.mark("logger connected")
        code = demo.wait(START_TIMEOUT_S * 2 + DURATION_S)
        timeline.mark("demo ended")
        injector.join(timeout=30)
    finally:
        stop.set()
        dump.stop(signal.SIGINT)
        logger.stop(signal.SIGINT)  # can.logger closes its file on KeyboardInterrupt
    out = demo.text()
    assert code == 0, out
    report = json.loads((tmp / "report.json").read_text())
    timeline.mark("readers stopped")
    logged = logged_frames(tmp / "bus.asc")
    counts = candump_counts(dump.text())
    first = re.search(r"^\((\d+\.\d+)\)", dump.text(), re.MULTILINE)
    assert first and logger_started_s < float(first.group(1)), (
        f"can.logger started recording at {logger_started_s}, after the first frame on vcan0 "
        f"({first and first.group(1)}): its record cannot hold every frame")
    timeline.mark("recordings read")
    timeline.loop(report)
    print(f"\n{timeline}")
    yield {"out": out, "report": report, "candump": counts,
           "logger": frame_counts(logged), "logged": logged, "injected": list(done), "dir": tmp}


def _ecu_sent(out: str) -> int:
    match = re.search(r"hil ecu: stopped: .*?sent (\d+)", out)
    assert match, f"the ECU's closing line is missing:\n{out}"
    return int(match.group(1))


def test_demo_chooses_vcan0_and_runs_the_ecu_as_its_own_process(demo_run: dict[str, Any]) -> None:
    out = demo_run["out"]
    assert "hil demo: target and ECU (its own process) on socketcan:vcan0" in out
    assert re.search(r"hil ecu: \S+ fuelling .* on socketcan:vcan0", out), out
    rx = demo_run["report"]["can"]["rx"]["ECU_Command"]
    # the two processes exchanged commands through the kernel
    assert 0 < rx["accepted"] <= rx["received"], rx
    assert _ecu_sent(out) >= rx["received"] > 0


def test_third_party_readers_see_every_frame(demo_run: dict[str, Any]) -> None:
    sent = tx_sent(demo_run["report"])
    dumped, logged = demo_run["candump"], demo_run["logger"]
    assert sent[FRAME_ID["HIL_Engine1"]] > 0
    for frame_id, n in sent.items():
        # readers ran before and after the demo: each frame sent is in each reader's record
        assert dumped[frame_id] == n, (hex(frame_id), dumped, sent)
        assert logged[frame_id] == n, (hex(frame_id), logged, sent)
    ecu_id = FRAME_ID["ECU_Command"]
    assert dumped[ecu_id] == logged[ecu_id] == _ecu_sent(demo_run["out"])
    assert dumped[FOREIGN_ID] == logged[FOREIGN_ID] == N_FOREIGN


def _raw(signal_name: str, values: np.ndarray) -> np.ndarray:
    """Physical values of a HIL_Engine1 signal as the integers on the wire (exact comparison)."""
    sig = DB.get_message_by_name("HIL_Engine1").get_signal_by_name(signal_name)
    return np.rint((values - sig.offset) / sig.scale).astype(np.int64)


def _encoded_values(log_csv: Path) -> set[tuple[int, ...]]:
    """The HIL_Engine1 values the target encoded, as raw integers, from its signal log."""
    names = open(log_csv).readline().strip().split(",")
    cols = [names.index(c) for c in ENGINE1_MEAS.values()]
    table = np.loadtxt(log_csv, delimiter=",", skiprows=1, usecols=cols, ndmin=2)
    table = table[~np.isnan(table).any(axis=1)]  # before the first frame: nothing encoded yet
    raw = np.column_stack([_raw(sig, table[:, i]) for i, sig in enumerate(ENGINE1_MEAS)])
    return {tuple(int(v) for v in row) for row in raw}


def test_reader_recording_decodes_to_what_the_target_encoded(demo_run: dict[str, Any]) -> None:
    engine1 = FRAME_ID["HIL_Engine1"]
    frames = [m for m in demo_run["logged"] if m.arbitration_id == engine1]
    assert len(frames) == tx_sent(demo_run["report"])[engine1] > 1
    decoded = [DB.decode_message(engine1, bytes(m.data)) for m in frames]
    first = decoded[0]  # sent at the scenario's trimmed start, before any command took effect
    assert 500.0 < first["EngineSpeed"] < 7000.0, first
    assert 10.0 < first["ManifoldPressure"] < 105.0, first
    on_bus = np.column_stack([_raw(sig, np.array([float(d[sig]) for d in decoded]))
                              for sig in ENGINE1_MEAS])
    encoded = _encoded_values(demo_run["dir"] / "log.csv")
    # the last frame's values may miss the log: no model step is recorded after the last encode
    missing = [(i, tuple(row)) for i, row in enumerate(on_bus[:-1].tolist())
               if tuple(row) not in encoded]
    assert not missing, (f"{len(missing)} of {len(frames)} HIL_Engine1 frames decode to values "
                         f"the target never encoded (frame index, raw values): {missing[:5]}")


def test_error_frames_and_foreign_frames_are_counted(demo_run: dict[str, Any]) -> None:
    assert demo_run["injected"] == ["injected"]
    can_section = demo_run["report"]["can"]
    assert can_section["rx_error_frames"] == N_ERROR_FRAMES
    unknown = can_section["rx"]["unknown"]
    assert unknown["unknown_id"] == N_FOREIGN
    assert can_section["rx_bus_errors"] == 0


def test_report_explains_itself(demo_run: dict[str, Any]) -> None:
    run = demo_run["report"]["run"]
    # on the emulated CPU the run may well be invalid; it must then say why
    assert isinstance(run["valid"], bool)
    assert bool(run["invalid_reasons"]) is (not run["valid"])
    assert "null" not in json.dumps(demo_run["report"])
    summary = demo_run["out"]
    assert re.search(r"^T:0 P:\d+ I:500 C:\d+ ", summary, re.MULTILINE), summary
    for reason in run["invalid_reasons"]:
        assert f"not valid: {reason}" in summary
    print(f"\ndemo on vcan0: released {run['ticks_released']}, executed {run['ticks_executed']}, "
          f"valid {run['valid']} {run['invalid_reasons']}")
