"""A steady closed-loop start: the plant trimmed under the commands the ECU gives at t = 0.

``initial: steady`` trims the plant with the open-loop actuator values
(:meth:`hil.runner.datapath.DataPath.initialise`). With an ECU in the loop those are not what
drives the plant once the run starts: the ECU's first command (its SOI, its fuel from the MAF or
speed-density estimate, its spark, its IAC) differs, and the wall film, the manifold and the
speed then move away from the trimmed state in the first half second (an A/F excursion to 31
with ``ecu.injector.soi_to_ivc_deg=0``). :func:`settle` iterates instead:

1. the sensors at the trimmed state, sampled without ADC noise, encoded into the HIL's sensor
   frames and decoded by an ECU node reset to power-on (the ECU's state at t = 0);
2. its command frame decoded and clamped by the HIL as at run time, and written into the plant
   inputs in the order of :mod:`hil.io.command_input` (command, open-loop slots, scenario);
3. the plant trimmed again under those inputs;

until the ECU answers a trimmed state with the very command it was trimmed under (the commands
travel quantised, so the fixed point is exact; from the second round on, each guess is a step of
:data:`RELAXATION` towards the ECU's answer, rounded to the DBC's resolution), or
:class:`~hil.errors.ModelError` names the iteration count and the residual. Nothing
of the run itself is touched but the plant state, its inputs, the sensor state and the first
record row: the run's ECU node (which does the rounds when it is passed, and is reset to
power-on after them), the codec's alive counters (a dry run, :meth:`hil.io.codec.Codec.dry_run`),
the noise generator and the counts start as they would have.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hil.ecu.calibration import EcuCalibration
from hil.ecu.node import EcuNode
from hil.engine.kernel import evaluate
from hil.errors import ModelError
from hil.io import sensor_kernel as sk
from hil.io.actuators import ActuatorModel, Commands
from hil.io.codec import Codec
from hil.runner.datapath import DataPath
from hil.runner.fused import record_row

#: trim / ECU step rounds before giving up
MAX_ITERATIONS: Final = 25
#: the step from the command trimmed under towards the ECU's response to it (1: plain
#: iteration): 0.6 nearly cancels the AMS swing (3-5 trims instead of 6-7; speed-density,
#: whose fixed point is approached from one side, takes 4-12 either way)
RELAXATION: Final = 0.6


def ecu_command_at_start(dp: DataPath, node: EcuNode, codec: Codec,
                         actuators: ActuatorModel) -> tuple[Commands, bytes]:
    """The command a power-on ECU sends at t = 0 for the plant's current state, as the HIL
    applies it (decoded, clamped), and the frame's bytes.

    :param dp: the run's data path, its sensors reset to the plant's outputs.
    :param node: an ECU node of the run's map; it is reset to power-on first (cheaper than
        building one per call).
    :param codec: a codec of the run's signal map in a dry run (its counters move).
    :param actuators: an actuator model that is not the run's (it counts clamps).
    """
    counts = np.zeros(sk.N_C, dtype=np.int64)
    measured = np.zeros(sk.N_M)
    sk.adc_sample_packed(dp.sensors.state, dp.sensors.params_array, np.zeros(sk.N_ADC), counts,
                         measured)
    node.reset()
    for i in range(len(codec.sensor_frames)):
        node.on_frame(codec.encode_sensor_frame(i, counts), 0.0)
    frame = node.step(0.0)
    cmd, _ = actuators.limit(codec.decode_command(frame))
    return cmd, bytes(frame.data)


def settle(dp: DataPath, cal: EcuCalibration, max_iterations: int = MAX_ITERATIONS, *,
           node: EcuNode | None = None) -> int:
    """Trim the plant under the ECU's t = 0 command until that command settles.

    Call after :meth:`DataPath.initialise` (the open-loop trim is the first guess) and before
    the first step.

    :param dp: the run's data path; its codec is used in a dry run
        (:meth:`~hil.io.codec.Codec.dry_run`: its counters are put back).
    :param cal: the ECU calibration of the run.
    :param max_iterations: trim / ECU step rounds before giving up.
    :param node: the run's ECU node, to do the rounds with (it is reset to power-on after
        them); default: a node of its own.
    :returns: the number of trims done.
    :raises ModelError: when the command does not settle, naming the iterations and the
        residual (the change of each command in the last round). When a trim finds no steady
        state under a command of the ECU (it cannot hold the engine there, e.g. a lean
        calibration under load), the plant starts from the open-loop steady state instead and
        an event ``steady_start_open_loop`` says why: the run then shows what the ECU does.
    """
    if node is None:
        node = EcuNode(dp.codec.map, cal)
    try:
        with dp.codec.dry_run() as codec:
            return _settle(dp, node, codec, ActuatorModel(dp.cfg.tree), max_iterations)
    finally:
        node.reset()  # the rounds' frames and steps are not the run's


def _settle(dp: DataPath, node: EcuNode, codec: Codec, actuators: ActuatorModel,
            max_iterations: int) -> int:
    """:func:`settle`'s rounds, with a power-on ECU (reset for each) and a codec in a dry run."""
    fed = ecu_command_at_start(dp, node, codec, actuators)[0]  # at the open-loop trim
    tried: list[Commands] = []
    response = fed
    for n in range(1, max_iterations + 1):
        dp.commands.compose(0.0, fed, direct=True)
        try:
            dp.engine.trim(dp.u)
        except ModelError as err:
            _open_loop_start(dp, fed, err)
            return n
        _restart_outputs(dp)
        tried.append(fed)
        response = ecu_command_at_start(dp, node, codec, actuators)[0]
        if response == fed:  # the plant is trimmed under exactly the command the ECU sends
            return n
        # the next guess: a step towards the response (the pulse width alone, plain, swings
        # about the fixed point with a factor of about -0.55 for AMS), on the DBC's grid
        fed = response if n == 1 else _on_grid(codec, actuators, Commands(*(
            f + RELAXATION * (r - f) for f, r in zip(fed, response, strict=True))))
        if fed in tried:  # a guess seen before: try the ECU's own answer instead
            fed = response
            if fed in tried:  # two codes of a DBC step for ever: the last trim stands, under
                return n  # a command one resolution step from the ECU's
    residual = ", ".join(f"{f} {abs(a - b):.6g}" for f, a, b in
                         zip(Commands._fields, response, tried[-1], strict=True))
    raise ModelError(f"initial: steady with the ECU: its t = 0 command did not settle in "
                     f"{max_iterations} iterations of trim and ECU step (residual of the last "
                     f"one: {residual})")


def _on_grid(codec: Codec, actuators: ActuatorModel, cmd: Commands) -> Commands:
    """``cmd`` as the command frame carries it (rounded to each signal's resolution), clamped."""
    return actuators.limit(codec.decode_command(codec.encode_command(cmd, 0)))[0]


def _open_loop_start(dp: DataPath, cmd: Commands, err: ModelError) -> None:
    """No steady state under the ECU's command (an ECU that cannot hold the engine there): the
    run starts from the open-loop steady state, as without an ECU, and says so in an event."""
    dp.commands.compose(0.0, None, direct=True)
    dp.engine.trim(dp.u)  # it was found once already by DataPath.initialise
    _restart_outputs(dp)
    dp.events.append({
        "t_s": 0.0, "step": 0, "kind": "steady_start_open_loop",
        "text": f"initial: steady: no steady state under the ECU's t = 0 command {_text(cmd)} "
                f"({err}); the plant starts from the open-loop steady state"})


def _restart_outputs(dp: DataPath) -> None:
    """The plant outputs of the new state, the settled sensors and record row 0 again (the tail
    of :meth:`DataPath.initialise`)."""
    evaluate(dp.engine.st, dp.engine.params, dp.u, dp.dt_s, dp.y)
    dp.sensors.reset(dp.y)
    dp.rec_row = record_row(dp.rec, 0, dp.y, dp.sensors.state, dp.extra)


def _text(cmd: Commands) -> str:
    return "(" + ", ".join(f"{f}={v:.6g}" for f, v in zip(Commands._fields, cmd,
                                                          strict=True)) + ")"


__all__ = ["MAX_ITERATIONS", "ecu_command_at_start", "settle"]
