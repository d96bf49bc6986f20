"""The ECU process dies (SIGKILL) mid-run and a new one attaches: fail-safe, then recovery, on hil_shm.

Three processes on one ``hil_shm`` channel, no network namespace, no privileges: the target (in
this process, :func:`run_target`), the reference ECU (``python -m hil ecu -i hil_shm``) and
python-can's own logger (``python -m can.logger -i hil_shm``) as a third party. 0.6 s after the
target's first frame the ECU gets SIGKILL; 0.1 s later a new ECU process, started beforehand with
its kernels loaded (``ecu_later.py``), attaches and runs ``hil ecu``. The run ends 0.5 s after
the new ECU's first command.

Every time bound is taken in the target's own timestamps (its tick releases) against the frames'
bus stamps (CLOCK_MONOTONIC, the same clock), and grows by the stall slack the target's report
gives (its longest tick response time), so a host that steals 40 % of the CPU widens the bounds
by what it did instead of failing the test.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from hil.rt.scheduler import StopFlag
from hil.runner.wallclock import TargetOptions, run_target
from hil.testing.processes import ecu_child, logger_child, shm_channel

from .conftest import (
    COMMAND_PERIOD_S,
    ENV,
    RING_OVERRIDE,
    command_stamps_ns,
    event_wall_ns,
    fail_safe_episodes,
    fail_safe_problems,
    figures,
    median_period_s,
    period_ns,
    read_log,
    rt_config,
    stall_slack_ns,
    t0_in_reports,
    unique_events,
    wait_for_frame,
)

KILL_AFTER_S = 0.6
SILENCE_S = 0.1
AFTER_RESTART_S = 0.5
TIMEOUT_S = 0.015  # io.command_timeout_s: three command periods
#: interpreter start, imports and the numba cache load of a child on a busy host, generously
ATTACH_TIMEOUT_S = 100.0
MAX_RUN_S = 120.0  # a limit: the script ends the run (the signal log is sized for it)


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run the target while the ECU process is killed and a new one attaches."""
    tmp = tmp_path_factory.mktemp("killed")
    channel = shm_channel("killed")
    bus = {"interface": "hil_shm", "channel": channel}
    overrides = [RING_OVERRIDE, f"io.command_timeout_s={TIMEOUT_S}"]
    cfg = rt_config(overrides[1])
    first = ecu_child(bus, tmp / "ecu1.out", overrides=overrides)
    # the new ECU: a fresh process, started now and loaded, that attaches to the bus only when
    # the script says so (an interpreter start alone can outlast a fuel-less engine's spin-down)
    go = tmp / "go"
    second = ecu_child(bus, tmp / "ecu2.out", overrides=overrides)
    second.cmd = [second.cmd[0], str(Path(__file__).with_name("ecu_later.py")), str(go), "--",
                  *second.cmd[3:]]
    logger = logger_child(bus, tmp / "bus.log", tmp / "logger.out")
    for child in (first, second, logger):
        child.env.update({"NUMBA_CACHE_DIR": ENV["NUMBA_CACHE_DIR"]})
    stop = StopFlag()
    marks: dict[str, int] = {}
    errors: list[BaseException] = []

    def script() -> None:
        try:
            with can.Bus(interface="hil_shm", channel=channel) as probe:
                wait_for_frame(probe, 0x100, ATTACH_TIMEOUT_S)  # the target's loop is running
            assert second.wait_for_output("ecu_later: ready", ATTACH_TIMEOUT_S), second.output()
            time.sleep(KILL_AFTER_S)
            first.kill()  # returns once the process is gone: all its frames are stamped before
            marks["kill_ns"] = time.perf_counter_ns()
            time.sleep(SILENCE_S)
            marks["restart_ns"] = time.perf_counter_ns()
            go.touch()
            with can.Bus(interface="hil_shm", channel=channel) as probe:
                wait_for_frame(probe, 0x200, ATTACH_TIMEOUT_S)  # the new ECU is on the bus
            time.sleep(AFTER_RESTART_S)
        except BaseException as err:  # handed to the fixture below
            errors.append(err)
        finally:
            stop.set("test script done")

    logger.start()
    first.start()
    second.start()
    assert logger.wait_for_output("Connected to", ATTACH_TIMEOUT_S), logger.output()
    # the target starts once the ECU is on the bus (else a fuel-less engine stalls while a busy
    # host starts the ECU's interpreter)
    with can.Bus(interface="hil_shm", channel=channel) as probe:
        wait_for_frame(probe, 0x200, ATTACH_TIMEOUT_S)
    helper = threading.Thread(target=script, name="hil-it-script", daemon=True)
    helper.start()
    try:
        with t0_in_reports():
            report = run_target(cfg, bus, TargetOptions(
                scenario="paper_tipin", duration_s=MAX_RUN_S, loop=True,
                report=str(tmp / "report.json"), log=str(tmp / "log.csv"), handle_signals=False,
                verbose=False), stop_flag=stop)
    finally:
        helper.join(timeout=ATTACH_TIMEOUT_S)
        first.kill()
        second.stop()
        logger.stop(signum=2)  # SIGINT: can.logger flushes its file on Ctrl-C only
    if errors:
        raise errors[0]
    frames = list(can.LogReader(str(tmp / "bus.log")))
    print(f"\nkilled ECU on hil_shm: {figures(report)}; stall slack "
          f"{stall_slack_ns(report) / 1e6:.2f} ms")
    return {"report": report, "log": read_log(tmp / "log.csv"), "frames": frames,
            "marks": marks, "tmp": Path(tmp), "cfg": cfg}


def _commands(run: dict[str, Any]) -> tuple[list[int], list[int]]:
    """Command stamps of the first ECU (before the kill) and of the second (after the restart)."""
    cmds = command_stamps_ns(run["frames"])
    kill, restart = run["marks"]["kill_ns"], run["marks"]["restart_ns"]
    return [t for t in cmds if t < kill], [t for t in cmds if t > restart]


def _kill_episode(run: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The fail-safe entry after the first ECU's last command and the exit that ends it."""
    report = run["report"]
    first, _ = _commands(run)
    assert first, "the first ECU never sent a command the logger saw"
    after = [(e, x) for e, x in fail_safe_episodes(report) if event_wall_ns(report, e) > first[-1]]
    assert after, unique_events(report)
    entry, exit_ = after[0]
    assert exit_ is not None, "fail-safe never left after the new ECU attached"
    return entry, exit_


def test_fail_safe_within_three_command_periods_of_the_last_frame(
        killed_run: dict[str, Any]) -> None:
    report = killed_run["report"]
    first, _ = _commands(killed_run)
    entry, _ = _kill_episode(killed_run)
    R, P = stall_slack_ns(report), period_ns(report)
    gap_ns = event_wall_ns(report, entry) - first[-1]
    print(f"\nlast command -> fail-safe entry: {gap_ns / 1e6:.2f} ms (stall slack {R / 1e6:.2f} ms)")
    # read at most R + P after its stamp, declared silent at the first check past the timeout
    # (checks at most P + 2R apart), stamped with that tick's release
    assert gap_ns <= 3 * round(COMMAND_PERIOD_S * 1e9) + 2 * P + 3 * R + 500_000
    # and not before the timeout: the check runs at most R after its release
    assert gap_ns >= round(TIMEOUT_S * 1e9) - R - 500_000
    # the first ECU died where the script killed it: nothing of it after the SIGKILL
    assert first[-1] <= killed_run["marks"]["kill_ns"]


def test_control_resumes_when_a_new_ecu_attaches(killed_run: dict[str, Any]) -> None:
    report, log = killed_run["report"], killed_run["log"]
    _, second = _commands(killed_run)
    entry, exit_ = _kill_episode(killed_run)
    assert second, "the new ECU's commands never reached the bus"
    R, P = stall_slack_ns(report), period_ns(report)
    took_ns = event_wall_ns(report, exit_) - second[0]
    print(f"\nnew ECU's first command -> fail-safe left: {took_ns / 1e6:.2f} ms")
    # its first command is valid (after a silence any alive counter starts a new sequence) and
    # taken at the first tick after it is read
    assert -R - 500_000 <= took_ns <= 2 * P + 2 * R + 500_000
    # in the log: fail-safe (no fuel, fail-safe spark) between entry and exit, fuel again after
    t = log["time_s"]
    inside = (t > entry["t_s"] + 0.002) & (t < exit_["t_s"] - 0.001)
    assert inside.any()
    assert np.all(log["fail_safe"][inside] == 1.0)
    assert np.all(log["mdot_fi_kg_s"][inside] == 0.0)  # io.fail_safe.injectors_off
    assert np.all(log["spark_adv_deg"][inside] == pytest.approx(10.0))
    controlled = (t > exit_["t_s"] + 0.01) & (log["fail_safe"] == 0.0)
    assert controlled.any()
    stalled_at = report["run"].get("engine_stalled_at_s")  # absent: the engine did not stall
    if stalled_at is None:
        assert np.all(log["mdot_fi_kg_s"][controlled] > 1e-4)
    else:
        # a busy host can make the new ECU's start (after the signal) long enough for the
        # fuel-less engine to stall: in the silence or while it spins down after it, never later
        # under control. How far it spins down grows with the silence (measured: a 0.59 s silence,
        # the stall 0.34 s after the exit; a short one, 93 ms after), so the bound is the silence's
        # own length after the exit (at least 0.3 s), in the target's timestamps
        silence_s = exit_["t_s"] - entry["t_s"]
        assert entry["t_s"] <= stalled_at <= exit_["t_s"] + max(0.3, silence_s), (
            entry, exit_, stalled_at)


def test_every_fail_safe_episode_is_explained_by_the_bus(killed_run: dict[str, Any]) -> None:
    report = killed_run["report"]
    cmds = command_stamps_ns(killed_run["frames"])
    assert fail_safe_problems(report, cmds, round(TIMEOUT_S * 1e9)) == []
    assert report["can"]["fail_safe_entries"] == len(fail_safe_episodes(report))


def test_accounting_through_the_silence(killed_run: dict[str, Any]) -> None:
    report = killed_run["report"]
    run, c, c0 = report["run"], report["counters"], report["startup"]["counters"]
    assert run["stop_reason"] == "test script done"
    # every release was executed or skipped: released = executed + skipped
    assert run["ticks_released"] == (run["ticks_executed"] + c["skipped_releases"]
                                     + c0["skipped_releases"])
    # model time kept wall time but for the steps a violation lost
    lost = c["model_steps_lost"] + c0["model_steps_lost"]
    assert run["model_steps"] + run["pending_catchup_steps"] == run["ticks_released"] - lost


def test_logger_sees_sensor_frames_at_their_dbc_periods(killed_run: dict[str, Any]) -> None:
    """Acceptance: python -m can.logger -i hil_shm beside a running target sees HIL_Engine1/2
    at their DBC periods (median of its own stamp differences within 2 %), and never more
    frames than the target says it sent."""
    report, frames = killed_run["report"], killed_run["frames"]
    for name, frame_id, period_s in (("HIL_Engine1", 0x100, 5e-3), ("HIL_Engine2", 0x101, 10e-3)):
        stamps = [m.timestamp for m in frames if m.arbitration_id == frame_id]
        assert len(stamps) <= report["can"]["tx"][name]["sent"]
        assert len(stamps) > 10
        assert median_period_s(stamps) == pytest.approx(period_s, rel=0.02), name


def test_each_event_reported_once(killed_run: dict[str, Any]) -> None:
    report = killed_run["report"]
    assert len(report["events"]) == len(unique_events(report)), report["events"]
