"""Bad and excessive command traffic: every rejection reason counted, a flood drained in bounds.

A scripted test node (no reference ECU) sends ECU_Command every 5 ms with a correct alive counter
and mixes in frames with a wrong length, a repeated (stale) counter, an unknown id and an
out-of-range IAC command; a second test floods the bus while the reference ECU runs.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import can
import numpy as np
import pytest

from hil.can.dbc import load_dbc
from hil.io.rx import CommandReceiver
from hil.rt.scheduler import StopFlag

from .conftest import (
    COMMAND_PERIOD_S,
    SWITCH_INTERVAL_S,
    EcuThread,
    event_wall_ns,
    events_of,
    fail_safe_episodes,
    fail_safe_problems,
    figures,
    new_channel,
    options,
    read_log,
    rt_config,
    run_target_in_thread_context,
    wait_for_frame,
)

N_VALID = 200  # 1 s of commands
EVERY = 20  # one of each bad kind per 20 valid frames
N_EACH = N_VALID // EVERY
#: a steady command of the reference ECU at 2500 rpm, 5 deg (from a closed-loop run)
GOOD = {"InjectorPulseWidth": 4.27, "SparkAdvance": 33.5, "SoiToIvc": 312.0, "EgrValveCmd": 0.0,
        "IacValveCmd": 32.5}
UNKNOWN_ID = 0x201


@pytest.fixture(scope="module")
def bad_frames_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """1.5 s of paper_tipin fed by the scripted node; the node's last HIL_Status is kept."""
    tmp = tmp_path_factory.mktemp("badframes")
    cfg = rt_config()
    channel = new_channel("bad")
    command = load_dbc().get_message_by_name("ECU_Command")
    sent = {"bad_length": 0, "stale": 0, "unknown": 0, "out_of_range": 0, "valid": 0}
    status: dict[str, Any] = {}
    valid_ns: list[int] = []
    stop = StopFlag()

    def frame(values: dict[str, float], counter: int) -> can.Message:
        data = command.encode({**values, "AliveCounter": counter & 0xF}, strict=True)
        return can.Message(arbitration_id=command.frame_id, data=data, is_extended_id=False)

    def node() -> None:
        with can.Bus(interface="virtual", channel=channel) as bus:
            wait_for_frame(bus, 0x100)
            t0 = time.perf_counter()
            for i in range(N_VALID):
                values = dict(GOOD)
                if i % EVERY == 15:
                    values["IacValveCmd"] = 120.0  # inside the DBC range, beyond the valve's 100 %
                    sent["out_of_range"] += 1
                good = frame(values, i)
                bus.send(good)
                valid_ns.append(time.perf_counter_ns())
                sent["valid"] += 1
                if i % EVERY == 3:  # too short: 7 bytes, or none at all
                    short = bytes(good.data[:7]) if i % (2 * EVERY) == 3 else b""
                    bus.send(can.Message(arbitration_id=command.frame_id, data=short,
                                         is_extended_id=False))
                    sent["bad_length"] += 1
                elif i % EVERY == 7:  # the same counter again, right behind the original
                    bus.send(frame(values, i))
                    sent["stale"] += 1
                elif i % EVERY == 11:
                    bus.send(can.Message(arbitration_id=UNKNOWN_ID, data=bytes(8),
                                         is_extended_id=False))
                    sent["unknown"] += 1
                time.sleep(max(0.0, t0 + (i + 1) * COMMAND_PERIOD_S - time.perf_counter()))
            # the status frames after the last bad frame carry the target's rejection count:
            # skip what queued up meanwhile, then take the next two (HIL_Status every 100 ms)
            while bus.recv(0.0) is not None:
                pass
            seen = 0
            deadline = time.monotonic() + 60.0  # a hang detector
            while seen < 2 and time.monotonic() < deadline:
                msg = bus.recv(0.5)
                if msg is not None and msg.arbitration_id == 0x110:
                    decoded = load_dbc().db.decode_message(0x110, bytes(msg.data))
                    assert isinstance(decoded, dict)
                    status.update(decoded)
                    seen += 1
        # the run ends when the node is done: a node thread held off by a busy host makes the
        # run longer, never shorter than its traffic
        stop.set("node done")

    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        report = run_target_in_thread_context(
            cfg, channel, options(tmp, "paper_tipin", 30.0, loop=True), during=node,
            stop_flag=stop)
    finally:
        sys.setswitchinterval(previous)
    print(f"\nbad frames: {figures(report)}")
    return {"report": report, "sent": sent, "status": status, "log": read_log(tmp / "log.csv"),
            "valid_ns": valid_ns}


def test_every_reason_counted(bad_frames_run: dict[str, Any]) -> None:
    rx = bad_frames_run["report"]["can"]["rx"]
    sent = bad_frames_run["sent"]
    assert sent["valid"] == N_VALID and sent["bad_length"] == sent["stale"] == N_EACH
    cmd = rx["ECU_Command"]
    assert cmd["bad_length"] == N_EACH
    assert cmd["stale_counter"] == N_EACH
    assert cmd["out_of_range"] == N_EACH
    assert cmd["accepted"] == N_VALID  # clamped commands are accepted
    assert cmd["received"] == N_VALID + 2 * N_EACH
    assert rx["unknown"] == {"received": N_EACH, "unknown_id": N_EACH, "own_echo": 0}


def test_out_of_range_clamped_and_counted(bad_frames_run: dict[str, Any]) -> None:
    report, log = bad_frames_run["report"], bad_frames_run["log"]
    clamped = report["can"]["clamped_commands"]
    assert clamped["iac_pct"] == N_EACH
    assert sum(clamped.values()) == N_EACH
    # the clamped value (100 %) is what reached the valve, never 120 %
    iac = log["cmd_iac_pct"][~np.isnan(log["cmd_iac_pct"])]
    assert iac.max() == pytest.approx(100.0)
    assert np.all(iac <= 100.0)


def test_status_frame_reports_rejections(bad_frames_run: dict[str, Any]) -> None:
    status = bad_frames_run["status"]
    assert status, "no HIL_Status frame after the bad frames"
    # unknown id + bad length + stale counter (out of range is accepted, not rejected)
    assert status["RejectedFrames"] == 3 * N_EACH


def test_nothing_crashed(bad_frames_run: dict[str, Any]) -> None:
    report = bad_frames_run["report"]
    run, c, c0 = report["run"], report["counters"], report["startup"]["counters"]
    assert run["stop_reason"] == "node done"
    # released = executed + skipped; model time = the steps run (none lost but to violations)
    assert run["ticks_released"] == (run["ticks_executed"] + c["skipped_releases"]
                                     + c0["skipped_releases"])
    lost = c["model_steps_lost"] + c0["model_steps_lost"]
    assert run["model_steps"] + run["pending_catchup_steps"] == run["ticks_released"] - lost
    # fail-safe at the first tick (the node starts sending when it sees the first sensor frame),
    # left with the first command; entered again when the node stops, as it should. Every entry
    # follows a silence of the node's valid commands and every exit a valid command, in the
    # target's timestamps with its stall slack (a node thread held off > 15 ms by a busy host
    # is such a silence)
    entered = events_of(report, "fail_safe_entered")
    assert 1 <= report["can"]["fail_safe_entries"] == len(entered)
    last_ns = bad_frames_run["valid_ns"][-1]
    assert event_wall_ns(report, entered[-1]) > last_ns
    assert fail_safe_problems(report, bad_frames_run["valid_ns"],
                              round(float(rt_config().get("io.command_timeout_s")) * 1e9)) == []


# ---- flood ---------------------------------------------------------------------------------------
N_FLOOD = 5000


class DrainProbe:
    """Wraps :meth:`CommandReceiver.drain` to note every drain's frame count and bound."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.n = np.zeros(20_000, dtype=np.int64)
        self.bound = np.zeros(20_000, dtype=np.int64)
        self.calls = 0
        self._orig = CommandReceiver.drain
        #: the target's receiver (seen at its first drain), for the flood thread to watch
        self.rx: CommandReceiver | None = None

    def __call__(self, rx: CommandReceiver, bus: can.BusABC, now_ns: int, max_frames: int = 8,
                 budget_ns: int = 0) -> int:
        n = self._orig(rx, bus, now_ns, max_frames, budget_ns)
        if self.channel not in str(getattr(bus, "channel_info", "")):
            return n  # the warm-up's throw-away bus
        self.rx = rx
        i = self.calls
        if i < self.n.shape[0]:
            self.n[i] = n
            self.bound[i] = max_frames
        self.calls = i + 1
        return n


#: the count bound alone (only the tick reads, every tick, no time budget), and the defaults
#: (the loop's wait reads frames as they come; a tick that sends does not read; a 20 us budget,
#: which on the virtual bus stops a drain after a few frames)
FLOOD_SETTINGS = {
    "count": ("realtime.rx_while_waiting=false", "realtime.rx_on_tx_ticks=true",
              "io.rx_budget_s=0"),
    "default": (),
}


@pytest.mark.slow
@pytest.mark.parametrize("settings", sorted(FLOOD_SETTINGS))
def test_flood_drained_in_bounds(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch, settings: str
) -> None:
    """5000 frames sent as fast as possible while target and ECU run: bounded drain, no crash."""
    cfg = rt_config(*FLOOD_SETTINGS[settings])
    channel = new_channel("flood")
    probe = DrainProbe(channel)

    def drain(self: CommandReceiver, *args: Any, **kwargs: Any) -> int:
        return probe(self, *args, **kwargs)

    monkeypatch.setattr(CommandReceiver, "drain", drain)
    flood_span: dict[str, float] = {}
    stop = StopFlag()

    def flood() -> None:
        try:
            with can.Bus(interface="virtual", channel=channel) as bus:
                wait_for_frame(bus, 0x100)
                time.sleep(0.3)
                msg = can.Message(arbitration_id=0x7F0, data=bytes(8), is_extended_id=False)
                flood_span["start"] = time.perf_counter()
                for _ in range(N_FLOOD):
                    bus.send(msg)
                flood_span["end"] = time.perf_counter()
            # the run ends once the target has read the whole flood (and 0.2 s more), however
            # long a busy host makes that take
            deadline = time.monotonic() + 300.0  # a hang detector
            while time.monotonic() < deadline:
                rx = probe.rx
                if rx is not None and rx.counters["unknown"]["unknown_id"] >= N_FLOOD:
                    break
                time.sleep(0.01)
            time.sleep(0.2)
        finally:
            stop.set("flood read")

    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    ecu = EcuThread(channel, cfg).start()
    try:
        report = run_target_in_thread_context(
            cfg, channel, options(tmp_path, "paper_tipin", 60.0, loop=True), during=flood,
            stop_flag=stop)
    finally:
        ecu.kill()
        sys.setswitchinterval(previous)
    n = probe.n[: min(probe.calls, probe.n.shape[0])]
    bound = int(cfg.get("io.max_rx_frames_per_tick"))
    print(f"\nflood: {figures(report)}; {N_FLOOD} frames sent in "
          f"{(flood_span['end'] - flood_span['start']) * 1e3:.0f} ms; drains {probe.calls}, "
          f"at the bound {(n == bound).sum()}, fail-safe entries {report['can']['fail_safe_entries']}")
    # the bound of the config reaches the receiver, and no drain took more
    assert bound == 16
    assert np.all(probe.bound[: n.shape[0]] == bound)
    assert n.max() <= bound
    # the flood was real: it outran the drain, which stayed at its bound for many ticks (an
    # in-process sender shares the GIL with the loop, so 5000 frames take ~0.3 s to send and
    # the backlog builds in bursts: measured 184 ticks at the bound); with the time budget the
    # drains stop after a few frames (measured: 3-6 at 2-5 us a frame) and more ticks share it
    waited = report["can"]["rx_read_while_waiting"]
    if settings == "count":
        # only the ticks read: at least N_FLOOD / bound of them took frames
        assert waited == 0
        assert (n > 0).sum() >= N_FLOOD / bound
    else:
        # the loop's wait reads frames as they come, the ticks' drains the rest (how the flood
        # splits between them depends on how the host schedules the sender: not asserted)
        assert waited > 0
    # every flood frame was read and counted (the backlog clears in ~0.16 s)
    assert report["can"]["rx"]["unknown"]["unknown_id"] == N_FLOOD
    # every frame drained is the flood or a frame of the ECU's (its commands and ECU_Diag)
    ecu_frames = sum(int(v["received"]) for k, v in report["can"]["rx"].items() if k != "unknown")
    assert n.sum() + waited == N_FLOOD + ecu_frames
    # the loop kept its period: one drain per executed tick (by default: per tick that sent
    # nothing), overruns bounded (generous)
    ticks = report["run"]["ticks_executed"]
    if settings == "count":
        assert probe.calls == ticks
    else:
        # a tick that sends does not read: one drain per tick with nothing due (frames due
        # at the same tick after a stall share it; a due time a stall passed may read or not)
        due = [f["due"] for f in report["can"]["tx"].values()]
        passed = sum(f["skipped"] for f in report["can"]["tx"].values())
        assert ticks - sum(due) - passed <= probe.calls <= ticks - max(due) + passed
    # released = executed + skipped (how many were skipped is the host's business)
    run, c, c0 = report["run"], report["counters"], report["startup"]["counters"]
    assert run["ticks_released"] == ticks + c["skipped_releases"] + c0["skipped_releases"]
    assert run["stop_reason"] == "flood read"
    # commands queued behind the flood arrive late: the target may fall into fail-safe while
    # the backlog drains; entries and exits alternate and the ECU's commands are still taken
    episodes = fail_safe_episodes(report)
    assert report["can"]["fail_safe_entries"] == len(episodes)
    cmd = report["can"]["rx"]["ECU_Command"]
    assert 0 < cmd["accepted"] <= cmd["received"]
