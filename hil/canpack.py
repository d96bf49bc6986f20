"""Fast little-endian frame packing, built once from the cantools model, for both nodes.

``cantools`` encodes or decodes one of our frames in 2-5 us (it builds dicts and runs bitstruct).
The HIL target packs its sensor frames and unpacks the ECU's command in every 0.5 ms tick, and the
ECU packs and unpacks five signals per frame every step, so :class:`FramePacker` precomputes, per
signal, the bit shift, mask and
the cantools conversion, and then works on one Python ``int`` (``int.from_bytes`` /
``int.to_bytes``). Decoding applies ``raw * scale + offset`` and encoding
``round((value - offset)/scale)``, as cantools' linear conversions do, so the bytes and values are
identical (the tests compare them). Only little-endian integer signals are supported; a DBC
with other layouts is rejected with a :class:`hil.errors.DbcError` naming the signal.
"""

from __future__ import annotations

from collections.abc import MutableSequence, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from cantools.database.can import Message

from hil.errors import DbcError


class _Slot(NamedTuple):
    shift: int
    mask: int
    sign_bit: int  # 0 for unsigned signals
    scale: float
    offset: float
    position: int  # index in the caller's value list


class FramePacker:
    """Decode/encode the named signals of one message to/from a list of floats.

    :param message: the cantools message.
    :param names: the signals handled.
    :param indices: where each signal's value sits in the caller's value list (default: the
        position of its name in ``names``).
    :raises DbcError: when a signal is missing, big-endian or floating point.
    """

    def __init__(
        self, message: Message, names: Sequence[str], indices: Sequence[int] | None = None
    ) -> None:
        self.message = message
        self.length = message.length
        by_name = {s.name: s for s in message.signals}
        slots = []
        where = list(range(len(names))) if indices is None else list(indices)
        if len(where) != len(names):
            raise ValueError(f"FramePacker: {len(names)} names but {len(where)} indices")
        for index, name in zip(where, names, strict=True):
            sig = by_name.get(name)
            if sig is None:
                raise DbcError(f"message {message.name!r} of the DBC lacks the signal {name!r}")
            if sig.byte_order != "little_endian" or sig.is_float:
                raise DbcError(
                    f"signal {name!r} of message {message.name!r}: the ECU's packer expects a "
                    f"little-endian integer signal, got {sig.byte_order}"
                    f"{' float' if sig.is_float else ''}"
                )
            sign_bit = 1 << (sig.length - 1) if sig.is_signed else 0
            slots.append(_Slot(sig.start, (1 << sig.length) - 1, sign_bit, sig.scale,
                               sig.offset, index))
        self._slots = tuple(slots)

    def decode_into(
        self, data: bytes | bytearray, out: MutableSequence[float] | npt.NDArray[np.float64]
    ) -> bool:
        """Write the scaled values into ``out`` at their indices; False (nothing written) if the
        frame is shorter than the message."""
        if len(data) < self.length:
            return False
        raw = int.from_bytes(data[: self.length], "little")
        for shift, mask, sign_bit, scale, offset, position in self._slots:
            value = (raw >> shift) & mask
            if sign_bit and value & sign_bit:
                value -= sign_bit << 1
            out[position] = value * scale + offset
        return True

    def encode(self, values: Sequence[float]) -> bytearray:
        """Pack ``values`` (one per signal, in engineering units) into the frame's bytes.

        ``raw = round((value - offset)/scale)`` as cantools' conversions compute it (its integer
        conversions divide exactly when they can; the rounded result is the same integer). The
        caller keeps the values inside the signals' ranges; an out-of-range raw value is wrapped
        by the mask (as ``cantools`` with ``strict=False`` would overflow).
        """
        raw = 0
        for shift, mask, _sign, scale, offset, position in self._slots:
            raw |= (round((values[position] - offset) / scale) & mask) << shift
        return bytearray(raw.to_bytes(self.length, "little"))

    def encode_raw_into(self, raws: Sequence[int], out: bytearray) -> None:
        """Pack raw (unscaled) integer values into ``out`` in place (the HIL's ADC counts).

        The caller keeps each raw value within its signal's bit length (larger ones wrap).
        """
        raw = 0
        for shift, mask, _sign, _scale, _offset, position in self._slots:
            raw |= (raws[position] & mask) << shift
        out[:] = raw.to_bytes(self.length, "little")
