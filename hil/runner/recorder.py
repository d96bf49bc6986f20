"""The signal log: named columns in a preallocated array, written as CSV (and MDF4 with the extra).

The column order starts with the contract of docs/architecture.md section 3, so every log can be read by the
same tools; the remaining engine variables, the measured sensor values and the ECU's commands follow.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.engine.layout import Y_NAMES

#: the columns every log starts with (docs/architecture.md section 3), in this order
CONTRACT_COLUMNS: tuple[str, ...] = (
    "time_s",
    "throttle_deg",
    "speed_rad_s",
    "map_kpa",
    "pexh_kpa",
    "mdot_throt_kg_s",
    "mdot_ai_kg_s",
    "mdot_ao_kg_s",
    "mdot_egri_kg_s",
    "mdot_fi_kg_s",
    "mdot_fo_kg_s",
    "af_port",
    "torque_ind_nm",
    "torque_fp_nm",
    "spark_adv_deg",
    "ego_v",
)


def log_columns(extra: Sequence[str] = ()) -> tuple[str, ...]:
    """Contract columns, then the other plant outputs, then ``extra`` (sensors, commands)."""
    rest = tuple(n for n in Y_NAMES if n not in CONTRACT_COLUMNS)
    return CONTRACT_COLUMNS + rest + tuple(n for n in extra if n not in CONTRACT_COLUMNS)


@dataclass
class SimResult:
    """A finished run: the log as a 2-D array with named columns, plus events and figures."""

    columns: tuple[str, ...]
    data: np.ndarray
    events: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    #: the same events with their times: ``{"t_s", "step", "kind", "text"}`` (``events`` is the text)
    event_records: list[dict[str, Any]] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            known = ", ".join(self.columns)
            raise KeyError(f"no column {name!r} in the log (columns: {known})") from None

    def as_dict(self) -> dict[str, np.ndarray]:
        """The log as a mapping of column name to 1-D array."""
        return {name: self.data[:, i] for i, name in enumerate(self.columns)}

    def summary_text(self) -> str:
        """A short human summary: speeds, MAP, A/F extremes, misfire time, events, speed of the run."""
        t = self["time_s"]
        if t.size == 0:
            return "empty run"
        n_rpm = self["speed_rad_s"] * 30.0 / np.pi
        af = self["af_port"]
        finite_af = af[np.isfinite(af)]
        dt_rec = float(t[1] - t[0]) if t.size > 1 else 0.0
        misfire_ms = float(np.sum(self["misfire"] > 0.5) * dt_rec * 1e3) if "misfire" in self.columns else 0.0
        i_max = int(np.argmax(n_rpm))
        lines = [
            f"simulated {t[-1]:.3f} s ({self.info.get('mode', 'plant')}), "
            f"{self.info.get('realtime_factor', float('nan')):.0f}x faster than real time",
            f"engine speed: start {n_rpm[0]:.0f} rpm, max {n_rpm[i_max]:.0f} rpm at {t[i_max]:.3f} s, "
            f"end {n_rpm[-1]:.0f} rpm",
            f"MAP: {self['map_kpa'].min():.1f}-{self['map_kpa'].max():.1f} kPa; "
            f"exhaust {self['pexh_kpa'].min():.1f}-{self['pexh_kpa'].max():.1f} kPa; "
            f"port air peak {self['mdot_ao_kg_s'].max():.4f} kg/s",
        ]
        if finite_af.size:
            lines.append(
                f"port A/F: {finite_af.min():.1f} (rich) to {finite_af.max():.1f} (lean); "
                f"misfire {misfire_ms:.1f} ms"
            )
        # what the signal map leaves to the open-loop configuration (lockstep runs)
        lines.extend(f"can: {line}" for line in self.info.get("signal_map", {}).get("summary", ()))
        lines.extend(self.events)
        return "\n".join(lines)


def write_log(result: SimResult, path: str | Path) -> None:
    """Write the log: ``.csv`` always works; ``.mf4``/``.mdf`` needs the ``mdf`` extra (asammdf).

    CSV numbers are written with 10 significant digits, so the same run gives the same bytes.
    """
    path = Path(path)
    if path.suffix.lower() in (".mf4", ".mdf"):
        _write_mdf(result, path)
        return
    header = ",".join(result.columns)
    np.savetxt(path, result.data, delimiter=",", header=header, comments="", fmt="%.10g")


def _write_mdf(result: SimResult, path: Path) -> None:
    try:
        from asammdf import MDF, Signal
    except ImportError as err:  # pragma: no cover - depends on the optional extra
        raise ImportError("MDF4 logs need the mdf extra: pip install 'hil[mdf]'") from err
    t = result["time_s"]
    signals = [Signal(result[n], t, name=n) for n in result.columns if n != "time_s"]
    mdf = MDF(version="4.10")
    mdf.append(signals, comment="hil signal log")
    mdf.save(path, overwrite=True)
