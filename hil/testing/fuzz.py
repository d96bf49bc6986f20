"""The command-frame fuzz of issue 10: random frames on the bus while the reference ECU runs.

The run is **lockstep in one process, tick by tick** (virtual time, 0.5 ms ticks): every tick
the fuzzer's frames due by then go on the bus, the ECU steps at its period, the target drains
its receive queue (bounded by ``io.max_rx_frames_per_tick``, as in real time), services the
commands, steps the plant and sends its due frames. This is the real-time target's order of
work, through the same code (:class:`~hil.io.rx.CommandReceiver`, the E2E link, the ECU node),
without the wall clock: on a shared host a real-time run would add fail-safe entries of its own
whenever the host stalls a process for longer than the command timeout, and the figures must
say what the *protocol* does with random frames, not what the host did.

Frames: ``share_random_length`` of them carry the command id with a random length (0..8),
``share_right_length`` the command id with the DBC length and random bytes, the rest a random
standard id and length. Which frames the target applied is known from the payloads: the ECU's
own frames are remembered, so an accepted frame with another payload is a random one applied.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from hil.can.settings import load_can
from hil.config import Config
from hil.ecu.calibration import calibration_from_config
from hil.ecu.node import EcuNode
from hil.runner.datapath import DataPath
from hil.runner.lockstep_bus import LockstepBus
from hil.runner.offline import with_fuel_mode
from hil.scenario import parse_scenario

__all__ = ["FuzzResult", "run_fuzz"]


@dataclass
class FuzzResult:
    """What the fuzz did and what the target made of it."""

    frames: int
    rate_hz: float
    e2e: bool
    #: fuzz frames by kind: command id random length / right length / random id
    by_kind: dict[str, int]
    #: ECU command frames sent, and how many of them the target accepted
    ecu_sent: int
    ecu_accepted: int
    #: fuzz frames the target accepted and applied as commands
    random_applied: int
    clamped_commands: int
    fail_safe_entries: int
    #: the target's receive counters and E2E summary (the report's ``can`` section)
    can: dict[str, Any] = field(default_factory=dict)
    #: the reference ECU's frame counts and its E2E summary of the HIL's frames
    ecu: dict[str, Any] = field(default_factory=dict)

    @property
    def ecu_accepted_pct(self) -> float:
        """Share of the ECU's commands the target accepted, %."""
        return 100.0 * self.ecu_accepted / self.ecu_sent if self.ecu_sent else math.nan


class _Tap(LockstepBus):
    """The target's side of the bus: tells, per frame read, whether the receiver accepted it."""

    def __init__(self, channel: str, accepted: Callable[[], int], ecu_payloads: set[bytes]) -> None:
        super().__init__(channel=channel)
        self._accepted = accepted
        self._ecu = ecu_payloads
        self._pending: bytes | None = None
        self._before = 0
        self.ecu_accepted = 0
        self.random_applied = 0

    def settle(self) -> None:
        """Attribute the acceptance of the frame read last (its handling is done by now)."""
        if self._pending is not None:
            if self._accepted() > self._before:
                if self._pending in self._ecu:
                    self.ecu_accepted += 1
                else:
                    self.random_applied += 1
            self._pending = None

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame (the previous one's acceptance is counted first)."""
        self.settle()
        msg = super().recv(timeout)
        if msg is not None:
            self._pending = bytes(msg.data)
            self._before = self._accepted()
        return msg


def run_fuzz(
    cfg: Config,
    *,
    frames: int = 20_000,
    rate_hz: float = 4000.0,
    share_random_length: float = 0.3,
    share_right_length: float = 0.2,
    seed: int = 0,
    fuel_mode: str = "ams",
    progress: Callable[[float], None] | None = None,
) -> FuzzResult:
    """Run the fuzz against the target and the reference ECU (see the module docstring).

    :param cfg: the configuration (with E2E in the signal map or without).
    :param frames: fuzz frames to send; the run lasts ``frames / rate_hz`` s after 0.2 s of
        fault-free start-up.
    :param rate_hz: fuzz frames per second.
    :param seed: seeds the fuzzer and the run (ADC noise).
    :param progress: called with the fraction done, about 100 times.
    """
    start_s = 0.2
    duration_s = start_s + frames / rate_hz + 0.05
    scenario = parse_scenario({"duration_s": duration_s, "inputs": {"throttle_deg": 8.0}},
                              "<fuzz>")
    dp = DataPath(cfg, scenario, dt_s=float(cfg.get("realtime.period_s")), record_period_s=1e-2,
                  seed=seed, with_ecu=True)
    dp.initialise()
    cal = calibration_from_config(with_fuel_mode(cfg.tree, fuel_mode))
    node = EcuNode(load_can(cfg.tree), cal)
    ecu_every = max(1, round(cal.period_s / dp.dt_s))
    channel = f"hil-fuzz-{seed}-{id(dp)}"
    ecu_payloads: set[bytes] = set()
    command = next(iter(dp.codec.command_frames.values()))
    name = command.name
    hil_bus = _Tap(channel, lambda: int(dp.receiver.counters[name]["accepted"]), ecu_payloads)
    ecu_bus = LockstepBus(channel=channel)
    fuzz_bus = LockstepBus(channel=channel)
    rng = np.random.default_rng(seed)
    kinds = {"command_id_random_length": 0, "command_id_right_length": 0, "random_id": 0}
    period_ns = round(1e9 / rate_hz)
    next_ns, sent = round(start_s * 1e9), 0
    n_ticks = round(duration_s / dp.dt_s)
    try:
        for k in range(n_ticks):
            now_ns = k * dp.dt_ns
            while sent < frames and next_ns <= now_ns:
                r = float(rng.random())
                if r < share_random_length:
                    ident, length = command.frame_id, int(rng.integers(0, 9))
                    kinds["command_id_random_length"] += 1
                elif r < share_random_length + share_right_length:
                    ident, length = command.frame_id, command.length
                    kinds["command_id_right_length"] += 1
                else:
                    ident, length = int(rng.integers(0, 0x800)), int(rng.integers(0, 9))
                    kinds["random_id"] += 1
                data = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
                fuzz_bus.send(can.Message(arbitration_id=ident, is_extended_id=False, data=data,
                                          timestamp=next_ns * 1e-9))
                sent += 1
                next_ns += period_ns
            t_s = k * dp.dt_s
            if k % ecu_every == 0:
                while (msg := ecu_bus.recv(0.0)) is not None:
                    node.on_frame(msg, t_s)
                cmd = node.step(t_s)
                ecu_payloads.add(bytes(cmd.data))
                cmd.timestamp = t_s
                ecu_bus.send(cmd)
            dp.service_commands(hil_bus, now_ns)
            hil_bus.settle()
            dp.advance(1)
            out = dp.encode_due_frames(now_ns, k, 0)
            for m in out:
                m.timestamp = t_s
            dp.send_frames(hil_bus, out)
            if progress is not None and k % max(1, n_ticks // 100) == 0:
                progress(k / n_ticks)
    finally:
        for bus in (hil_bus, ecu_bus, fuzz_bus):
            bus.shutdown()
    counters = dp.can_counters()
    return FuzzResult(
        frames=sent, rate_hz=rate_hz, e2e=dp.e2e is not None, by_kind=kinds,
        ecu_sent=node.counts["sent"], ecu_accepted=hil_bus.ecu_accepted,
        random_applied=hil_bus.random_applied,
        clamped_commands=sum(counters["clamped_commands"].values()),
        fail_safe_entries=int(counters["fail_safe_entries"]), can=counters,
        ecu={"counts": dict(node.counts),
             **({"e2e": node.e2e.summary()} if node.e2e is not None else {})},
    )
