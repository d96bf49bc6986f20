"""Robust, bounded reception of ECU command frames, for a single-threaded real-time loop.

:class:`CommandReceiver` reads at most ``max_frames`` frames per tick with ``bus.recv(0.0)``, and
in real time stops early once a time budget is spent (a flood of frames cannot starve the loop:
the rest wait for the next tick; on udp_multicast one frame costs 15-30 us), rejects and counts bad
frames by reason, keeps the latest valid :class:`Commands` and the time it arrived, and says when
the ECU has gone silent. No threads, no allocation beyond what python-can itself does.

Rejection reasons (the deadline report's ``can`` section):

- ``unknown_id``: not a command frame of the DBC (counted under the pseudo frame ``"unknown"``);
- ``bad_length``: the DLC differs from the DBC length;
- ``stale_counter``: the alive counter is not last + 1 (mod ``2 ** length``), the rule of
  :class:`hil.can.receive.AliveCounter`: the first frame after start or after a timeout is
  accepted whatever its counter; a rejected frame's counter becomes the reference, so a frozen
  counter stays rejected while one lost frame costs one frame only. A frame the signal map gives
  no counter is not checked;
- ``out_of_range``: accepted, but at least one command was clamped to its limit;
- ``e2e_rejected`` (frames under AUTOSAR E2E only, :mod:`hil.can.e2e_link`): the E2E receiver did
  not accept it (CRC, DataID, counter, or the state machine not VALID); a wrong length counts as
  ``bad_length``. Such a frame never uses the alive-counter rule above.

The ECU's diagnosis frame (``ECU_Diag``, when the map has one) is handed to
:class:`~hil.io.diag_rx.DiagReceiver` (:attr:`CommandReceiver.diag`) and counted under its name.
Frames the HIL itself sends (a bus that loops frames back, like ``udp_multicast``) are counted as
``own_echo`` under the pseudo frame ``"unknown"``, not as rejections. Silence is judged *after*
the drain: a target that stalled while valid commands waited in the queue has not lost its ECU.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Final

import can

from hil.can.e2e_link import E2eLink
from hil.can.receive import AliveCounter, timed_out
from hil.io.actuators import ActuatorModel, Commands
from hil.io.codec import Codec, RxFrame
from hil.io.diag_rx import DiagReceiver

UNKNOWN: Final = "unknown"
REASONS: Final = ("unknown_id", "bad_length", "stale_counter", "out_of_range")
#: the rejection reason of a frame under E2E (only in the counters of such frames)
E2E_REJECTED: Final = "e2e_rejected"
NS_PER_S: Final = 1_000_000_000
DEFAULT_TIMEOUT_PERIODS: Final = 3


class CommandReceiver:
    """Drain command frames from a bus, validate them, keep the latest valid command.

    :param codec: the codec of the DBC in use.
    :param actuators: clamps each accepted command (and counts the clamped fields).
    :param timeout_s: silence after which :meth:`silent` is true; default three command periods
        from the DBC.
    :param e2e: the HIL side's E2E link (:mod:`hil.can.e2e_link`): a command frame it checks is
        accepted only when its E2E receiver accepts it (CRC, counter, state machine VALID)
        instead of by the alive-counter rule, and :meth:`silent` is also true while its state
        machine is not VALID. None: no E2E.
    """

    def __init__(
        self, codec: Codec, actuators: ActuatorModel, timeout_s: float | None = None,
        e2e: E2eLink | None = None,
    ) -> None:
        self.codec = codec
        self.actuators = actuators
        self.timeout_ns: int = (
            DEFAULT_TIMEOUT_PERIODS * codec.command_period_ns
            if timeout_s is None
            else round(timeout_s * NS_PER_S)
        )
        #: the latest valid command (clamped), None before the first one
        self.latest: Commands | None = None
        #: time of the latest valid command frame, ns (the caller's clock), None before it
        self.last_valid_ns: int | None = None
        #: command timeouts so far (transitions into silence after a valid frame)
        self.timeouts = 0
        #: receive calls that raised (bus-off, interface down, socket errors)
        self.bus_errors = 0
        #: CAN error frames seen on the bus
        self.error_frames = 0
        #: frames read by :meth:`receive` (while the loop waited), not by :meth:`drain`
        self.read_while_waiting = 0
        names = [f.name for f in codec.command_frames.values()]
        #: per frame name: received, accepted and the rejection reasons; plus "unknown"
        self.counters: dict[str, dict[str, int]] = {
            name: {"received": 0, "accepted": 0, **dict.fromkeys(REASONS, 0)} for name in names
        }
        self.counters[UNKNOWN] = {"received": 0, "unknown_id": 0, "own_echo": 0}
        #: the ECU's DTCs from its diagnosis frame (None: the signal map has no such frame)
        self.diag = DiagReceiver(codec.map) if codec.map.diag_frame is not None else None
        if self.diag is not None:
            self.counters[self.diag.name] = self.diag.counters
        self.e2e = e2e if e2e is not None and e2e.receivers else None
        #: id -> the E2E-checked command frames (their counter is the E2E counter)
        self._e2e_ids: frozenset[tuple[int, bool]] = frozenset()
        if self.e2e is not None:
            self._e2e_ids = frozenset(k for k in self.e2e.receivers
                                      if k[0] in codec.command_frames)
            for i, f in codec.command_frames.items():
                if any(k[0] == i for k in self._e2e_ids):
                    self.counters[f.name]["e2e_rejected"] = 0
        #: ids of the frames the HIL sends (echoes of them are not the ECU's)
        self._own_ids = frozenset(f.frame_id for f in codec.tx_frames)
        #: the alive-counter rule per command frame that has a counter
        self._alive: dict[int, AliveCounter] = {
            i: AliveCounter(f.counter_modulus) for i, f in codec.command_frames.items()
            if f.counter is not None
        }
        self._timed_out = False

    def _check_timeout(self, now_ns: int) -> bool:
        if self.last_valid_ns is None:
            return True
        if now_ns - self.last_valid_ns > self.timeout_ns:
            if not self._timed_out:
                self._timed_out = True
                self.timeouts += 1
                # resynchronise: the first frame after a timeout is accepted whatever its counter
                for alive in self._alive.values():
                    alive.reset()
            return True
        return False

    def silent(self, now_ns: int) -> bool:
        """True when no valid command arrived within the timeout (or none ever did), or, with
        E2E, while a command frame's state machine is not VALID."""
        e2e = self.e2e
        if e2e is not None:
            e2e.poll(now_ns)
            if not e2e.all_valid():
                self._check_timeout(now_ns)
                return True
        return self._check_timeout(now_ns)

    def drain(
        self, bus: can.BusABC, now_ns: int, max_frames: int = 8, budget_ns: int = 0
    ) -> int:
        """Read up to ``max_frames`` frames without blocking and process them.

        :param now_ns: the loop's time (e.g. ``time.perf_counter_ns()`` or virtual time), stored
            as the arrival time of valid frames.
        :param budget_ns: when > 0, no further frame is read once this much wall time
            (``perf_counter_ns``) went into the drain; the first frame is always read. 0 (the
            lockstep clock: virtual time must not depend on the host's speed) bounds by count only.
        :return: the number of frames read.
        """
        n = 0
        deadline_ns = time.perf_counter_ns() + budget_ns if budget_ns > 0 else 0
        while n < max_frames:
            if deadline_ns and n and time.perf_counter_ns() >= deadline_ns:
                break
            try:
                msg = bus.recv(0.0)
            except (can.CanError, OSError):
                # bus-off, interface down, a socket error: count it, try again next tick; the
                # command timeout takes the engine to fail-safe if it lasts
                self.bus_errors += 1
                break
            if msg is None:
                break
            n += 1
            self._take(msg, now_ns)
        self._check_timeout(now_ns)
        return n

    def receive(self, bus: can.BusABC, timeout_s: float, clock: Callable[[], int]) -> bool:
        """Wait up to ``timeout_s`` for one frame and process it, stamped ``clock()`` on arrival
        (the real-time loop's wait: frames are handled as they come instead of in the tick).

        :return: True when a frame was read (call again), False on a timeout or a receive
            error (counted in :attr:`bus_errors`; the caller stops waiting on the bus).
        """
        try:
            msg = bus.recv(timeout_s)
        except (can.CanError, OSError):
            self.bus_errors += 1
            return False
        if msg is None:
            return False
        self.read_while_waiting += 1
        self._take(msg, clock())
        return True

    def _take(self, msg: can.Message, now_ns: int) -> None:
        """Count an error frame, skip a remote frame, handle any other."""
        if msg.is_error_frame:
            self.error_frames += 1
        elif not msg.is_remote_frame:
            self._handle(msg, now_ns)

    def _handle(self, msg: can.Message, now_ns: int) -> None:
        frame = self.codec.command_frames.get(msg.arbitration_id)
        if frame is None:
            if self.diag is not None and self.diag.matches(msg):
                self.diag.take(msg, now_ns)
                return
            c = self.counters[UNKNOWN]
            c["received"] += 1
            c["own_echo" if msg.arbitration_id in self._own_ids else "unknown_id"] += 1
            return
        c = self.counters[frame.name]
        c["received"] += 1
        if self._e2e_ids and (frame.frame_id, msg.is_extended_id) in self._e2e_ids:
            self._handle_e2e(msg, frame, c, now_ns)
            return
        if msg.dlc != frame.length or len(msg.data) != frame.length:
            c["bad_length"] += 1
            return
        # the id and the length are checked: decoding cannot fail
        cmd, counter = self.codec.decode_command_counter(msg)
        alive = self._alive.get(frame.frame_id)
        if alive is not None:
            if self.last_valid_ns is not None and timed_out(self.last_valid_ns, now_ns,
                                                            self.timeout_ns):
                alive.reset()  # after a silence any counter restarts the sequence
            if not alive.check(counter):
                c["stale_counter"] += 1
                return
        self._accept(cmd, c, now_ns)

    def _handle_e2e(self, msg: can.Message, frame: RxFrame, c: dict[str, int], now_ns: int) -> None:
        """A command frame under E2E: its receiver decides (a wrong length is ERROR there)."""
        assert self.e2e is not None
        if not self.e2e.check(frame.frame_id, msg.is_extended_id, msg.data, now_ns):
            c["bad_length" if len(msg.data) != frame.length else "e2e_rejected"] += 1
            return
        cmd, _ = self.codec.decode_command_counter(msg)
        self._accept(cmd, c, now_ns)

    def _accept(self, cmd: Commands, c: dict[str, int], now_ns: int) -> None:
        cmd, n_clamped = self.actuators.limit(cmd)
        if n_clamped:
            c["out_of_range"] += 1
        c["accepted"] += 1
        self.latest = cmd
        self.last_valid_ns = now_ns
        self._timed_out = False

    def rejected_total(self) -> int:
        """Frames rejected so far, all frames and reasons (``out_of_range`` is not a rejection)."""
        return sum(
            v for c in self.counters.values() for k, v in c.items()
            if k not in ("received", "accepted", "out_of_range", "own_echo")
        )
