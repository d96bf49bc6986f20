"""What SocketCAN does to the target's bus, and the target's accounting of it: one run, three acts.

One ``hil run --fd`` (closed loop, no ECU: the target reads the bus, and holds its fail-safe
outputs) on a CAN FD vcan of the test's own (mtu 72), with ``candump -D`` recording it. While it
runs, the test, in this order:

1. **CAN FD.** It sends one FD frame with the command's id but 64 bytes. The target opened with
   ``--fd`` must take it for what it is, a frame of the wrong length (``bad_length``), and keep
   sending its classic frames (the DBC's are 8 bytes), each seen by ``candump``.
2. **A full transmit queue.** ``ip link set DEV txqueuelen 4`` alone never fills on a vcan: it has
   no queueing discipline (``noqueue``) and loops every frame back at once. A ``netem`` discipline
   that holds frames for 200 ms with a limit of 4 makes the kernel's queue full, as a real
   controller's is when the bus is saturated or the cable is off: ``send`` then fails with ENOBUFS.
   The target must count that per frame (``buffer_full``), never raise, and go on sending once
   the discipline is gone.
3. **The interface going down** (``ip link set DEV down``, then ``up``): sends fail with ENETDOWN
   (and the socket's pending ENETDOWN event goes to its next call, for the target a send: a
   socket that only reads, as candump's, gets it on receive); the target counts each failed
   send, never stops, and its frames come back on the bus when the link is up again.

Then the test stops the target (SIGTERM: it ends the run cleanly and writes its report). One
process for the three acts, because a target's start and end cost about a minute each on the
VM's emulated CPU. The acts stay apart in the report: each fills counters of its own kind
(``bad_length``; ``buffer_full``, which only ENOBUFS gives; ``can_error``/``os_error``, which
only the downed link gives), so a misclassified error shows as a zero.
The kernel loops a frame back to the other sockets (candump) when the queue takes it, not when
netem releases it, and a frame refused (ENOBUFS, ENETDOWN) reaches nobody: so candump holds
exactly the frames the target counted as sent, but for one the kernel took as the link went down
and dropped on its way to the other sockets (seen once in two VM runs), which the kernel counts
(``/proc/net/softnet_stat``). Counts only: no period or rate is asserted.
"""

from __future__ import annotations

import json
import re
import signal
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest

from .conftest import (
    FRAME_ID,
    START_TIMEOUT_S,
    Proc,
    Timeline,
    candump,
    candump_counts,
    hil,
    ip,
    own_vcan,
    softnet_dropped,
    target_settings,
    tc,
    tx_sent,
    wait_for_frame,
)

pytestmark = [pytest.mark.vcan, pytest.mark.timeout(1200)]

#: how long the full queue is held (wall time; the emulated target still sends hundreds of frames)
QUEUE_FULL_S = 2.0
LINK_DOWN_S = 2.0
#: the run ends by the test's signal, long before this (it bounds the run if the test dies)
RUN_LIMIT_S = 900
_FD_LINE = re.compile(r"^\(\d+\.\d+\)\s+\S+\s+([0-9A-Fa-f]+)##[0-9A-Fa-f]([0-9A-Fa-f]*)\s*$")


def _acts(channel: str, timeline: Timeline) -> list[str]:
    """The three acts on ``channel`` while the target runs; what was done, in order."""
    engine1 = FRAME_ID["HIL_Engine1"]
    done = []
    wait_for_frame(channel, engine1)  # the loop is running (and reading the bus)
    timeline.mark("first frame")
    with can.Bus(interface="socketcan", channel=channel, fd=True) as bus:
        bus.send(can.Message(arbitration_id=FRAME_ID["ECU_Command"], is_extended_id=False,
                             is_fd=True, bitrate_switch=True, data=bytes(64)))
    done.append("fd frame")
    ip("link", "set", channel, "txqueuelen", "4")
    tc("qdisc", "add", "dev", channel, "root", "netem", "delay", "200ms", "limit", "4")
    time.sleep(QUEUE_FULL_S)
    tc("qdisc", "del", "dev", channel, "root")
    wait_for_frame(channel, engine1, timeout_s=60)  # sending again
    done.append("queue full")
    ip("link", "set", channel, "down")
    time.sleep(LINK_DOWN_S)
    ip("link", "set", channel, "up")
    wait_for_frame(channel, engine1, timeout_s=60)  # back on the bus, on a fresh socket
    done.append("link down")
    timeline.mark("acts done")
    return done


@pytest.fixture(scope="module")
def link_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """The target on an FD vcan of its own through the three acts; its report and candump's."""
    tmp = tmp_path_factory.mktemp("link")
    timeline = Timeline("link fixture")
    with own_vcan(mtu=72) as channel:
        dropped_before = softnet_dropped()
        dump = candump(channel, tmp / "candump.log", tmp)
        # no signal log, a coarse record: the run's length is the test's, not --duration's
        proc = Proc(hil("run", "-i", "socketcan", "-c", channel, "--fd", "--duration",
                        str(RUN_LIMIT_S), "--record-period", "0.1", "--report", "report.json",
                        *target_settings()), tmp / "run.out", tmp)
        try:
            done = _acts(channel, timeline)
        finally:
            code = proc.stop(signal.SIGTERM, timeout_s=START_TIMEOUT_S)
            timeline.mark("target ended")
            time.sleep(0.5)  # the last frames reach candump
            dump.stop(signal.SIGINT)
            dropped = softnet_dropped() - dropped_before
    assert code == 0, proc.text()
    report = json.loads((tmp / "report.json").read_text())
    timeline.loop(report)
    print(f"\n{timeline}")
    yield {"report": report, "done": done, "out": proc.text(), "candump": dump.text(),
           "dropped": dropped}


def _tx_identity(tx: dict[str, dict[str, int]]) -> None:
    """Every due frame was sent once or failed once, and each failure was counted."""
    for name, c in tx.items():
        assert c["due"] == c["sent"] + c["buffer_full"] + c["can_error"] + c["os_error"], (name, c)


def test_the_run_went_through_every_act_and_ended_cleanly(link_run: dict[str, Any]) -> None:
    assert link_run["done"] == ["fd frame", "queue full", "link down"]
    run = link_run["report"]["run"]
    assert run["stop_reason"] == "signal SIGTERM", run["stop_reason"]
    assert run["ticks_executed"] > 0 and not run["aborted"]
    _tx_identity(link_run["report"]["can"]["tx"])


def test_target_on_an_fd_bus(link_run: dict[str, Any]) -> None:
    report, text = link_run["report"], link_run["candump"]
    sent = tx_sent(report)
    dumped = candump_counts(text)
    assert sent[FRAME_ID["HIL_Engine1"]] > 0
    # the classic frames, on the FD bus, each seen; except those the kernel dropped on their
    # way to the other sockets, which a frame sent as the link goes down is (counted by it)
    missing = {hex(i): n - dumped[i] for i, n in sent.items() if dumped[i] != n}
    assert all(n > 0 for n in missing.values()), (missing, dumped, sent)  # none seen twice
    assert sum(missing.values()) == link_run["dropped"], (missing, link_run["dropped"])
    fd = [m.groups() for line in text.splitlines() if (m := _FD_LINE.match(line))]
    assert fd == [(f"{FRAME_ID['ECU_Command']:03X}", "00" * 64)], fd  # ours, 64 bytes, once
    assert "DROPCOUNT" not in text
    rx = report["can"]["rx"]["ECU_Command"]
    assert rx["received"] == rx["bad_length"] == 1 and rx["accepted"] == 0, rx


def test_full_transmit_queue_is_counted_per_frame_and_the_loop_goes_on(
        link_run: dict[str, Any]) -> None:
    tx = link_run["report"]["can"]["tx"]
    full = sum(c["buffer_full"] for c in tx.values())
    assert full > 0, tx  # ENOBUFS, counted per frame, not raised
    # the loop went on: frames after the queue drained were on the bus (the acts waited for them)
    print(f"\nfull queue: {full} ENOBUFS of {sum(c['due'] for c in tx.values())} due")


def test_interface_down_mid_run_is_counted_and_recovered(link_run: dict[str, Any]) -> None:
    report = link_run["report"]
    tx = report["can"]["tx"]
    down_errors = sum(c["can_error"] + c["os_error"] for c in tx.values())
    assert down_errors > 0, tx  # ENETDOWN on send while the link was down
    print(f"\nlink down: {down_errors} send errors, {report['can']['rx_bus_errors']} receive "
          f"errors, {sum(c['sent'] for c in tx.values())} sent")
