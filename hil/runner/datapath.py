"""The one data path of both clocks: command input -> plant -> sensor output, and the record.

:class:`DataPath` composes the plant (:class:`~hil.engine.model.EngineModel`), the command
input (:class:`~hil.io.command_input.CommandInput`: receiver, fail-safe and the order of the
writers to the plant inputs ``u``), the sensor output (:class:`~hil.io.sensor_output.SensorOutput`:
schedule, ADC, encode, ``meas_*`` columns) and the signal record. The real-time loop calls its
pieces once per tick; the lockstep runner calls the same pieces at the same virtual times and
hands the steps in between to the fused njit loop (:func:`hil.runner.fused.advance`). Nothing
here knows which clock drives it, and nothing reads the ``realtime`` section.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import can
import numpy as np

from hil.can.dtc import DTC_COLUMNS
from hil.can.e2e_link import E2eLink
from hil.can.settings import load_can
from hil.config import Config
from hil.engine import layout as lay
from hil.engine.kernel import evaluate
from hil.engine.model import EngineModel, default_inputs
from hil.engine.packed import pack_params
from hil.engine.params import params_from_config
from hil.io import sensor_kernel as sk
from hil.io.actuators import ActuatorModel
from hil.io.codec import Codec
from hil.io.command_input import CMD_COLUMNS, CommandInput
from hil.io.diag_rx import DiagReceiver, first_set
from hil.io.policy import IoPolicy
from hil.io.rx import CommandReceiver
from hil.io.sensor_output import MEAS_COLUMNS, SENSOR_COLUMNS, SensorOutput
from hil.io.sensors import SensorModel
from hil.io.tx import SensorTransmitter
from hil.runner.faults import RunFaults
from hil.runner.fused import (
    C_N_STEPS,
    C_ROW,
    C_SNAP_STEP,
    C_STEP,
    PlantArrays,
    RecordArrays,
    SensorArrays,
    advance,
    bind,
    new_counters,
    record_row,
)
from hil.runner.recorder import SimResult, log_columns
from hil.scenario import Scenario
from hil.scenario.compiled import CompiledScenario

#: extra columns after the sensor state: what the ECU was sent, what it commanded, fail-safe
EXTRA_COLUMNS = (*MEAS_COLUMNS, *CMD_COLUMNS)
N_EXTRA = len(EXTRA_COLUMNS)
_N_MEAS = len(MEAS_COLUMNS)

__all__ = ["EXTRA_COLUMNS", "SENSOR_COLUMNS", "DataPath", "ns_of"]


def ns_of(seconds: float) -> int:
    """Seconds to integer nanoseconds (virtual and wall time are both kept in int ns).

    :param seconds: a time, s.
    """
    return round(seconds * 1e9)


class DataPath:
    """Plant, command input, sensor output and record of one run.

    :param cfg: the validated configuration.
    :param scenario: the trajectories that drive the run.
    :param dt_s: model step (s).
    :param record_period_s: signal-log sample period (s); a multiple of ``dt_s`` (rounded).
    :param seed: ADC noise seed.
    :param with_ecu: True when commands come from an ECU over CAN; False for open-loop runs
        (ideal feed-forward fuel, MBT spark, ``actuators.open_loop``).
    :param record_rows: capacity of the signal record (rows); default: the scenario's duration.
    :param faults: ``faults`` entries added to the scenario's own (the Python form of the YAML
        list, docs/faults.md); none here and none in the scenario: no fault code runs at all.
    :raises ConfigError: for a bad configuration or fault entry, before anything runs.
    :raises DbcError: for a DBC that does not fit the configuration.
    :raises ScenarioError: for a bad scenario.
    """

    def __init__(
        self,
        cfg: Config,
        scenario: Scenario,
        *,
        dt_s: float,
        record_period_s: float,
        seed: int | None,
        with_ecu: bool,
        record_rows: int | None = None,
        faults: Sequence[Any] = (),
    ) -> None:
        tree = cfg.tree
        self.cfg = cfg
        self.scenario = scenario
        self.with_ecu = with_ecu
        self.io = IoPolicy.from_config(tree)
        self.engine = EngineModel(params_from_config(tree), dt_s)
        self.dt_s = self.engine.dt_s
        self.dt_ns = ns_of(self.dt_s)
        self.u = self.engine.u
        self.y = self.engine.y
        self.u[:] = default_inputs(tree)  # writer 1 of hil.io.command_input
        self.sensors = SensorModel(tree, seed)
        self.actuators = ActuatorModel(tree)
        self.codec = Codec(load_can(tree), tree)  # the DBC and signal map of ``can``
        self.compiled = CompiledScenario.from_scenario(scenario)
        #: what happened, in order: ``{"t_s", "step", "kind", "text"}`` (fail-safe, stall, ...)
        self.events: list[dict[str, Any]] = []
        #: the ECU's DTCs (``dtc_<code>`` columns after the extra ones): with an ECU whose map
        #: has a diagnosis frame (ECU_Diag) only
        self.dtc_columns = DTC_COLUMNS if with_ecu and self.codec.map.diag_frame else ()
        self.extra = np.full(N_EXTRA + len(self.dtc_columns), np.nan)
        self._dtc_synced = False  # the DTC part of extra holds the receiver's row
        self._fault_entries = (*scenario.faults, *faults)
        self._seed = seed
        self.commands = CommandInput(
            self.codec, self.actuators, self.io, self.compiled, self.u,
            self.extra[_N_MEAS:N_EXTRA],
            with_ecu=with_ecu, events=self.events,
        )
        self.output = SensorOutput(self.codec, self.sensors, self.extra[:_N_MEAS], self._status)
        #: the run's faults (None: none configured, and nothing of them runs)
        self.faults: RunFaults | None = None
        self._fault_bus: Any = None
        self._build_faults()
        #: the HIL side's AUTOSAR E2E (the signal map's ``frames.<name>.e2e``; None: none)
        self.e2e: E2eLink | None = None
        self._build_e2e()
        self.has_actuator_inputs = self.commands.has_actuator_inputs
        self.rec_every = max(1, round(record_period_s / self.dt_s))
        self.record_period_s = self.rec_every * self.dt_s
        if record_rows is None:
            record_rows = math.ceil(scenario.duration_s / self.record_period_s) + 2
        self.rec = np.zeros((record_rows, lay.N_Y + sk.N_S + N_EXTRA + len(self.dtc_columns)))
        # the fused loop's arguments, built once (the plant bundle again when reset() replaced
        # the state arrays); flat arrays: records cost ~5 us each to pass from Python
        self._counters = new_counters(self.rec_every)
        self._pf, self._pt, self._pi = pack_params(self.engine.params)
        self._plant: PlantArrays | None = None
        self._sensor = SensorArrays(self.sensors.state, self.sensors.params_array, self.output.snap)
        self._scen = self.compiled.arrays()
        self._active = self.compiled.active_inputs()
        self._record = RecordArrays(self.rec, self.extra)
        #: the global model step (steps run since t = 0) and the next row of :attr:`rec`: plain
        #: ints for the runners (read many times a tick), copied to and from the counters array
        #: around each fused call
        self.step_index = 0
        self.rec_row = 0
        #: the compiled entry of fused.advance for these bundles' types (bound at first use)
        self._advance: Any = None

    # ---- the parts, for the runners and the report ------------------------------------------------
    @property
    def needs_python_path(self) -> bool:
        """True when this run needs the Python data path of this module at every I/O event
        (faults or E2E configured); False: nothing but the fault-free path runs, and a faster
        fused lockstep path may take the run over. Before a data path exists:
        :func:`hil.runner.faults.needs_python_path` (the same answer from the configuration
        and the scenario)."""
        return self.faults is not None or self.e2e is not None

    def wrap_bus(self, bus: can.BusABC) -> can.BusABC:
        """The bus the data path should send on and read from: ``bus`` behind the bus-fault
        gateway when bus faults are configured, else ``bus`` itself.

        :raises ConfigError: a bus fault on a frame the HIL neither sends nor reads.
        """
        if self.faults is None or not self.faults.can_faults:
            return bus
        codec = self.codec
        e2e = self.e2e.configs if self.e2e is not None else {}
        # an E2E frame's counter and CRC positions (and its re-protection) come from its
        # E2E configuration, any other frame's counter from the DBC
        tx = [(f.dbc, f.counter, e2e.get(f.name)) for f in codec.tx_frames]
        rx = [(f.dbc, f.counter, e2e.get(f.name)) for f in codec.command_frames.values()]
        self._fault_bus = self.faults.wrap_bus(bus, tx, rx)
        return self._fault_bus

    def _build_faults(self) -> None:
        """(Re)build the faults from their entries and hand them to the command input and the
        sensor output (again after a warm-up: its samples must not start a window or hold a
        stuck value)."""
        if not self._fault_entries:
            return
        tree = self.cfg.tree
        faults = self.faults = RunFaults(self._fault_entries, seed=self._seed,
                                         vref_v=float(tree["sensors"]["adc"]["vref_v"]),
                                         actuators=self.actuators)
        self.commands.faults = faults.io if faults.has_actuator_faults else None
        if faults.has_actuator_faults:
            self.commands.compose_snapshot()
        self.output.faults = faults.io if faults.has_sensor_faults else None
        self._fault_bus = None

    def _build_e2e(self) -> None:
        """(Re)build the E2E link (fresh counters and state machines) and hand it to the sensor
        output (protect) and the command input (check)."""
        link = E2eLink(self.codec.map, "hil")
        if not link.active:
            return
        self.e2e = link
        self.output.e2e = link
        self.commands.e2e = link
        self.commands.receiver = CommandReceiver(self.codec, self.actuators,
                                                 self.io.command_timeout_s, e2e=link)

    def _fault_step(self, t_s: float) -> None:
        """Bus faults' clock, delayed frames due, fault events: at every I/O event with faults."""
        faults = self.faults
        assert faults is not None
        faults.now_ns = ns_of(t_s)
        if self._fault_bus is not None:
            self._fault_bus.poll()
        self.events.extend(faults.event_records(t_s, self.step_index))

    @property
    def receiver(self) -> CommandReceiver:
        """The command receiver of the command input."""
        return self.commands.receiver

    @property
    def transmitter(self) -> SensorTransmitter:
        """The transmit schedule of the sensor output."""
        return self.output.transmitter

    @property
    def fail_safe(self) -> bool:
        """True while the fail-safe values drive the actuators (with an ECU)."""
        return self.commands.fail_safe

    @property
    def stalled_at_s(self) -> float | None:
        """Plant time of the first stall of the run, s (:attr:`EngineModel.stall_time_s`)."""
        return self.engine.stall_time_s

    def _status(self) -> tuple[bool, bool, int]:
        return (self.commands.fail_safe, self.engine.stall_time_s is not None,
                self.commands.receiver.rejected_total())

    # ---- set-up -------------------------------------------------------------------------------
    def initialise(self) -> None:
        """Inputs at t = 0, the initial state (trim when the scenario says ``steady``), sensors.

        :raises ModelError: when no steady state exists for the t = 0 inputs.
        """
        # the open-loop values, the scenario's actuator and direct inputs at t = 0 (writers 1,
        # 3, 4): an ECU run trims there too, its first command comes later
        self.commands.compose(0.0, None, direct=True)
        initial = self.scenario.initial
        if initial.mode == "steady":
            self.engine.trim(self.u)
        elif initial.mode == "state":
            # a given speed; the manifold, film and delay lines settle to it (MAP follows from
            # the breathing at that speed and throttle)
            self.engine.trim_at_speed(float(initial.speed_rpm or 0.0) * math.pi / 30.0, self.u)
        else:
            self.engine.reset()
        # the outputs of the initial state, without stepping, so the sensors start settled
        evaluate(self.engine.st, self.engine.params, self.u, self.dt_s, self.y)
        self.sensors.reset(self.y)
        self.rec_row = record_row(self.rec, self.rec_row, self.y, self.sensors.state, self.extra)

    def reset_run_state(self) -> None:
        """Forget everything the I/O did (after a warm-up): events, counters, fail-safe state,
        the receiver's and transmitter's schedules, a stall. The plant state is the caller's."""
        self.events.clear()
        self.commands.reset()
        self.output.reset()
        self.engine.clear_stall()
        self._build_faults()
        self._build_e2e()

    # ---- one tick -------------------------------------------------------------------------------
    def service_commands(
        self, bus: can.BusABC | None, now_ns: int, *, drain: bool = True, rx_budget_ns: int = 0
    ) -> None:
        """The command input's service at the current step (see :meth:`CommandInput.service`).

        :param bus: the bus the commands arrive on (None: open loop).
        :param now_ns: the caller's clock, ns.
        :param drain: False leaves the bus unread this time.
        :param rx_budget_ns: wall-time budget of the drain (0: bounded by count only).
        """
        k = self.step_index
        if self.faults is not None:
            self._fault_step(k * self.dt_s)
        self.commands.service(bus, now_ns, k * self.dt_s, k, drain=drain, rx_budget_ns=rx_budget_ns)
        diag = self.commands.receiver.diag
        # the row changes only with a transition: copy it then and once at the start, not per tick
        if diag is not None and self.dtc_columns and (diag.has_transitions or not self._dtc_synced):
            for _, code, on in diag.take_transitions():  # stamped on the run's clock
                self.events.append(DiagReceiver.event(k * self.dt_s, k, code, on))
            self.extra[N_EXTRA:] = diag.row
            self._dtc_synced = True

    def advance(self, n_steps: int, snap_step: int = -1) -> int:
        """Run ``n_steps`` model steps (scenario, plant, sensor dynamics, record) in one njit call.

        :param n_steps: steps to run.
        :param snap_step: a global step inside the run whose sensor state is kept for
            :meth:`encode_due_frames` ``(..., snapshot=True)`` (-1: none).
        :returns: the worst status (``STATUS_OK`` or ``STATUS_STALLED``).
        :raises ModelError: when the plant reports a non-finite state or MAP out of range.
        """
        st = self.engine.st  # reset() replaces the arrays: rebuild the bundle when it did
        plant = self._plant
        if plant is None or plant.x is not st.x or plant.hist is not st.hist:
            plant = self._plant = PlantArrays(
                st.x, st.hist, self._pf, self._pt, self._pi, self.u, self.y, self.dt_s
            )
        c = self._counters
        c[C_STEP] = self.step_index
        c[C_ROW] = self.rec_row
        c[C_N_STEPS] = n_steps
        c[C_SNAP_STEP] = snap_step
        if self._advance is None:
            self._advance = bind(advance, plant, self._sensor, self._scen, self._active,
                                 self._record, c)
        status = self._advance(plant, self._sensor, self._scen, self._active, self._record, c)
        self.step_index = c.item(C_STEP)
        self.rec_row = c.item(C_ROW)
        if status and self.engine.check(status):
            t = self.engine.stall_time_s
            self.events.append({"t_s": t, "step": self.step_index, "kind": "engine_stalled",
                                "text": f"engine stalled at t = {t:.4f} s"})
        return status

    def encode_due_frames(
        self, now_ns: int, tick: int, overruns: int, *, snapshot: bool = False,
        t_s: float | None = None,
    ) -> list[can.Message]:
        """The sensor output's frames due at ``now_ns`` (see :meth:`SensorOutput.encode_due`).

        :param now_ns: the caller's clock, ns.
        :param tick: the tick count for the status frame.
        :param overruns: the overrun count for the status frame.
        :param snapshot: sample the state kept by :meth:`advance` at ``snap_step``.
        :param t_s: the model time of the sample (default: the current step's); the faults'
            clock.
        """
        if self.faults is None:
            return self.output.encode_due(now_ns, tick, overruns, snapshot=snapshot)
        t = self.step_index * self.dt_s if t_s is None else t_s
        self._fault_step(t)
        return self.output.encode_due(now_ns, tick, overruns, snapshot=snapshot, t_s=t)

    def send_frames(self, bus: can.BusABC, msgs: list[can.Message]) -> int:
        """Send encoded frames; errors are counted per frame, never raised.

        :returns: the number of frames sent.
        """
        return self.output.send(bus, msgs)

    # ---- results ------------------------------------------------------------------------------
    def columns(self) -> tuple[str, ...]:
        """Column names of :attr:`rec`, in storage order."""
        # the EGO's meas column is named by what the map sends (meas_ego_v, _lambda, _afr)
        return (*lay.Y_NAMES, *SENSOR_COLUMNS, *self.output.meas_columns, *CMD_COLUMNS,
                *self.dtc_columns)

    def result(self, info: dict[str, Any]) -> SimResult:
        """The recorded rows as a :class:`SimResult` with the log's column order.

        :param info: the run's figures (mode, dt, wall time, ...).
        """
        stored = self.columns()
        order = log_columns((*self.output.sensor_columns, *self.output.meas_columns,
                             *CMD_COLUMNS, *self.dtc_columns))
        index = [stored.index(name) for name in order]
        data = np.take(self.rec[: self.rec_row], index, axis=1)  # C order (a[:, i] is F: 2 copies)
        if self.faults is not None:  # the fault columns, from the windows at each row's time
            t = data[:, order.index("time_s")]
            data = np.hstack([data, self.faults.column_values(t)])
            order = (*order, *self.faults.columns())
            info = {**info, "faults": self.faults.summary()}
        events = [str(e["text"]) for e in self.events]
        return SimResult(columns=order, data=data, events=events, info=info,
                         event_records=[dict(e) for e in self.events])

    def can_counters(self) -> dict[str, Any]:
        """Per-frame CAN counts for the report: sent/skipped/errors and received/rejected,
        ``signal_map``: the commands from the open-loop configuration (with their values) and
        the sensors not sent (:func:`hil.io.open_loop.open_loop_listing`), and ``dtcs_set``."""
        out = {"tx": self.transmitter.counters, **self.commands.counters(),
               "signal_map": self.codec.map_listing}
        if self.dtc_columns:  # the ECU's DTCs, each with the time it was first set
            out["dtcs_set"] = first_set(self.events)
        return out
