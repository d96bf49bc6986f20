"""The diagnostic trouble codes of the HIL <-> ECU contract and their SAE J2012 16-bit numbers.

Both sides need them: the reference ECU sets the codes (:mod:`hil.ecu.diagnosis`) and sends the
first ones on ``ECU_Diag``; the HIL decodes that frame into one ``dtc_<code>`` log column per code
(:mod:`hil.io.diag_rx`). The list is therefore part of the CAN contract, next to the DBC.
"""

from __future__ import annotations

from collections.abc import Container, Mapping
from typing import Any, Final

#: the ``diagnosis`` quantities of the signal map (raw values, no unit): what ``ECU_Diag`` carries
DIAGNOSIS: Final[dict[str, str]] = {
    "dtc_count": "",  # active codes
    "mil": "",  # malfunction indicator lamp, 0/1
    "limp_home": "",  # any substitute value in use, 0/1
    "dtc_1": "",  # the first active codes (in the order they were set) as J2012 numbers, 0 = none
    "dtc_2": "",
    "dtc_3": "",
}
#: the map's slots for codes, in order
DTC_SLOTS: Final = ("dtc_1", "dtc_2", "dtc_3")
#: the signal-map sections of the shipped ``ECU_Diag`` frame (``dbc/hil_engine.dbc``)
DEFAULT_DIAGNOSIS_MAP: Final[dict[str, Any]] = {
    "diagnosis": {"dtc_count": "ECU_Diag.DtcCount", "mil": "ECU_Diag.Mil",
                  "limp_home": "ECU_Diag.LimpHome", "dtc_1": "ECU_Diag.Dtc1",
                  "dtc_2": "ECU_Diag.Dtc2", "dtc_3": "ECU_Diag.Dtc3"},
    "frames": {"ECU_Diag": {"alive_counter": "DiagCounter"}},
}


def with_default_diagnosis(signal_map: Mapping[str, Any], frames: Container[str]
                           ) -> dict[str, Any]:
    """``signal_map`` plus :data:`DEFAULT_DIAGNOSIS_MAP` when ``frames`` (the DBC's frame names)
    has ``ECU_Diag`` and the map no ``diagnosis`` section; else a plain copy. So the shipped map
    fits the shipped DBC and every copy of it without the frame (an E2E variant, a user's DBC).

    :param signal_map: a signal map (``hil.can.signal_map.DEFAULT_MAP``).
    :param frames: the frame names of the DBC it will be resolved against.
    """
    out = dict(signal_map)
    if "ECU_Diag" in frames and not out.get("diagnosis"):
        out["diagnosis"] = DEFAULT_DIAGNOSIS_MAP["diagnosis"]
        out["frames"] = {**(out.get("frames") or {}), **DEFAULT_DIAGNOSIS_MAP["frames"]}
    return out

#: (code, meaning) in log-column order; the log carries ``dtc_<code>`` per entry
DTCS: Final = (
    ("P0101", "MAF circuit range/performance (MAF vs speed-density)"),
    ("P0102", "MAF circuit low"),
    ("P0103", "MAF circuit high"),
    ("P0107", "MAP circuit low"),
    ("P0108", "MAP circuit high"),
    ("P0112", "intake air temperature circuit low (reads hot)"),
    ("P0113", "intake air temperature circuit high (reads cold)"),
    ("P0117", "coolant temperature circuit low (reads hot)"),
    ("P0118", "coolant temperature circuit high (reads cold)"),
    ("P0122", "throttle position circuit low"),
    ("P0123", "throttle position circuit high"),
    ("P0131", "O2 sensor circuit low voltage (bank 1 sensor 1)"),
    ("P0132", "O2 sensor circuit high voltage (bank 1 sensor 1)"),
    ("P0072", "ambient air temperature circuit low (reads hot)"),
    ("P0073", "ambient air temperature circuit high (reads cold)"),
    ("P2228", "barometric pressure circuit low"),
    ("P2229", "barometric pressure circuit high"),
    ("P0335", "crankshaft position sensor A circuit (no speed signal while running)"),
    ("P0336", "crankshaft position sensor A range/performance (erratic speed)"),
    ("U1100", "lost communication with the HIL sensor frame HIL_Engine1"),
    ("U1101", "lost communication with the HIL sensor frame HIL_Engine2"),
    ("U1400", "invalid data received in HIL_Engine1 (E2E check failed)"),
    ("U1401", "invalid data received in HIL_Engine2 (E2E check failed)"),
)
DTC_CODES: Final = tuple(c for c, _ in DTCS)
#: the log column of each code, in :data:`DTC_CODES` order
DTC_COLUMNS: Final = tuple(f"dtc_{c}" for c in DTC_CODES)
_LETTERS: Final = {"P": 0, "C": 1, "B": 2, "U": 3}


def dtc_number(code: str) -> int:
    """The 16-bit DTC number of SAE J2012 / ISO 15031-6: bits 15-14 the letter (P 00, C 01, B 10,
    U 11), bits 13-12 the first digit (0-3), then three hex digits of 4 bits each.
    ``dtc_number("P0107") == 0x0107``, ``dtc_number("U1100") == 0xD100``.

    :raises ValueError: not a letter P/C/B/U, a digit 0-3 and three hex digits.
    """
    if (len(code) != 5 or code[0] not in _LETTERS or code[1] not in "0123"
            or any(ch not in "0123456789ABCDEF" for ch in code[2:])):
        raise ValueError(f"DTC {code!r}: expected P/C/B/U, a digit 0-3 and three hex digits")
    return _LETTERS[code[0]] << 14 | int(code[1]) << 12 | int(code[2:], 16)


def dtc_code(number: int) -> str:
    """The inverse of :func:`dtc_number`: ``0x0107 -> "P0107"``."""
    letter = "PCBU"[number >> 14 & 3]
    return f"{letter}{number >> 12 & 3}{number & 0xFFF:03X}"
