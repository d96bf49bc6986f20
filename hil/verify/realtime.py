"""Run one case in real time against an ECU on a CAN bus, and judge it with the case's
real-time tolerances.

The target is :func:`hil.runner.wallclock.run_target` in this process; the ECU under test is
either external (already on the bus: a real ECU, another process) or, with
``--with-reference-ecu``, hil's reference ECU started here as its own process (``hil ecu``) with
the case's configuration, for the run's length. A case with ``ecu_silence: [t0, t1]`` stops that
process with SIGSTOP at ``t0`` and resumes it with SIGCONT at ``t1``, which is an ECU falling
silent and coming back. ``t0`` and ``t1`` are model times of the run (the log's ``time_s``): the
target itself sends each signal at its first tick at or after that time and logs the
``ecu_silent`` (``ecu_resumed``) event at that tick's model time
(:class:`hil.runner.wallclock.TimedAction`). So these events are on the clock of the target's
own events (``fail_safe_entered``, ...) and of the signal log, also when a host stall made the
model time lag the wall clock (a real-time violation resynchronises the schedule).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np
import yaml

from hil.can.dbc import load_dbc
from hil.errors import HilError
from hil.runner.wallclock import TargetOptions, TimedAction, run_target
from hil.verify.expect import RunData, case_verdict, evaluate
from hil.verify.lockstep import base_result
from hil.verify.prepare import (
    FaultsUnsupported,
    Settings,
    case_config,
    case_dir,
    case_scenario,
    scenario_tree,
    with_absolute_files,
)
from hil.verify.result import CaseResult
from hil.verify.spec import TestCase

#: imports, numba cache load, calibration before ``hil ecu`` prints its start line
ECU_START_TIMEOUT_S = 120.0
#: the ECU's first command after its start line (numba cache load, calibration, first period)
ECU_FIRST_FRAME_TIMEOUT_S = 120.0


@functools.cache
def _frame_id(name: str) -> int:
    """The CAN id of a frame of the contract (``HIL_Engine1``, ``ECU_Command``)."""
    return int(load_dbc().db.get_message_by_name(name).frame_id)


@dataclass
class RealtimeOptions:
    """The bus and how the ECU under test gets there."""

    bus_config: Mapping[str, Any]
    with_reference_ecu: bool = False
    #: SCHED_FIFO priority of hil's ECU process (below the target's realtime.priority, 80):
    #: a bench ECU is its own hardware, never starved by the host; 0 leaves it SCHED_OTHER
    ecu_priority: int = 70
    #: extra environment for the ECU process (NUMBA_CACHE_DIR, ...)
    env: Mapping[str, str] = field(default_factory=dict)


def _read_log(path: Path) -> dict[str, np.ndarray]:
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, j] for j, name in enumerate(header)}


def _unique_events(report: Mapping[str, Any]) -> list[tuple[str, float]]:
    """The report's events as ``(kind, t_s)``, without repeats (the loop hands some in twice)."""
    seen: set[tuple[Any, ...]] = set()
    out = []
    for e in report.get("events", []):
        key = (e.get("tick"), e.get("kind"), e.get("text"))
        if key in seen or "t_s" not in e:
            continue
        seen.add(key)
        out.append((str(e["kind"]), float(e["t_s"])))
    return sorted(out, key=lambda kt: kt[1])


class _EcuProcess:
    """``hil ecu`` on the case's bus and configuration, as its own process."""

    def __init__(self, case: TestCase, settings: Settings, opts: RealtimeOptions, out: Path) -> None:
        cmd = [sys.executable, "-m", "hil", "ecu"]
        for key, value in opts.bus_config.items():
            flag = {"interface": "-i", "channel": "-c", "bitrate": "-b"}.get(key)
            if flag is not None and value is not None:
                cmd += [flag, str(value)]
        for f in settings.config_files:
            cmd += ["--config", f]
        for o in (*case.overrides, *settings.overrides):
            cmd += ["--set", o]
        cmd += ["--fuel-mode", case.ecu]
        self.log_path = out / "ecu.txt"
        self._log = open(self.log_path, "w")  # closed in stop()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._log, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1", **opts.env})
        assert self.proc.stdout is not None
        started = threading.Event()
        lines: list[str] = []

        def reader() -> None:
            assert self.proc.stdout is not None
            for line in self.proc.stdout:
                lines.append(line)
                if not self._log.closed:
                    self._log.write(line)
                if line.startswith("hil ecu:"):
                    started.set()
            started.set()

        self.scheduling = _make_fifo(self.proc.pid, opts.ecu_priority)
        # the bus is opened before the process starts looking, so its first frame is not missed
        watch = can.Bus(**dict(opts.bus_config))
        try:
            threading.Thread(target=reader, daemon=True).start()
            if not started.wait(ECU_START_TIMEOUT_S) or self.proc.poll() is not None:
                self.stop()
                raise HilError(f"hil ecu did not start (see {self.log_path}): "
                               f"{''.join(lines)[-300:]}")
            # the start line comes before the ECU's set-up: the target must not start before
            # the ECU's loop runs, or it sits in fail-safe (injectors off) and may stall
            if not _wait_for(watch, _frame_id("ECU_Command"), ECU_FIRST_FRAME_TIMEOUT_S):
                self.stop()
                raise HilError(f"hil ecu sent no ECU_Command within {ECU_FIRST_FRAME_TIMEOUT_S:g} s "
                               f"(see {self.log_path})")
        finally:
            watch.shutdown()

    def stop(self) -> None:
        """SIGCONT (in case it is stopped), SIGTERM, wait; kill if it does not end."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGCONT)
                self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        time.sleep(0.1)  # the reader thread writes the last lines
        self._log.close()


def _make_fifo(pid: int, priority: int) -> str:
    """Give the ECU process SCHED_FIFO at ``priority`` if the host allows; say what it got."""
    if priority <= 0:
        return "SCHED_OTHER"
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as err:  # no CAP_SYS_NICE / rtprio limit: run it anyway
        return f"SCHED_OTHER (SCHED_FIFO/{priority} refused: {err})"
    return f"SCHED_FIFO/{priority}"


def _wait_for(bus: can.BusABC, frame_id: int, timeout_s: float) -> bool:
    """Read ``bus`` until a frame with ``frame_id`` arrives (True) or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(0.2)
        if msg is not None and msg.arbitration_id == frame_id:
            return True
    return False


def _signal(pid: int, sig: signal.Signals) -> Callable[[], None]:
    """A call that sends ``sig`` to ``pid`` and is silent when the process has ended already
    (the case then fails on what the target saw, not on a traceback in the target's tick)."""

    def send() -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, sig)

    return send


def silence_actions(pid: int, window: tuple[float, float]) -> tuple[TimedAction, ...]:
    """The target's actions for ``ecu_silence: [t0, t1]``: SIGSTOP the ECU process at model time
    ``t0`` (event ``ecu_silent``), SIGCONT at ``t1`` (event ``ecu_resumed``)."""
    t0, t1 = window
    return (TimedAction(t0, "ecu_silent", f"ECU process {pid} stopped (SIGSTOP)",
                        _signal(pid, signal.SIGSTOP)),
            TimedAction(t1, "ecu_resumed", f"ECU process {pid} resumed (SIGCONT)",
                        _signal(pid, signal.SIGCONT)))


def run_realtime_case(case: TestCase, settings: Settings, opts: RealtimeOptions) -> CaseResult:
    """Run ``case`` in real time on ``opts.bus_config`` and return its verdict."""
    res = base_result(case, "realtime")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        cfg = case_config(case, settings)
        case_scenario(case)  # validates, faults included
    except FaultsUnsupported as err:
        res.message = str(err)
        return res
    if case.ecu == "none":
        res.message = "ecu: none is a plant-only run; it has no real-time form"
        return res
    if case.ecu_silence is not None and not opts.with_reference_ecu:
        res.message = ("ecu_silence needs hil's own ECU process (--with-reference-ecu); an "
                       "external ECU cannot be silenced from here")
        return res
    out = case_dir(case, settings)
    tree, _, base = scenario_tree(case)
    with_absolute_files(tree, base)  # the copy below lives in the case's folder
    if case.faults:
        tree["faults"] = [*tree.get("faults", []), *case.faults]
    scenario_file = out / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(tree, sort_keys=False))
    log, report_path = out / "log.csv", out / "report.json"
    bus_log = out / f"bus{settings.bus_log_ext}"
    options = TargetOptions(scenario=str(scenario_file), duration_s=case.duration_s,
                            report=str(report_path), log=str(log), bus_log=str(bus_log),
                            record_period_s=settings.record_period_s, seed=case.seed,
                            handle_signals=False, verbose=False)
    ecu = None
    try:
        if opts.with_reference_ecu:
            ecu = _EcuProcess(case, settings, opts, out)
            if case.ecu_silence is not None:
                options = dataclasses.replace(
                    options, actions=silence_actions(ecu.proc.pid, case.ecu_silence))
        report = run_target(cfg, dict(opts.bus_config), options)
    except HilError as err:
        res.message = f"the run stopped: {type(err).__name__}: {err}"
        return res
    finally:
        if ecu is not None:
            ecu.stop()
        res.wall_s, res.cpu_s = time.perf_counter() - wall0, time.process_time() - cpu0
    res.log_path, res.bus_log_path, res.report_path = str(log), str(bus_log), str(report_path)
    events = _unique_events(report)  # the target's, ecu_silent/ecu_resumed included
    res.events = events
    counters, m = report.get("counters", {}), report.get("metrics_us", {})
    res.deadline = {
        "ticks_released": report.get("run", {}).get("ticks_released"),
        "overrun_count": counters.get("overrun_count"),
        "rt_violations": counters.get("rt_violations"),
        "TET_p99_us": m.get("TET", {}).get("p99"),
        "response_time_max_us": m.get("response_time", {}).get("max"),
        "wakeup_latency_p99_us": m.get("wakeup_latency", {}).get("p99"),
        "valid": report.get("run", {}).get("valid"),
        "fail_safe_entries": report.get("can", {}).get("fail_safe_entries"),
    }
    if ecu is not None:
        res.deadline["ecu_process"] = ecu.scheduling
        stopped = [ln for ln in ecu.log_path.read_text().splitlines() if "stopped:" in ln]
        if stopped:
            res.deadline["ecu_stats"] = stopped[-1].partition("stopped:")[2].strip()
    run = RunData(columns=_read_log(log), events=events, can=report.get("can", {}), report=report,
                  realtime=True)
    res.outcomes = [evaluate(exp, run) for exp in case.expectations]
    res.verdict = case_verdict(res.outcomes)
    violations = counters.get("rt_violations", 0) or 0
    entries = report.get("can", {}).get("fail_safe_entries", 0) or 0
    if res.verdict != "pass" and (violations or entries) and case.ecu_silence is None:
        # say so next to the failures: a host stall of the target or a silent ECU process puts
        # the target in fail-safe (injectors off), which shows in every fuelling signal
        res.message = (f"note: the run had {violations} real-time violation(s) and {entries} "
                       f"fail-safe entr{'y' if entries == 1 else 'ies'} (see {report_path})")
    return res
