"""Offline runs in virtual time: the plant alone (ideal fuel, MBT spark) or in lockstep with the ECU.

In lockstep the reference ECU runs in this process at its own period and talks to the target
over python-can's in-process ``virtual`` bus (:class:`~hil.runner.lockstep_bus.LockstepBus`,
a ``VirtualBus`` with a cheaper frame copy and virtual-time timestamps): every sensor frame is
sampled, quantised, encoded, sent, received and decoded, and every command frame goes back the
same way, exactly as on a real bus. Only the wall clock is missing, so the run is as fast as the
machine allows and, for one seed, bit-reproducible.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can

from hil.config import Config
from hil.ecu.calibration import EcuCalibration, calibration_from_config
from hil.ecu.node import EcuNode
from hil.runner import fused_lockstep, steady_start
from hil.runner.datapath import DataPath
from hil.runner.lockstep_bus import LockstepBus
from hil.runner.recorder import SimResult
from hil.scenario import Scenario

#: plant-only runs hand this many steps at a time to the fused loop when nothing else must happen
_PLANT_CHUNK_STEPS = 2000
#: scenario actuator inputs (IAC, EGR, spark, ...) are applied at this period in plant-only runs
_ACTUATOR_PERIOD_S = 0.005


def with_fuel_mode(tree: dict[str, Any], fuel_mode: str) -> dict[str, Any]:
    """A copy of the config tree whose ECU uses ``fuel_mode`` (``ams`` or ``speed-density``)."""
    return {**tree, "ecu": {**tree["ecu"], "fuel_mode": fuel_mode}}


def simulate(
    cfg: Config,
    scenario: Scenario,
    *,
    dt_s: float | None = None,
    record_period_s: float = 1e-3,
    ecu: str | None = None,
    seed: int | None = 0,
    duration_s: float | None = None,
    bus_log: str | Path | None = None,
    faults: Sequence[Any] = (),
) -> SimResult:
    """Run ``scenario`` offline and return the signal log.

    :param dt_s: model step (default ``engine.step_s``, 0.5 ms; an offline run reads no
        ``realtime`` key).
    :param record_period_s: log sample period.
    :param ecu: ``None`` for the plant alone with ideal feed-forward fuel and MBT spark (the
        open-loop actuator values of the config and scenario); ``"ams"`` or ``"speed-density"``
        for the reference ECU with that fuelling baseline, in lockstep over a virtual CAN bus.
    :param seed: ADC noise seed (same seed, same bytes).
    :param duration_s: run length (default: the scenario's ``duration_s``).
    :param bus_log: lockstep only: write every frame on the virtual bus through python-can's
        writers (``.blf``, ``.asc``, ``.log``, ...), time-stamped in virtual time.
    :param faults: ``faults`` entries added to the scenario's own (docs/faults.md), e.g.
        ``[{"at_s": 1.5, "target": "sensors.map", "kind": "short_to_ground"}]``.
    :raises ConfigError, ScenarioError, DbcError, CalibrationError: for bad input.
    :raises ModelError: when the plant state becomes non-finite or leaves its pressure range.
    """
    step_s = float(dt_s if dt_s is not None else cfg.get("engine.step_s"))
    length_s = float(duration_s if duration_s is not None else scenario.duration_s)
    dp = DataPath(
        cfg, scenario, dt_s=step_s, record_period_s=record_period_s, seed=seed,
        with_ecu=ecu is not None,
        record_rows=math.ceil(length_s / record_period_s) + 2, faults=faults,
    )
    dp.initialise()
    n_total = round(length_s / dp.dt_s)
    # the ECU and its bus are set up, like the data path, before the clock starts
    # one calibration for the settle and the run's ECU (building it costs about a millisecond)
    cal = None if ecu is None else calibration_from_config(with_fuel_mode(cfg.tree, ecu))
    lockstep = None if ecu is None else _Lockstep(dp, ecu, bus_log, cal=cal)
    if lockstep is not None and scenario.initial.mode == "steady":  # under the ECU's t = 0
        # command; the run's node does the rounds and is reset to power-on after them
        steady_start.settle(dp, lockstep.node.cal, node=lockstep.node)
    # the fused lockstep loop when the run needs no Python data path (hil.runner.fused_lockstep)
    slow_reason = None if lockstep is None else fused_lockstep.unsupported(dp, lockstep.node)
    wall0 = time.perf_counter()
    if lockstep is None:
        _run_plant(dp, n_total)
    elif slow_reason is None:
        lockstep.run_fused(n_total)
    else:
        lockstep.run(n_total)
    wall_s = time.perf_counter() - wall0
    sim_s = dp.step_index * dp.dt_s
    info = {
        "mode": "plant, ideal fuel" if ecu is None else f"lockstep, ECU {ecu}",
        "lockstep_path": None if ecu is None else (slow_reason or "fused"),
        "dt_s": dp.dt_s,
        "record_period_s": dp.record_period_s,
        "seed": seed,
        "wall_s": wall_s,
        "realtime_factor": sim_s / wall_s if wall_s > 0 else math.inf,
        "config_digest": cfg.digest,
        "can": dp.can_counters() if ecu is not None else {},
        # the DBC in use and what its signal map leaves to the open-loop configuration
        "dbc": str(dp.codec.db.path),
        "open_loop_commands": list(dp.codec.open_loop_commands),
        "unsent_sensors": list(dp.codec.map.unsent_sensors),
        # the same with the open-loop values, for the summary (lockstep runs: with an ECU)
        "signal_map": dp.codec.map_listing if ecu is not None else {},
    }
    if lockstep is not None and lockstep.node.e2e is not None:
        # what the reference ECU's E2E checks made of the HIL's frames (the target's own are
        # in can.e2e)
        info["ecu_e2e"] = lockstep.node.e2e.summary()
    return dp.result(info)


def _run_plant(dp: DataPath, n_total: int) -> None:
    # actuator inputs of the scenario (IAC, EGR, spark...) are sampled every 5 ms, as a
    # controller would hold them; without any, the fused loop takes long chunks
    # (and so are actuator faults, the last writer)
    fine = dp.has_actuator_inputs or dp.faults is not None
    chunk = round(_ACTUATOR_PERIOD_S / dp.dt_s) if fine else _PLANT_CHUNK_STEPS
    chunk = max(1, chunk)
    while dp.step_index < n_total:
        dp.service_commands(None, 0)
        dp.advance(min(chunk, n_total - dp.step_index))


class _Lockstep:
    """The reference ECU and the virtual bus of one lockstep run, built before the clock starts.

    The run goes from one ECU step to the next in one fused njit call. A sensor frame due in
    between (HIL_Engine2, 2.5 ms after HIL_Engine1) is sampled from the sensor state the fused
    loop keeps at its step and sent at the next ECU step with its own time stamp, before that
    step's frames: the ECU reads the bus only at its steps, so it gets the same frames, in the
    same order, with the same noise draws, as if each had gone out at its own time. Two such
    times between ECU steps split the run.
    """

    def __init__(self, dp: DataPath, fuel_mode: str, bus_log: str | Path | None = None, *,
                 cal: EcuCalibration | None = None) -> None:
        self.dp = dp
        self.writer: can.Listener | None = None
        if bus_log is not None:
            Path(bus_log).parent.mkdir(parents=True, exist_ok=True)
            self.writer = can.Logger(str(bus_log))
        if cal is None:
            cal = calibration_from_config(with_fuel_mode(dp.cfg.tree, fuel_mode))
        # the signal map the data path's codec resolved from ``can`` (loading the DBC again
        # cost as much as the whole fused run of the paper example)
        self.node = EcuNode(dp.codec.map, cal)
        self.ecu_every = max(1, round(cal.period_s / dp.dt_s))
        #: (steps to run, step of the snapshot or -1) per chunk start, by its phase in the
        #: schedule's hyperperiod (lockstep never skips a due time, so the plan repeats)
        self._plans: dict[int, tuple[int, int]] = {}
        periods_ns = [p for p in dp.transmitter.period_ns if p > 0]
        hyper_ns = math.lcm(round(cal.period_s * 1e9), *periods_ns)
        self._hyper_steps = math.lcm(hyper_ns, dp.dt_ns) // dp.dt_ns
        channel = f"hil-lockstep-{uuid.uuid4().hex}"
        self.raw_hil_bus = LockstepBus(channel=channel)
        #: the HIL's side: the bus itself, or behind the bus-fault gateway
        self.hil_bus = dp.wrap_bus(self.raw_hil_bus)
        self.ecu_bus = LockstepBus(channel=channel)

    def run(self, n_total: int) -> None:
        """Run to global step ``n_total``; the buses are shut down at the end."""
        dp, node, hil_bus, ecu_bus = self.dp, self.node, self.hil_bus, self.ecu_bus
        dt_ns, ecu_every = dp.dt_ns, self.ecu_every
        pending = -1  # the step of a frame sampled from the snapshot and not yet sent
        try:
            while dp.step_index < n_total:
                k = dp.step_index
                if pending >= 0:
                    self._send_due(pending, snapshot=True)
                    pending = -1
                self._send_due(k, snapshot=False)
                t_s = k * dp.dt_s
                if k % ecu_every == 0:
                    while (msg := ecu_bus.recv(0.0)) is not None:
                        node.on_frame(msg, t_s)
                    cmd = node.step(t_s)
                    cmd.timestamp = t_s
                    ecu_bus.send(cmd)
                    if self.writer is not None:
                        self.writer.on_message_received(cmd)
                    if (diag := node.diag_message(t_s)) is not None:  # ECU_Diag, when due
                        ecu_bus.send(diag)
                        if self.writer is not None:
                            self.writer.on_message_received(diag)
                    # a command can only have arrived now: the target reads it before the next step
                    dp.service_commands(hil_bus, k * dt_ns)
                plan = self._plans.get(k % self._hyper_steps)
                if plan is None:
                    plan = self._plan(k)
                n_steps, pending = plan[0], (k + plan[1] if plan[1] >= 0 else -1)
                if k + n_steps > n_total:  # the run ends inside this chunk
                    n_steps = n_total - k
                    pending = pending if pending < n_total else -1
                dp.advance(n_steps, pending)
            if pending >= 0 and dp.step_index >= pending:  # due before the end: it goes out
                self._send_due(pending, snapshot=True)
        finally:
            hil_bus.shutdown()
            self.raw_hil_bus.shutdown()
            ecu_bus.shutdown()
            if self.writer is not None:
                self.writer.stop()

    def run_fused(self, n_total: int) -> None:
        """:meth:`run` in one njit call (:func:`hil.runner.fused_lockstep.run_fused`)."""
        try:
            fused_lockstep.run_fused(self.dp, self.node, n_total, self.ecu_every, self.writer)
        finally:
            self.hil_bus.shutdown()
            self.ecu_bus.shutdown()
            if self.writer is not None:
                self.writer.stop()

    def _plan(self, k: int) -> tuple[int, int]:
        """Steps to the next stop from step ``k`` and the offset of the snapshot (-1: none)."""
        dt_ns = self.dp.dt_ns
        stop = (k // self.ecu_every + 1) * self.ecu_every
        due = [-(-t_ns // dt_ns) for t_ns in self.dp.transmitter.due_times_ns(k * dt_ns, stop * dt_ns)]
        due = [s for s in dict.fromkeys(due) if k < s < stop]
        if len(due) > 1:
            stop = due[1]  # the first one from a snapshot, the second at the run's end
        plan = (stop - k, due[0] - k if due else -1)
        if self._hyper_steps <= 100_000:
            self._plans[k % self._hyper_steps] = plan
        return plan

    def _send_due(self, step: int, *, snapshot: bool) -> None:
        dp = self.dp
        t_s = step * dp.dt_s
        frames = dp.encode_due_frames(step * dp.dt_ns, step, 0, snapshot=snapshot, t_s=t_s)
        for frame in frames:
            frame.timestamp = t_s  # virtual time on the bus (and in a bus log)
            if self.writer is not None:
                self.writer.on_message_received(frame)
        dp.send_frames(self.hil_bus, frames)
