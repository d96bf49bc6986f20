"""Loading a DBC, once, for the target, the reference ECU and the scripts alike.

:func:`load_dbc` parses the file with cantools (``strict``: overlapping signals and signals that
do not fit their frame are rejected there), compiles one :class:`~hil.can.layout.FrameLayout` per
message and checks what holds for any DBC, whatever the signal map makes of it:

- every signal can carry its own DBC range (``[minimum, maximum]`` within what its bits, factor
  and offset represent);
- no message is sent by two nodes that the map later splits into HIL and ECU (checked by
  :func:`hil.can.signal_map.resolve`, which knows the nodes).

What depends on the signal map (a missing signal, a wrong unit, a missing period, a frame sent
by both HIL and ECU) is checked by :func:`hil.can.signal_map.resolve`. Every error is a
:class:`hil.errors.DbcError` that names the file, the frame and the signal, and says what is
wrong with the value found and the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cantools
from cantools.database.can import Database

from hil.can.layout import FrameLayout, SignalLayout
from hil.errors import DbcError

#: relative tolerance of range checks (DBC files carry about 14 significant digits)
REL_TOL = 1e-6


@dataclass(frozen=True)
class Dbc:
    """A loaded DBC: the cantools database (for tests and tools) and one layout per frame."""

    path: Path
    db: Database
    frames: tuple[FrameLayout, ...]
    by_name: dict[str, FrameLayout] = field(repr=False)
    by_id: dict[tuple[int, bool], FrameLayout] = field(repr=False)

    @property
    def nodes(self) -> tuple[str, ...]:
        """The node names of ``BU_``."""
        return tuple(n.name for n in self.db.nodes)

    def frame(self, name: str, key: str = "") -> FrameLayout:
        """The frame ``name``.

        :param key: the signal-map key that names it (for the error message).
        :raises DbcError: naming the file and the frames it has.
        """
        try:
            return self.by_name[name]
        except KeyError:
            have = ", ".join(self.by_name)
            used = f" (signal map key {key})" if key else ""
            raise DbcError(f'{self.path}: no message "{name}"{used}; the DBC has {have}') from None

    def signal(self, frame_name: str, signal_name: str, key: str = "") -> SignalLayout:
        """The signal ``frame_name.signal_name``.

        :raises DbcError: naming the file, the frame, the signal and the signals it has.
        """
        frame = self.frame(frame_name, key)
        sig = frame.by_name.get(signal_name)
        if sig is None:
            used = f" (signal map key {key})" if key else ""
            raise DbcError(
                f'{self.path}: message {frame.label} has no signal "{signal_name}"{used}; it has '
                f"{', '.join(frame.by_name) or 'none'}"
            )
        return sig

    def get_message_by_name(self, name: str) -> object:
        """cantools' message ``name`` (tests and tools compare our bytes with cantools')."""
        return self.db.get_message_by_name(name)


def check_range(path: Path | str, frame: FrameLayout, sig: SignalLayout) -> None:
    """The signal's bits, factor and offset cover its DBC ``[minimum, maximum]``.

    :raises DbcError: naming the file, frame, signal, its bits and the range it cannot carry.
    """
    if sig.is_float or (sig.minimum is None and sig.maximum is None):
        return
    ends = (sig.raw_min * sig.scale + sig.offset, sig.raw_max * sig.scale + sig.offset)
    lo_can, hi_can = min(ends), max(ends)
    tol = REL_TOL * max(abs(sig.scale), abs(lo_can), abs(hi_can))
    lo = sig.minimum if sig.minimum is not None else lo_can
    hi = sig.maximum if sig.maximum is not None else hi_can
    if lo < lo_can - tol or hi > hi_can + tol:
        kind = "signed" if sig.is_signed else "unsigned"
        raise DbcError(
            f'{path}: signal "{sig.name}" of message {frame.label} is too narrow for its range '
            f"[{lo:g}|{hi:g}]: {sig.length} {kind} bits with factor {sig.scale:g} and offset "
            f"{sig.offset:g} carry [{lo_can:g}|{hi_can:g}]"
        )


#: loaded DBCs of this process by (resolved path, mtime ns, size): a sweep or a test session
#: runs hundreds of short runs on one file, and cantools' parser takes ~15 ms a load
_LOADED: dict[tuple[str, int, int], Dbc] = {}
_MAX_LOADED = 16


def load_dbc(path: str | Path | None = None) -> Dbc:
    """Load a DBC once and compile its frame layouts (default: the shipped ``hil_engine.dbc``).

    A file loaded before and unchanged since (same modification time and size) is not parsed
    again: the same :class:`Dbc` is returned (treat it as read-only).

    :raises DbcError: when the file cannot be read or parsed (cantools' message, with the file),
        or a signal cannot carry its own range.
    """
    if path is None:
        from hil.resources import default_dbc_path

        path = default_dbc_path()
    dbc_path = Path(path)
    try:
        st = dbc_path.stat()
    except OSError as err:
        raise DbcError(f"{dbc_path}: cannot load the DBC: {err}") from err
    key = (str(dbc_path.resolve()), st.st_mtime_ns, st.st_size)
    hit = _LOADED.get(key)
    if hit is not None and hit.path == dbc_path:
        return hit
    dbc = _parse(dbc_path)
    if len(_LOADED) >= _MAX_LOADED:
        _LOADED.pop(next(iter(_LOADED)))
    _LOADED[key] = dbc
    return dbc


def _parse(dbc_path: Path) -> Dbc:
    """Parse and check ``dbc_path`` (see :func:`load_dbc`)."""
    try:
        db = cantools.database.load_file(str(dbc_path), database_format="dbc", strict=True)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError,
            cantools.database.errors.Error) as err:
        # cantools wraps the DBC parser's own error: show that one
        inner = getattr(err, "e_dbc", None) or err
        raise DbcError(f"{dbc_path}: cannot load the DBC: {inner}") from err
    if not isinstance(db, Database):
        raise DbcError(f"{dbc_path}: not a CAN database")
    frames = tuple(FrameLayout(m) for m in db.messages)
    for frame in frames:
        if frame.length > 64:
            raise DbcError(f"{dbc_path}: message {frame.label} has {frame.length} bytes; CAN FD "
                           "carries at most 64")
        for sig in frame.signals:
            check_range(dbc_path, frame, sig)
            if not math.isfinite(sig.scale) or sig.scale == 0:
                raise DbcError(f'{dbc_path}: signal "{sig.name}" of message {frame.label} has '
                               f"factor {sig.scale}")
    by_id: dict[tuple[int, bool], FrameLayout] = {}
    for frame in frames:
        key = (frame.frame_id, frame.is_extended)
        if key in by_id:
            raise DbcError(f"{dbc_path}: messages {by_id[key].label} and {frame.label} share "
                           "one id")
        by_id[key] = frame
    return Dbc(dbc_path, db, frames, {f.name: f for f in frames}, by_id)
