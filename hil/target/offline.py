"""Offline runs in virtual time: the plant alone (ideal fuel, MBT spark) or in lockstep with the ECU.

In lockstep the reference ECU runs in this process at its own period and talks to the target
over python-can's in-process ``virtual`` bus (:class:`~hil.target.lockstep_bus.LockstepBus`,
a ``VirtualBus`` with a cheaper frame copy and virtual-time timestamps): every sensor frame is
sampled, quantised, encoded, sent, received and decoded, and every command frame goes back the
same way, exactly as on a real bus. Only the wall clock is missing, so the run is as fast as the
machine allows and, for one seed, bit-reproducible.
"""

from __future__ import annotations

import math
import time
import uuid
from typing import Any

from hil.config import Config
from hil.ecu.calibration import calibration_from_config
from hil.ecu.node import EcuNode
from hil.ecu.node import load_dbc as load_ecu_dbc
from hil.scenario import Scenario
from hil.target.datapath import DataPath
from hil.target.lockstep_bus import LockstepBus
from hil.target.recorder import SimResult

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
) -> SimResult:
    """Run ``scenario`` offline and return the signal log.

    :param dt_s: model step (default ``realtime.period_s``, 0.5 ms).
    :param record_period_s: log sample period.
    :param ecu: ``None`` for the plant alone with ideal feed-forward fuel and MBT spark (the
        open-loop actuator values of the config and scenario); ``"ams"`` or ``"speed-density"``
        for the reference ECU with that fuelling baseline, in lockstep over a virtual CAN bus.
    :param seed: ADC noise seed (same seed, same bytes).
    :param duration_s: run length (default: the scenario's ``duration_s``).
    :raises ConfigError, ScenarioError, DbcError, CalibrationError: for bad input.
    :raises ModelError: when the plant state becomes non-finite or leaves its pressure range.
    """
    step_s = float(dt_s if dt_s is not None else cfg.get("realtime.period_s"))
    length_s = float(duration_s if duration_s is not None else scenario.duration_s)
    dp = DataPath(
        cfg, scenario, dt_s=step_s, record_period_s=record_period_s, seed=seed,
        with_ecu=ecu is not None,
        record_rows=math.ceil(length_s / record_period_s) + 2,
    )
    dp.initialise()
    n_total = round(length_s / dp.dt_s)
    wall0 = time.perf_counter()
    if ecu is None:
        _run_plant(dp, n_total)
    else:
        _run_lockstep(dp, n_total, ecu)
    wall_s = time.perf_counter() - wall0
    sim_s = dp.step_index * dp.dt_s
    info = {
        "mode": "plant, ideal fuel" if ecu is None else f"lockstep, ECU {ecu}",
        "dt_s": dp.dt_s,
        "record_period_s": dp.record_period_s,
        "seed": seed,
        "wall_s": wall_s,
        "realtime_factor": sim_s / wall_s if wall_s > 0 else math.inf,
        "config_digest": cfg.digest,
        "can": dp.can_counters() if ecu is not None else {},
    }
    return dp.result(info)


def _run_plant(dp: DataPath, n_total: int) -> None:
    # actuator inputs of the scenario (IAC, EGR, spark...) are sampled every 5 ms, as a
    # controller would hold them; without any, the fused loop takes long chunks
    chunk = round(_ACTUATOR_PERIOD_S / dp.dt_s) if dp.has_actuator_inputs else _PLANT_CHUNK_STEPS
    chunk = max(1, chunk)
    while dp.step_index < n_total:
        dp.service_commands(None, 0)
        dp.advance(min(chunk, n_total - dp.step_index))


def _run_lockstep(dp: DataPath, n_total: int, fuel_mode: str) -> None:
    cal = calibration_from_config(with_fuel_mode(dp.cfg.tree, fuel_mode))
    node = EcuNode(load_ecu_dbc(), cal)
    ecu_every = max(1, round(cal.period_s / dp.dt_s))
    tx = dp.transmitter
    periods = [max(1, round(p / dp.dt_ns)) for p in (*tx.period_ns, *tx.offset_ns) if p > 0]
    io_every = math.gcd(ecu_every, *periods)  # every event of the ECU and the frames is a chunk end
    channel = f"hil-lockstep-{uuid.uuid4().hex}"
    hil_bus = LockstepBus(channel=channel)
    ecu_bus = LockstepBus(channel=channel)
    try:
        while dp.step_index < n_total:
            k = dp.step_index
            t_ns = k * dp.dt_ns
            t_s = k * dp.dt_s
            frames = dp.encode_due_frames(t_ns, k, 0)
            for frame in frames:
                frame.timestamp = t_s  # virtual time on the bus (and in a bus log)
            dp.send_frames(hil_bus, frames)
            if k % ecu_every == 0:
                while (msg := ecu_bus.recv(0.0)) is not None:
                    node.on_frame(msg, t_s)
                cmd = node.step(t_s)
                cmd.timestamp = t_s
                ecu_bus.send(cmd)
                # a command can only have arrived now: the target reads it before the next step
                dp.service_commands(hil_bus, t_ns)
            dp.advance(min(io_every, n_total - k))
    finally:
        hil_bus.shutdown()
        ecu_bus.shutdown()
