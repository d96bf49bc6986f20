"""The command input: ECU frames in, the fail-safe, and the one order of writers to ``u``.

:class:`CommandInput` owns the receiver (:class:`~hil.io.rx.CommandReceiver`), the fail-safe
state and its events, and is the only place that writes the actuator part of the plant inputs
``u`` (:mod:`hil.engine.layout`). Four writers reach ``u``; each later one wins over the earlier
ones for the slots it writes:

1. **Base: the configuration.** ``ambient`` (pressure, temperature), throttle 0, no load
   (:func:`hil.engine.model.default_inputs`, once), and the open-loop actuator values of
   ``actuators.open_loop`` (:meth:`~hil.io.actuators.ActuatorModel.apply_open_loop`: ideal fuel
   at ``target_af``, spark at MBT or fixed, SOI, EGR, IAC). A run without an ECU has nothing
   else below the scenario; a run with one starts (and trims) from them.
2. **The ECU: its command, or the fail-safe.** With an ECU, the latest valid command (clamped)
   writes every actuator slot it carries (:meth:`~hil.io.actuators.ActuatorModel.apply`); the
   slots of commands the signal map does not carry keep their open-loop values from 1
   (``Codec.open_loop_u_slots``). While none is
   held -- before the first, and after ``io.command_timeout_s`` of silence -- the fail-safe
   (``io.fail_safe``) writes instead: injectors off (or, with ``injectors_off: false``, the last
   fuel command held), a fixed spark, EGR and IAC; the SOI keeps its last value.
3. **Scenario actuator inputs** (``iac_pct``, ``egr_pct``, ``spark_adv_deg``,
   ``soi_to_ivc_deg``, ``injector_pw_ms``), through the actuator models, over 1 and 2 whenever
   those are written: at each command service (every ECU step in lockstep, every tick in real
   time) and every 5 ms in a plant-only run.
4. **Scenario direct plant inputs** (``throttle_deg``, ``load_torque_nm``,
   ``ambient_pressure_kpa``, ``ambient_temperature_k``, ``target_af``): written by the fused
   loop at the start of every model step (:func:`hil.scenario.sampler.sample_active`), last, so
   nothing overrides them.
5. **Actuator faults** (:meth:`hil.io.faults.IoFaultInjector.apply_actuators`: injector flow
   error, EGR/IAC stuck, spark cut, vacuum-leak step), only when some are scheduled: at every
   service, on the values 1-3 composed (the fault slots :data:`FAULT_U_SLOTS` are restored
   from the last composition first, so a scaling or an added leak never compounds while the
   same command is held, and the healthy values return the service after a fault ends). They
   win over 1-3; of the slots writer 4 also writes, only ``ideal_af`` is shared (a spark cut
   in an ideal-fuelling run whose scenario gives ``target_af`` is overridden by it).

:meth:`CommandInput.compose` applies 1-3 (and 4 at the initial time) in this order;
``tests/io/test_io_command_input.py`` holds the table of which writer ends up in ``u``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Final

import can
import numpy as np

from hil.can.e2e_link import E2eLink
from hil.engine import layout as lay
from hil.io.actuators import ActuatorModel, Commands
from hil.io.codec import Codec
from hil.io.faults import IoFaultInjector
from hil.io.policy import IoPolicy
from hil.io.rx import CommandReceiver
from hil.scenario.compiled import CompiledScenario
from hil.scenario.spec import (
    I_EGR_PCT,
    I_IAC_PCT,
    I_INJECTOR_PW_MS,
    I_SOI_TO_IVC_DEG,
    I_SPARK_ADV_DEG,
    N_INPUTS,
)

#: the log columns this module fills: what the ECU commanded (the applied command), fail-safe
CMD_COLUMNS: Final = ("cmd_pw_ms", "cmd_spark_deg", "cmd_soi_deg", "cmd_egr_pct", "cmd_iac_pct",
                      "fail_safe")
C_PW, C_SPARK, C_SOI, C_EGR, C_IAC, C_FAIL_SAFE = range(6)

#: the second writer when there is no valid ECU command: the fail-safe values
FAIL_SAFE: Final = "fail_safe"

#: the plant inputs the actuator faults (writer 5) may change, restored before each application
FAULT_U_SLOTS: Final = np.array(
    [lay.U_FUEL_PER_PULSE_KG, lay.U_PW_S, lay.U_IDEAL_AF, lay.U_LEAK_AREA_M2, lay.U_EGR_CDA_M2,
     lay.U_IAC_FLOW_STD_KG_S], dtype=np.int64)


class CommandInput:
    """Commands from the ECU (or the open-loop values) into the plant inputs ``u``.

    :param codec: the codec of the DBC in use.
    :param actuators: the actuator models (they clamp and convert).
    :param policy: the ``io`` section (timeout, receive bounds, fail-safe values).
    :param compiled: the scenario, for its actuator inputs (writer 3).
    :param u: the plant inputs, float64[N_U], written in place; they should hold the base inputs
        (:func:`hil.engine.model.default_inputs`) on entry.
    :param columns: float64[len(CMD_COLUMNS)] (a view into the record's extra columns).
    :param with_ecu: commands come from an ECU over CAN (else: open loop).
    :param events: the run's event list; entries ``{"t_s", "step", "kind", "text"}`` are added.
    :param faults: the run's fault injector when it holds actuator faults (writer 5), else None.
    """

    def __init__(
        self,
        codec: Codec,
        actuators: ActuatorModel,
        policy: IoPolicy,
        compiled: CompiledScenario,
        u: np.ndarray,
        columns: np.ndarray,
        *,
        with_ecu: bool,
        events: list[dict[str, Any]],
        faults: IoFaultInjector | None = None,
    ) -> None:
        self.codec = codec
        self.actuators = actuators
        self.policy = policy
        self.compiled = compiled
        self.u = u
        self.columns = columns
        self.with_ecu = with_ecu
        self.events = events
        self._given = compiled.given()
        #: the scenario drives some actuator directly (writer 3 exists)
        self.has_actuator_inputs = bool(self._given[I_IAC_PCT : I_INJECTOR_PW_MS + 1].any())
        self._scen = np.full(N_INPUTS, np.nan)
        #: io.fail_safe as the actuator model takes it (spark, IAC, EGR, injectors_off)
        self._fail_safe_cfg = dataclasses.asdict(policy.fail_safe)
        #: the HIL side's E2E link for the command frames (None: none), kept across resets
        self.e2e: E2eLink | None = None
        self.receiver = CommandReceiver(codec, actuators, policy.command_timeout_s)
        #: plant-input slots of the commands the signal map does not carry, and their open-loop
        #: values (writer 1): writer 2 leaves them open loop
        self._ol_slots = codec.open_loop_u_slots
        self._u_open_loop = u.copy()
        actuators.apply_open_loop(self._u_open_loop)
        #: the fault injector of writer 5 (None: no actuator fault scheduled)
        self.faults = faults
        #: the fault slots as writers 1-3 last composed them (writer 5 starts from these)
        self._composed = u[FAULT_U_SLOTS]
        self.reset()

    def compose_snapshot(self) -> None:
        """Take the fault slots of ``u`` as composed now (when :attr:`faults` is set after a
        composition: writer 5 restores them before each application)."""
        self._composed[:] = self.u[FAULT_U_SLOTS]

    def reset(self) -> None:
        """Forget the run so far (after a warm-up): receiver, fail-safe state, clamp counts."""
        self.receiver = CommandReceiver(self.codec, self.actuators, self.policy.command_timeout_s,
                                        e2e=self.e2e)
        #: the target holds the fail-safe outputs until the first valid command arrives; an
        #: *entry* is counted only when commands stop after there were some
        self.fail_safe = self.with_ecu
        self.fail_safe_entries = 0
        self.columns[C_FAIL_SAFE] = 1.0 if self.with_ecu else 0.0
        self._open_loop_applied = False
        #: the command whose actuator values are in u (None: fail-safe or open-loop values)
        self._applied: Commands | None = None
        self.actuators.clamped = dict.fromkeys(self.actuators.clamped, 0)

    # ---- the order of writers -----------------------------------------------------------------
    def compose(self, t_s: float, source: Commands | str | None, *, direct: bool = False) -> None:
        """Write ``u`` for ``source`` at ``t_s``: writers 1 (or 2), then 3, then (``direct``) 4.

        :param t_s: run time, s (the scenario's actuator inputs are sampled at it).
        :param source: ``None``: the open-loop values (writer 1); :data:`FAIL_SAFE` or a
            (clamped) :class:`Commands`: writer 2.
        :param direct: also write the scenario's direct plant inputs (writer 4), as the fused
            loop does at every step (for the initial state, before any step has run).
        """
        u, act = self.u, self.actuators
        if self.faults is not None:
            # undo the last fault application first: a slot no writer below rewrites (the
            # vacuum leak, a disturbance) would otherwise carry the fault into the snapshot and
            # compound at every service
            u[FAULT_U_SLOTS] = self._composed
        if source is None:
            act.apply_open_loop(u)
        elif isinstance(source, Commands):
            act.apply(source, u, limited=True)  # the receiver clamped (and counted) it
            if self._ol_slots.size:
                u[self._ol_slots] = self._u_open_loop[self._ol_slots]
        else:
            act.apply_fail_safe(u, self._fail_safe_cfg)
        if self.has_actuator_inputs or direct:
            self.compiled.sample_into(t_s, self._scen)
        if self.has_actuator_inputs:
            self._apply_actuator_inputs(self._scen)
        if direct:
            for j, slot in enumerate(self.compiled.u_slot):
                if slot >= 0 and self._given[j]:
                    u[slot] = self._scen[j]
        if self.faults is not None:
            self._composed[:] = u[FAULT_U_SLOTS]

    def _apply_actuator_inputs(self, s: np.ndarray) -> None:
        u, act, given = self.u, self.actuators, self._given
        if given[I_IAC_PCT]:
            u[lay.U_IAC_FLOW_STD_KG_S] = act.iac_flow_std_kg_s(float(s[I_IAC_PCT]))
        if given[I_EGR_PCT]:
            u[lay.U_EGR_CDA_M2] = act.egr_cda_m2(float(s[I_EGR_PCT]))
        if given[I_SPARK_ADV_DEG]:
            u[lay.U_SPARK_DEG] = float(s[I_SPARK_ADV_DEG])
            u[lay.U_SPARK_MBT] = 0.0
        if given[I_SOI_TO_IVC_DEG]:
            u[lay.U_SOI_IVC_DEG] = float(s[I_SOI_TO_IVC_DEG])
        if given[I_INJECTOR_PW_MS]:
            pw_ms = float(s[I_INJECTOR_PW_MS])
            u[lay.U_IDEAL_AF] = 0.0
            u[lay.U_FUEL_PER_PULSE_KG] = act.fuel_per_pulse_kg(pw_ms)
            u[lay.U_PW_S] = pw_ms * 1e-3

    # ---- once per tick / ECU step ---------------------------------------------------------------
    def service(
        self,
        bus: can.BusABC | None,
        now_ns: int,
        t_s: float,
        step: int,
        *,
        drain: bool = True,
        rx_budget_ns: int = 0,
    ) -> None:
        """Drain the command frames (bounded), then write ``u``: the latest valid command, the
        fail-safe while the ECU is silent, or the open-loop values when there is no ECU.

        :param bus: the bus the commands arrive on (None: open loop).
        :param now_ns: the caller's clock, ns (the command timeout is judged on it).
        :param t_s: run time, s (events, scenario actuator inputs).
        :param step: the global model step (events).
        :param drain: False leaves the bus unread this time (the frames wait in its queue); the
            command timeout is judged all the same.
        :param rx_budget_ns: wall-time budget of the drain (0: bounded by count only), see
            :meth:`CommandReceiver.drain`.
        """
        self._service(bus, now_ns, t_s, step, drain, rx_budget_ns)
        if self.faults is not None:  # writer 5, on the composed values (never compounds)
            self.u[FAULT_U_SLOTS] = self._composed
            self.faults.apply_actuators(t_s, self.u)

    def _service(self, bus: can.BusABC | None, now_ns: int, t_s: float, step: int, drain: bool,
                 rx_budget_ns: int) -> None:
        if not self.with_ecu or bus is None:
            # open loop: the config's values once, the scenario's actuator inputs when it has any
            if self.has_actuator_inputs or not self._open_loop_applied:
                self.compose(t_s, None)
                self._open_loop_applied = True
            return
        rx = self.receiver
        if drain:
            rx.drain(bus, now_ns, self.policy.max_rx_frames_per_tick, rx_budget_ns)
        if rx.latest is None or rx.silent(now_ns):
            if not self.fail_safe and rx.latest is not None:
                self.fail_safe = True
                self.fail_safe_entries += 1
                self.columns[C_FAIL_SAFE] = 1.0
                self._event(t_s, step, "fail_safe_entered",
                            f"fail-safe entered at t = {t_s:.4f} s (no valid ECU command)")
            self.compose(t_s, FAIL_SAFE)
            self._applied = None
            return
        if self.fail_safe:
            self.fail_safe = False
            self.columns[C_FAIL_SAFE] = 0.0
            if self.fail_safe_entries:
                self._event(t_s, step, "fail_safe_left",
                            f"fail-safe left at t = {t_s:.4f} s (valid ECU commands again)")
            else:
                self._event(t_s, step, "ecu_online", f"first valid ECU command at t = {t_s:.4f} s")
        cmd = rx.latest
        if cmd is self._applied and not self.has_actuator_inputs:
            return  # u and the log columns hold it already (the same command for ~10 ticks)
        self.compose(t_s, cmd)
        self._applied = cmd
        c = self.columns
        c[C_PW], c[C_SPARK], c[C_SOI] = cmd.pulse_width_ms, cmd.spark_adv_deg, cmd.soi_to_ivc_deg
        c[C_EGR], c[C_IAC] = cmd.egr_pct, cmd.iac_pct

    def _event(self, t_s: float, step: int, kind: str, text: str) -> None:
        self.events.append({"t_s": t_s, "step": step, "kind": kind, "text": text})

    def counters(self) -> dict[str, Any]:
        """The receive side's counts for the report (frames, rejections, timeouts, fail-safe)."""
        rx = self.receiver
        return {
            "rx": rx.counters,
            "command_timeouts": rx.timeouts,
            "rx_bus_errors": rx.bus_errors,
            "rx_error_frames": rx.error_frames,
            "rx_read_while_waiting": rx.read_while_waiting,
            "fail_safe_entries": self.fail_safe_entries,
            "clamped_commands": dict(self.actuators.clamped),
            **({"e2e": rx.e2e.summary()} if rx.e2e is not None else {}),
        }


__all__ = ["CMD_COLUMNS", "FAIL_SAFE", "FAULT_U_SLOTS", "CommandInput"]
