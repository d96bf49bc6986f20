"""The sensor output: which frames are due, the ADC sample, the encode, and the ``meas_*`` columns.

:class:`SensorOutput` owns the transmit schedule (:class:`~hil.io.tx.SensorTransmitter`, the
DBC periods), samples the ADC of the :class:`~hil.io.sensors.SensorModel` once per tick that
sends a sensor frame (raw counts, with the seeded noise), encodes each due frame through the
codec, and keeps the ``meas_*`` log columns: what the ECU will decode from the frames sent, so a
log shows the quantised values next to the true ones. The status frame (tick count, overruns,
fail-safe, stall, rejections) is encoded from a callback of the caller's state.

The EGO column says what was sent: ``meas_ego_v`` for the narrowband voltage, ``meas_ego_lambda``
or ``meas_ego_afr`` when the map sends a wideband EGO (:attr:`SensorOutput.meas_columns`); the
wideband sensor's state is the log column ``sens_ego_wb_lambda``, logged only then
(:attr:`SensorOutput.sensor_columns`). A multiplexed frame updates the columns of the page it sent.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

import can
import numpy as np

from hil.can.e2e_link import E2eLink
from hil.io import sensor_kernel as sk
from hil.io.codec import Codec
from hil.io.faults import IoFaultInjector
from hil.io.sensors import SensorModel
from hil.io.tx import SensorTransmitter

#: names of the sensor-state columns in the log (``ego_v`` is the contract's EGO voltage)
SENSOR_COLUMNS: Final = (
    "sens_map_kpa",
    "sens_baro_kpa",
    "sens_maf_kg_s",
    "sens_tman_k",
    "sens_tcool_k",
    "sens_tamb_k",
    "sens_ego_lambda",
    "ego_v",
    "sens_speed_rpm",
    "sens_throttle_deg",
    "sens_crank_deg",
    "sens_time_s",
    "sens_event_time_s",
    "sens_map_v",
    "sens_baro_v",
    "sens_maf_v",
    "sens_tps_v",
    "sens_ego_wb_lambda",
)
assert len(SENSOR_COLUMNS) == sk.N_S and SENSOR_COLUMNS[sk.S_EGO_V] == "ego_v"
assert SENSOR_COLUMNS[sk.S_EGO_WB_LAMBDA] == "sens_ego_wb_lambda"
#: the sensor-state columns a narrowband run logs (the wideband state is left out)
NARROWBAND_SENSOR_COLUMNS: Final = tuple(c for c in SENSOR_COLUMNS if c != "sens_ego_wb_lambda")

#: the measured values as the ECU decodes them, one per ``hil.io.sensor_kernel.M_*`` index (the
#: EGO column of a narrowband map; see :attr:`SensorOutput.meas_columns`)
MEAS_COLUMNS: Final = ("meas_map_kpa", "meas_maf_g_s", "meas_speed_rpm", "meas_tps_deg", "meas_ego_v")
assert len(MEAS_COLUMNS) == sk.N_M

#: ``(fail_safe, stalled, rejected frames)`` for the status frame, asked when it is due
StatusSource = Callable[[], tuple[bool, bool, int]]


class SensorOutput:
    """Sensor frames out: schedule, ADC, encode, ``meas_*`` columns.

    :param codec: the codec of the DBC in use.
    :param sensors: the sensor model (state, ADC, noise).
    :param columns: float64[len(MEAS_COLUMNS)] (a view into the record's extra columns).
    :param status: gives the status frame's flags and counts when it is due.
    """

    def __init__(
        self, codec: Codec, sensors: SensorModel, columns: np.ndarray, status: StatusSource
    ) -> None:
        self.codec = codec
        self.sensors = sensors
        self.columns = columns
        self._status = status
        self.transmitter = SensorTransmitter(codec)
        quantity, factor, offset, raw_range = codec.ego
        sensors.configure_ego(quantity, factor, offset, raw_range)
        wideband = quantity != "ego_v"
        #: the ``meas_*`` column names, M_* order: the EGO column names what the map sends
        self.meas_columns: tuple[str, ...] = (*MEAS_COLUMNS[:-1], f"meas_{quantity}")
        #: the sensor-state columns of the log (the wideband sensor's only when it is sent)
        self.sensor_columns: tuple[str, ...] = (SENSOR_COLUMNS if wideband
                                                else NARROWBAND_SENSOR_COLUMNS)
        self._counts = np.zeros(sk.N_C, dtype=np.int64)
        self._msgs: list[can.Message] = []
        self._n_sensor = len(codec.sensor_frames)
        #: per sensor frame and page: the M_* indices of the measured values it carries (the
        #: meas column of each is the same index)
        self._frame_meas: list[tuple[tuple[int, ...], ...]] = [
            tuple(tuple(sk.MEASURED_OF_COUNT[c] for c in counts if c in sk.MEASURED_OF_COUNT)
                  for counts in f.page_counts)
            for f in codec.sensor_frames
        ]
        #: the sensor state at a step inside a fused run (filled by the fused loop, lockstep)
        self.snap = np.zeros(sk.N_S)
        #: the run's fault injector when it holds sensor faults: the ADC samples the faulted
        #: state it returns (None: the state itself, no cost)
        self.faults: IoFaultInjector | None = None
        #: the HIL side's E2E link: protects each frame sent after the encode (None: no E2E)
        self.e2e: E2eLink | None = None

    def reset(self) -> None:
        """A fresh schedule and counts (after a warm-up)."""
        self.transmitter = SensorTransmitter(self.codec)

    def encode_due(
        self, now_ns: int, tick: int, overruns: int, *, snapshot: bool = False, t_s: float = 0.0
    ) -> list[can.Message]:
        """Sample the ADC once and encode every frame due at ``now_ns`` (sensor frames, status).

        :param now_ns: the caller's clock, ns.
        :param tick: the tick count for the status frame.
        :param overruns: the overrun count for the status frame.
        :param snapshot: sample :attr:`snap` (the state of ``now_ns``, kept by the fused loop)
            instead of the current sensor state.
        :param t_s: the sample's model time, s (the sensor faults are judged at it).
        :returns: the encoded (preallocated) messages, in a list reused by the next call.
        """
        out = self._msgs
        out.clear()
        due = self.transmitter.due(now_ns)
        if not due:
            return out
        sampled = False
        for i in due:
            if i < self._n_sensor:
                if not sampled:
                    state = self.snap if snapshot else None
                    if self.faults is not None:
                        state = self.faults.apply_sensors(
                            t_s, self.sensors.state if state is None else state)
                    self.sensors.sample(self._counts, state)
                    sampled = True
                measured, cols = self.sensors.measured, self.columns
                for m in self._frame_meas[i][self.codec.sensor_frames[i].page]:
                    cols[m] = measured[m]
                out.append(self.codec.encode_sensor_frame(i, self._counts))
            else:
                fail_safe, stalled, rejected = self._status()
                out.append(self.codec.encode_status(tick, overruns, fail_safe, stalled, rejected))
        if self.e2e is not None:  # counter and CRC over the packed frame (AUTOSAR E2E)
            for msg in out:
                self.e2e.protect(msg.arbitration_id, msg.is_extended_id, msg.data)
        return out

    def send(self, bus: can.BusABC, msgs: list[can.Message]) -> int:
        """Send encoded frames; errors are counted per frame, never raised.

        :returns: the number of frames sent.
        """
        sent = 0
        for msg in msgs:
            sent += self.transmitter.send(bus, msg)
        return sent


__all__ = ["MEAS_COLUMNS", "NARROWBAND_SENSOR_COLUMNS", "SENSOR_COLUMNS", "SensorOutput",
           "StatusSource"]
