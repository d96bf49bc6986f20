"""The reference ECU's controller: a pure, deterministic class with no CAN and no clock.

:class:`ReferenceEcu` is stepped every ``ecu.period_s`` with the latest sensor values
(:class:`~hil.ecu.signals.EcuInputs`) and the controller time, and returns the actuator commands
(:class:`~hil.ecu.signals.EcuOutputs`). The same inputs and times always give the same outputs.
The algorithms (input conditioning, fuel with transient compensation, EGO trim, spark, EGR, idle
PI, output conditioning) and their tuning are documented in :mod:`hil.ecu.kernel`, whose njit
:func:`~hil.ecu.kernel.ecu_step` does the work; this class owns its arrays (state, packed
calibration, inputs, outputs). :meth:`ReferenceEcu.step` takes and returns NamedTuples;
:meth:`ReferenceEcu.step_into` is the per-step path of :class:`~hil.ecu.node.EcuNode`, on arrays,
building no Python objects. With ``diagnosis=True`` the on-board diagnosis
(:class:`~hil.ecu.diagnosis.Diagnosis`: range checks, DTCs, substitutes) runs in front of the
controller in the same njit call.
"""

from __future__ import annotations

import numpy as np

from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.diagnosis import Diagnosis
from hil.ecu.kernel import ecu_step, reset_state
from hil.ecu.packed import pack_calibration
from hil.ecu.signals import EcuInputs, EcuOutputs


def outputs_from_array(out: np.ndarray) -> EcuOutputs:
    """The :class:`EcuOutputs` of an outputs array ``float64[N_OUT]`` (flags as bool, faults int)."""
    values = out.tolist()
    for index in lay.O_BOOLS:
        values[index] = values[index] != 0.0
    values[lay.O_FAULTS] = int(values[lay.O_FAULTS])
    return EcuOutputs._make(values)


class ReferenceEcu:
    """The paper's baseline controller plus the usual production options (see :mod:`hil.ecu.kernel`).

    :param cal: the calibration, from :func:`hil.ecu.calibration_from_config`.
    :param diagnosis: run the on-board diagnosis (``cal.diagnosis``) in front of the controller;
        off by default, so the controller alone is what this class tests.
    :param wideband_ego: the EGO trim reads the wideband ``ego_lambda`` input (proportional
        error) instead of the narrowband ``ego_v`` (rich/lean switching); the node sets it from
        the signal map.
    """

    def __init__(self, cal: EcuCalibration, *, diagnosis: bool = False,
                 wideband_ego: bool = False) -> None:
        self.cal = cal
        self.wideband_ego = wideband_ego
        self._cal, self._tables, self._offsets = pack_calibration(cal)
        #: the diagnosis in front of the controller (None: the controller alone)
        self.diagnosis: Diagnosis | None = Diagnosis(cal.diagnosis, cal) if diagnosis else None
        #: the E2E-invalid bits (``INVALID_ENGINE1|2`` of :mod:`hil.ecu.diagnosis`) the next
        #: steps pass to the diagnosis; set by whoever checks the frames
        self.invalid_frames = 0
        self._cal[lay.C_EGO_WIDEBAND] = 1.0 if wideband_ego else 0.0
        self._state = np.empty(lay.N_STATE, dtype=np.float64)
        self._inputs = np.empty(lay.N_IN, dtype=np.float64)
        #: the outputs of the latest step (``O_*``), rewritten by every step
        self.out = np.zeros(lay.N_OUT, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        """Forget all controller state (film estimate, integrators, timers), as at power-on."""
        reset_state(self._state, self.cal.idle.hold_pct)
        if self.diagnosis is not None:
            self.diagnosis.reset()

    def step(self, inputs: EcuInputs, t_s: float) -> EcuOutputs:
        """Run one controller step at controller time ``t_s`` on the latest ``inputs``.

        The integration step is ``t_s`` minus the previous call's time, limited to
        ``[0, 4*period_s]`` (``period_s`` on the first call), so a repeated time integrates nothing
        and a long pause does not wind anything up.
        """
        self._inputs[:] = inputs
        return outputs_from_array(self.step_into(self._inputs, t_s))

    def step_into(self, inputs: np.ndarray, t_s: float) -> np.ndarray:
        """:meth:`step` on arrays: ``inputs`` is ``float64[N_IN]`` in :class:`EcuInputs` field order
        (:mod:`hil.ecu.layout` ``I_*``); returns :attr:`out` (``O_*``), the same array every call.
        """
        if self.diagnosis is None:
            ecu_step(self._state, self._cal, self._tables, self._offsets, inputs, self.out,
                     float(t_s))
        else:
            self.diagnosis.step_controller(self._state, self._cal, inputs, self.out, t_s,
                                           self.invalid_frames)
        return self.out

    @property
    def idle_integrator_pct(self) -> float:
        """The idle PI's integral term, % of IAC travel."""
        return float(self._state[lay.S_IDLE_INT_PCT])

    @property
    def ego_integrator(self) -> float:
        """The EGO trim's integral term (multiplier - 1 without the P jump)."""
        return float(self._state[lay.S_EGO_INT])
