"""The per-frame Python codec of a few signals of one frame, in engineering units.

:class:`ScaledCodec` is what the reference ECU decodes its sensor frames and encodes its command
with, every step. It works on the whole payload as one Python ``int``: an Intel signal is a
contiguous run of bits of ``int.from_bytes(data, "little")`` and a Motorola signal one of
``int.from_bytes(data, "big")`` (see :mod:`hil.can.layout`), so each signal costs one shift and
one mask. A codec of Intel integer signals only (the shipped DBC) takes a loop specialised for
that case, as fast as a hand-written packer. :func:`base_payload` gives the bytes of the signals
a codec does not touch, at their start values. :class:`PagedCodec` decodes a multiplexed frame by
its selector, with one :class:`ScaledCodec` per page.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableSequence, Sequence

import numpy as np
import numpy.typing as npt

from hil.can.layout import FrameLayout, SignalLayout


class ScaledCodec:
    """Decode/encode a few named signals of one frame to/from a list of floats, per frame.

    Decoding computes ``raw * scale + offset`` and encoding ``round((value - offset) / scale)``
    (the unit conversion folded in), as cantools' linear conversions do: bytes and values are
    identical (the tests compare them). An all-Intel integer codec reads one little-endian integer
    only; a codec with Motorola signals reads the big-endian one as well. Float signals go through
    :meth:`SignalLayout.from_raw` (slower, still no cantools).

    :raises KeyError: for a signal the frame does not have.
    """

    def __init__(
        self,
        layout: FrameLayout,
        names: Sequence[str],
        positions: Sequence[int] | None = None,
        gains: Sequence[tuple[float, float]] | None = None,
    ) -> None:
        self.layout = layout
        self.length = layout.length
        where = list(range(len(names))) if positions is None else list(positions)
        conv = list(gains) if gains is not None else [(1.0, 0.0)] * len(names)
        if not len(where) == len(names) == len(conv):
            raise ValueError(f"ScaledCodec: {len(names)} names, {len(where)} positions, "
                             f"{len(conv)} gains")
        slots = []
        self.signals: tuple[SignalLayout, ...] = tuple(layout.signal(n) for n in names)
        for sig, pos, (gain, bias) in zip(self.signals, where, conv, strict=True):
            sign_bit = 1 << (sig.length - 1) if sig.is_signed and not sig.is_float else 0
            scale = sig.scale * gain
            offset = sig.offset * gain + bias
            slots.append((sig.big_endian, sig.shift, sig.mask, sign_bit, scale, offset, pos))
        self._slots = tuple(slots)
        self._le_slots = tuple(s[1:] for s in slots)
        self._float = any(s.is_float for s in self.signals)
        self._any_be = any(s.big_endian for s in self.signals)
        self._gains = tuple(conv)

    def decode_into(
        self, data: bytes | bytearray, out: MutableSequence[float] | npt.NDArray[np.float64]
    ) -> bool:
        """Write the values into ``out`` at their positions; False (nothing written) if the frame
        is shorter than the message."""
        if len(data) < self.length:
            return False
        if not self._any_be and not self._float:  # the common case: one integer, Intel only
            raw = int.from_bytes(data[: self.length], "little")
            for shift, mask, sign_bit, scale, offset, position in self._le_slots:
                value = (raw >> shift) & mask
                if sign_bit and value & sign_bit:
                    value -= sign_bit << 1
                out[position] = value * scale + offset
            return True
        le = int.from_bytes(data[: self.length], "little")
        be = int.from_bytes(data[: self.length], "big") if self._any_be else 0
        for i, (big, shift, mask, sign_bit, scale, offset, position) in enumerate(self._slots):
            value = ((be if big else le) >> shift) & mask
            sig = self.signals[i]
            if sig.is_float:
                gain, bias = self._gains[i]
                out[position] = sig.from_raw(value) * gain + bias
                continue
            if sign_bit and value & sign_bit:
                value -= sign_bit << 1
            out[position] = value * scale + offset
        return True

    def encode(self, values: Sequence[float], base: int = 0) -> bytearray:
        """Pack ``values`` (one per signal, caller's units) into the frame's bytes.

        :param base: the payload of every other signal, as a little-endian integer (their start
            values: :func:`base_payload`).

        The caller keeps the values inside the signals' ranges; an out-of-range raw value is
        wrapped by the mask (as cantools with ``strict=False`` would overflow).
        """
        if not self._any_be and not self._float:  # the common case: one integer, Intel only
            raw = base
            for shift, mask, _sign, scale, offset, position in self._le_slots:
                raw |= (round((values[position] - offset) / scale) & mask) << shift
            return bytearray(raw.to_bytes(self.length, "little"))
        le = base
        be = 0
        for i, (big, shift, mask, _sign, scale, offset, position) in enumerate(self._slots):
            sig = self.signals[i]
            if sig.is_float:
                gain, bias = self._gains[i]
                raw = sig.to_raw((values[position] - bias) / gain)
            else:
                raw = round((values[position] - offset) / scale)
            if big:
                be |= (raw & mask) << shift
            else:
                le |= (raw & mask) << shift
        n = self.length
        if be:
            le |= int.from_bytes(be.to_bytes(n, "big"), "little")
        return bytearray(le.to_bytes(n, "little"))


class PagedCodec:
    """Decode a multiplexed frame by its selector: one :class:`ScaledCodec` per page.

    :param layout: the frame (it must have a selector).
    :param pages: selector value -> the codec of that page's signals, in the order that numbers
        the pages (:meth:`decode_into` returns 1 + that position).
    :raises ValueError: for a frame without a multiplexer selector.
    """

    def __init__(self, layout: FrameLayout, pages: Mapping[int, ScaledCodec]) -> None:
        if layout.selector is None:
            raise ValueError(f"message {layout.label} is not multiplexed")
        sel = layout.selector
        self.layout = layout
        self.length = layout.length
        self._sel = (sel.big_endian, sel.shift, sel.mask)
        #: selector value -> (1 + page position, codec)
        self._pages = {value: (i + 1, codec) for i, (value, codec) in enumerate(pages.items())}

    def page_of(self, data: bytes | bytearray) -> int:
        """The selector's raw value in ``data`` (-1 when the frame is too short)."""
        if len(data) < self.length:
            return -1
        big, shift, mask = self._sel
        return (int.from_bytes(data[: self.length], "big" if big else "little") >> shift) & mask

    def decode_into(
        self, data: bytes | bytearray, out: MutableSequence[float] | npt.NDArray[np.float64]
    ) -> int:
        """Decode the page ``data`` carries into ``out``.

        :returns: 1 + the page's position (truthy, as :meth:`ScaledCodec.decode_into`'s True is
            1 + position 0), or 0 when nothing was decoded: a short frame or a page the DBC does
            not define.
        """
        entry = self._pages.get(self.page_of(data))
        if entry is None or not entry[1].decode_into(data, out):
            return 0
        return entry[0]


def base_payload(layout: FrameLayout, exclude: Sequence[str]) -> int:
    """The payload (little-endian integer) of every signal but ``exclude`` at its start value:
    what a frame carries where the signal map names nothing."""
    raws = {s.name: s.initial_raw for s in layout.signals if s.name not in exclude}
    if layout.selector is not None and layout.selector.name in raws:
        sel = raws[layout.selector.name]
        raws = {k: v for k, v in raws.items()
                if layout.by_name[k].mux_ids is None or sel in (layout.by_name[k].mux_ids or ())}
    return int.from_bytes(layout.encode_raw(raws), "little")
