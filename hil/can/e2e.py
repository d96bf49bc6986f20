"""AUTOSAR E2E protection (sender) and checking (receiver) of CAN frame bytes.

The CRCs are the ``autosar-e2e`` library's (profiles P01, P02, P05, P11): it computes and checks
the CRC of a buffer in place and answers a bool. Everything around it is here:

* :class:`E2eProtector` owns the sender's counter (the packer rebuilds the frame from signals
  every cycle, so the counter cannot live in the buffer): :meth:`E2eProtector.protect` writes
  the counter into the frame the layout has just packed, then has the library write the CRC.
  The library increments the counter it finds before computing the CRC, so the protector writes
  one less and makes the positional call (keywords cost the extension more than the CRC); only
  P02's 15 -> 0 step, where the library's increment would write 16, uses
  ``increment_counter=False`` with the counter written as is.
* :class:`E2eChecker` adds the counter supervision the library lacks and returns an
  :class:`E2eStatus` per check (AUTOSAR P04..P11 ``DoChecks`` rules):
  ``delta = (counter - last_valid) mod modulus``; 0 REPEATED, 1 OK, 2..max_delta_counter
  OKSOMELOST, otherwise WRONGSEQUENCE. Every frame that passes the CRC and length check becomes
  the new reference, including REPEATED and WRONGSEQUENCE (the P05/P11 re-sync); a frame that
  fails (ERROR) never moves it; NONEWDATA leaves it alone. The first valid frame after
  construction or :meth:`E2eChecker.reset` is OK and sets the reference: that is Profile 1/2's
  "WaitForFirstData" rule, whose INITIAL status ``E2E_P01MapStatusToSM`` maps to ``E2E_P_OK``
  with the legacy profile behaviour (SWS_E2E_00476); the newer profiles leave the first frame
  to the state machine, which still needs ``min_ok_state_init`` good checks before VALID.
* ``profile: counter_only`` frames (DBCs without a CRC signal) get the same statuses from the
  alive counter alone; ERROR is then only a wrong frame length.
* :class:`E2eReceiver` is checker + :class:`~hil.can.e2e_sm.E2eStateMachine` + the NONEWDATA
  timeout, and decides acceptance: a frame's data is used only when its own status is OK or
  OKSOMELOST *and* the state machine is VALID after taking that status into account.

Hot path: every position, function and keyword set is bound at construction; ``check`` and
``protect`` do one library call, one or two byte operations and a few int compares.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from e2e import p01, p02, p05, p11

from hil.can.e2e_config import SM_DEFAULTS, E2eConfig, E2eProfile, SmConfig
from hil.can.e2e_signal import SignalPosition
from hil.can.e2e_sm import E2eStateMachine, SmState
from hil.can.e2e_status import E2eStatus
from hil.errors import EncodeError

__all__ = [
    "SM_DEFAULTS",
    "E2eChecker",
    "E2eConfig",
    "E2eProfile",
    "E2eProtector",
    "E2eReceiver",
    "E2eStateMachine",
    "E2eStatus",
    "SignalPosition",
    "SmConfig",
    "SmState",
]

# Module constants: an enum attribute lookup costs more than a global on the per-frame path.
_OK, _REPEATED, _OKSOMELOST = E2eStatus.OK, E2eStatus.REPEATED, E2eStatus.OKSOMELOST
_WRONGSEQUENCE, _ERROR, _NONEWDATA = E2eStatus.WRONGSEQUENCE, E2eStatus.ERROR, E2eStatus.NONEWDATA
_VALID = SmState.VALID

_P01_MODES = {
    "both": p01.E2E_P01_DATAID_BOTH,
    "alt": p01.E2E_P01_DATAID_ALT,
    "low": p01.E2E_P01_DATAID_LOW,
    "nibble": p01.E2E_P01_DATAID_NIBBLE,
}
_P11_MODES = {"both": p11.E2E_P11_DATAID_BOTH, "nibble": p11.E2E_P11_DATAID_NIBBLE}


_Call = Callable[[bytearray], Any]


def _library_calls(cfg: E2eConfig) -> tuple[_Call, _Call, _Call] | None:
    """Bind the library for this frame: ``(protect_incrementing, protect_as_is, check)``.

    Keyword arguments cost the C extension ~2 µs per call to parse against ~0.2 µs for a
    positional call, so only the keywords that differ from the library's defaults are passed:
    ``length`` never (the caller checks ``len(data) == length_bytes`` and the default is the
    whole buffer), ``offset`` and ``data_id_mode`` only when not 0 / both, and the incrementing
    protect needs no ``increment_counter`` keyword at all.
    """
    kw: dict[str, Any] = {}
    prot: Callable[..., Any]
    chk: Callable[..., Any]
    key: Any  # int DataID, or the 16-byte P02 DataID list
    if cfg.header_offset_bytes and cfg.profile is not E2eProfile.P02:
        kw["offset"] = cfg.header_offset_bytes
    if cfg.profile is E2eProfile.P01:
        prot, chk, key = p01.e2e_p01_protect, p01.e2e_p01_check, cfg.data_id or 0
        if (mode := _P01_MODES[cfg.data_id_mode or "both"]) != p01.E2E_P01_DATAID_BOTH:
            kw["data_id_mode"] = mode
    elif cfg.profile is E2eProfile.P11:
        prot, chk, key = p11.e2e_p11_protect, p11.e2e_p11_check, cfg.data_id or 0
        if (mode := _P11_MODES[cfg.data_id_mode or "both"]) != p11.E2E_P11_DATAID_BOTH:
            kw["data_id_mode"] = mode
    elif cfg.profile is E2eProfile.P05:
        prot, chk, key = p05.e2e_p05_protect, p05.e2e_p05_check, cfg.data_id or 0
    elif cfg.profile is E2eProfile.P02:
        prot, chk, key = p02.e2e_p02_protect, p02.e2e_p02_check, cfg.data_id_list or bytes(16)
    else:
        return None
    kw_as_is = {**kw, "increment_counter": False}
    if kw:
        return (
            lambda d: prot(d, key, **kw),
            lambda d: prot(d, key, **kw_as_is),
            lambda d: chk(d, key, **kw),
        )
    return (lambda d: prot(d, key)), (lambda d: prot(d, key, **kw_as_is)), (lambda d: chk(d, key))


def _one_byte(pos: SignalPosition) -> tuple[int, int, int]:
    """``(byte, shift, mask)`` when the signal sits inside one byte (the usual counter), else -1s."""
    masks = pos.byte_masks()
    if len(masks) != 1:
        return -1, 0, 0
    ((byte, in_byte),) = masks.items()
    return byte, (in_byte & -in_byte).bit_length() - 1, pos.mask  # shift = lowest set bit


class E2eProtector:
    """Sender side of one frame: counter and CRC, written in place after the layout packed it.

    :param config: the frame's validated :class:`E2eConfig`.
    """

    def __init__(self, config: E2eConfig) -> None:
        self.config = config
        self._name = config.name
        self._length = config.length_bytes
        self._insert = config.counter.insert
        self._modulus = config.counter_modulus
        self._byte, self._shift, mask = _one_byte(config.counter)
        self._keep = 0xFF & ~(mask << self._shift)  # the other bits of the counter's byte
        calls = _library_calls(config)
        self._crc_inc: _Call | None = None if calls is None else calls[0]
        self._crc: _Call | None = None if calls is None else calls[1]
        # P02's library increment turns 15 into 16 (it wraps at 0xF0), so its 15 -> 0 step
        # writes the counter itself; every other step lets the library increment (fast call).
        self._p02 = config.profile is E2eProfile.P02
        self.counter = 0
        """The counter value the next :meth:`protect` writes (the first frame carries 0)."""

    def reset(self) -> None:
        """Restart the counter at 0 (E2E_PxxProtectInit)."""
        self.counter = 0

    def protect(self, data: bytearray) -> None:
        """Write the next counter value, then the CRC (CRC profiles), into ``data`` in place.

        :param data: the packed frame, exactly ``length_bytes`` long and writable (bytearray,
            memoryview or a uint8 array row).
        :raises EncodeError: when the frame length differs from the configuration.
        """
        if len(data) != self._length:
            raise EncodeError(
                f"e2e frame {self._name!r}: cannot protect {len(data)} bytes, "
                f"expected length_bytes = {self._length}"
            )
        counter = self.counter
        self.counter = (counter + 1) % self._modulus
        # With a CRC the library increments the counter in the buffer first: give it one less
        # (except P02's 15 -> 0 step, see __init__).
        increment = self._crc_inc is not None and (counter != 0 or not self._p02)
        value = (counter - 1) % self._modulus if increment else counter
        if self._byte >= 0:
            b = self._byte
            data[b] = (data[b] & self._keep) | (value << self._shift)
        else:
            self._insert(data, value)
        if increment:
            self._crc_inc(data)  # type: ignore[misc]
        elif self._crc is not None:
            self._crc(data)

    def recompute_crc(self, data: bytearray) -> None:
        """Recompute the CRC over ``data`` as it is (counter untouched); nothing for counter_only.

        Used by the bus-fault gateway so that a ``counter_*`` fault with ``recompute_crc`` leaves
        only the counter wrong.

        :param data: a frame of this configuration, ``length_bytes`` long and mutable.
        """
        if self._crc is not None and len(data) == self._length:
            self._crc(data)


class E2eChecker:
    """Receiver side of one frame: CRC (library) and counter supervision, one status per check.

    :param config: the frame's validated :class:`E2eConfig`.
    """

    def __init__(self, config: E2eConfig) -> None:
        self.config = config
        self._length = config.length_bytes
        self._extract = config.counter.extract
        self._byte, self._shift, self._mask = _one_byte(config.counter)
        self._modulus = config.counter_modulus
        self._max_delta = config.max_delta_counter
        calls = _library_calls(config)
        self._crc_ok: _Call | None = None if calls is None else calls[2]
        # P01/P11 checks insist on a writable buffer: bytes are copied here, without allocating.
        self._scratch = bytearray(config.length_bytes)
        self.status_counts: dict[E2eStatus, int] = dict.fromkeys(E2eStatus, 0)
        """Number of checks that returned each status."""
        self.last_counter: int | None = None
        """The reference counter (the last frame that passed CRC and length), None before one."""

    def reset(self) -> None:
        """Forget the reference counter: the next valid frame is OK again (initial handling)."""
        self.last_counter = None

    def check(self, data: bytes | bytearray, *, new_data: bool) -> E2eStatus:
        """Check one frame and return its status; updates the reference counter as documented.

        :param data: the received frame: bytes, bytearray, memoryview or a uint8 array row
            (ignored when ``new_data`` is False).
        :param new_data: False when no frame arrived for this check (gives NONEWDATA).
        """
        if not new_data:
            status = _NONEWDATA
        elif len(data) != self._length:
            status = _ERROR
        else:
            if self._crc_ok is not None:
                buf = data
                if not isinstance(buf, bytearray):
                    self._scratch[:] = memoryview(data)  # bytes, numpy rows, memoryviews
                    buf = self._scratch
                if not self._crc_ok(buf):
                    self.status_counts[_ERROR] += 1
                    return _ERROR
            if self._byte >= 0:  # the counter sits in one byte (the usual case): inline
                counter = (data[self._byte] >> self._shift) & self._mask
            else:
                counter = self._extract(data)
            last = self.last_counter
            self.last_counter = counter
            if last is None:
                status = _OK
            else:
                delta = (counter - last) % self._modulus
                if delta == 1:
                    status = _OK
                elif delta == 0:
                    status = _REPEATED
                elif delta <= self._max_delta:
                    status = _OKSOMELOST
                else:
                    status = _WRONGSEQUENCE
        self.status_counts[status] += 1
        return status


class E2eReceiver:
    """Checker, state machine and NONEWDATA timeout of one received frame; decides acceptance.

    Call :meth:`receive` for every frame of this id and :meth:`poll` once per cycle: when
    ``timeout_s`` is configured, each full ``timeout_s`` without a frame is one NONEWDATA check.

    :param config: the frame's validated :class:`E2eConfig`.
    :param errors_to_sm: True (the library's form): every checked frame feeds the state machine,
        ERROR ones too. False (what the runs use, :mod:`hil.can.e2e_link`): a frame that fails
        its CRC or length is counted and rejected but takes no window slot of its own, and does
        not restart the timeout; a timeout period in which only such frames came feeds one
        ERROR instead of NONEWDATA. A flood of foreign frames on the id then cannot push the
        genuine stream out of VALID, and a wholly corrupt stream still goes INVALID.
    """

    def __init__(self, config: E2eConfig, *, errors_to_sm: bool = True) -> None:
        self.config = config
        self.checker = E2eChecker(config)
        self.sm = E2eStateMachine(config.sm)
        self._timeout_ns = 0 if config.timeout_s is None else round(config.timeout_s * 1e9)
        self._last_ns: int | None = None
        self._errors_to_sm = errors_to_sm
        self._error_pending = False  # errors_to_sm False: an ERROR frame since the last check
        self.accepted = 0
        """Frames whose data was accepted (status OK/OKSOMELOST and state VALID)."""
        self.rejected = 0
        """Frames received but not accepted."""
        self.last_status = E2eStatus.NONEWDATA

    @property
    def valid(self) -> bool:
        """True while the state machine is VALID; otherwise the application uses its fail-safe."""
        return self.sm.state is SmState.VALID

    def reset(self) -> None:
        """Reset checker and state machine (E2E_PxxCheckInit + E2E_SMCheckInit); counts kept."""
        self.checker.reset()
        self.sm.reset()
        self._last_ns = None
        self._error_pending = False

    def receive(self, data: bytes | bytearray, now_ns: int) -> bool:
        """Check a received frame, feed the state machine, return whether to apply its data.

        :param data: the frame bytes.
        :param now_ns: receive time on the run's clock (virtual or wall), for the timeout.
        """
        status = self.checker.check(data, new_data=True)
        self.last_status = status
        if status is _ERROR and not self._errors_to_sm:
            self._error_pending = True
            self.rejected += 1
            return False
        self._last_ns = now_ns
        self._error_pending = False
        state = self.sm.update(status)
        ok = state is _VALID and (status is _OK or status is _OKSOMELOST)
        if ok:
            self.accepted += 1
        else:
            self.rejected += 1
        return ok

    def poll(self, now_ns: int) -> int:
        """Feed one NONEWDATA check per elapsed ``timeout_s`` without a frame; return how many.

        The first call only starts the timer. After a gap longer than ``window_size`` timeouts
        the surplus NONEWDATA checks are not fed (they could not change the window any more).

        :param now_ns: the current time on the run's clock.
        """
        if self._timeout_ns == 0:
            return 0
        if self._last_ns is None:
            self._last_ns = now_ns
            return 0
        fed = 0
        while now_ns - self._last_ns >= self._timeout_ns:
            if fed > self.sm.config.window_size:
                self._last_ns = now_ns
                break
            self._last_ns += self._timeout_ns
            if self._error_pending:  # only failing frames in this period: one ERROR check
                self._error_pending = False
                self.last_status = _ERROR
            else:
                self.last_status = self.checker.check(b"", new_data=False)
            self.sm.update(self.last_status)
            fed += 1
        return fed

    def summary(self) -> dict[str, Any]:
        """Plain counts for the deadline report: protection, statuses, states, transitions."""
        return {
            "frame": self.config.name,
            "protection": self.config.protection,
            "state": self.sm.state.name,
            "accepted": self.accepted,
            "rejected": self.rejected,
            "status_counts": {s.name: n for s, n in self.checker.status_counts.items()},
            "state_updates": {s.name: n for s, n in self.sm.state_updates.items()},
            "transitions": {f"{a.name}->{b.name}": n for (a, b), n in sorted(self.sm.transitions.items())},
        }
