"""Scenario files: what drives the engine over time (docs/architecture.md section 3, ``configs/scenarios/``).

A scenario is a YAML mapping::

    description: "the paper's Fig. 13 tip-in"   # optional free text
    duration_s: 3.0                              # required, > 0
    initial: steady                              # steady (default) | none | {speed_rpm: .., map_kpa: ..}
    loop: false                                  # optional; true: replay from the start (real time)
    inputs:                                      # required; throttle_deg is required
      throttle_deg: [[0.0, 5.0], [1.0, 5.0], [1.016667, 20.0], [2.0, 20.0], [2.016667, 5.0]]
      load_torque_nm: 0.0

Each input is one of (see :mod:`hil.scenario.trajectory`):

- a constant: ``5.0``;
- ``[time_s, value]`` points, linear in between, held before the first and after the last;
- ``{steps: [[t0, v0], [t1, v1], ...]}``: ``v_k`` from ``t_k`` on (a jump at each ``t_k``);
- ``{segments: [...]}`` from t = 0, each piece starting where the last one ended:
  ``{value: v}`` (jump to v), ``{hold_s: d}`` or ``{value: v, hold_s: d}``,
  ``{until_s: t}`` (hold until absolute time t), ``{ramp_to: v, rate_per_s: r}``,
  ``{ramp_to: v, ramp_s: d}``; the first segment must set ``value``;
- ``{csv: file, time_column: time_s, value_column: x, scale: 1.0, offset: 0.0}``: a trace, the
  file relative to the scenario file; ``#`` lines are comments; value = raw * scale + offset.

Inputs (order and ranges: :data:`hil.scenario.spec.SCENARIO_INPUTS`): ``throttle_deg``
(required), ``load_torque_nm`` (default 0), ``ambient_pressure_kpa`` and
``ambient_temperature_k`` (default: the configuration's ``ambient``), and the actuator commands
``iac_pct, egr_pct, spark_adv_deg, soi_to_ivc_deg, target_af, injector_pw_ms``. An actuator
command given here overrides ``actuators.open_loop`` in a plant-only run, and overrides the ECU's
command of the same actuator when an ECU is connected (the ECU still runs and its frames are still
logged; only the overridden actuators ignore it). ``target_af`` selects ideal feed-forward fuel
(true port air / target_af) and ``injector_pw_ms`` an open-loop pulse width; they exclude each
other. Inputs not given sample as NaN in the compiled form: the caller keeps its default.

With ``loop: true`` the inputs repeat with period ``duration_s`` (``t mod duration_s``); a
real-time run then keeps going past ``duration_s``. ``initial`` says how the plant starts:
``steady`` trims to the steady state of the t = 0 inputs (the paper's initial condition),
``{speed_rpm, map_kpa}`` starts there (the other states trimmed for those), ``none`` (or null)
leaves the plant's own initial state.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.config.fields import Num
from hil.config.loader import read_yaml
from hil.errors import ConfigError, ScenarioError
from hil.resources import scenario_path
from hil.scenario.compiled import CompiledScenario
from hil.scenario.sampler import SAMPLE_BAD_TIME, SAMPLE_OK, sample_into
from hil.scenario.spec import (
    EXCLUSIVE_INPUTS,
    INPUT_SPECS,
    N_INPUTS,
    SCENARIO_INPUTS,
    SPEC_BY_NAME,
    scenario_error,
)
from hil.scenario.trajectory import Trajectory, parse_input

__all__ = [
    "SAMPLE_BAD_TIME",
    "SAMPLE_OK",
    "SCENARIO_INPUTS",
    "CompiledScenario",
    "Initial",
    "Scenario",
    "Trajectory",
    "load_scenario",
    "parse_scenario",
    "sample_into",
]

TOP_LEVEL_KEYS = ("description", "duration_s", "faults", "initial", "inputs", "loop")
_INITIAL_STATE = {"speed_rpm": Num(0.0, 10000.0, unit="rpm"), "map_kpa": Num(2.0, 150.0, unit="kPa")}


@dataclass(frozen=True)
class Initial:
    """How the plant starts: ``mode`` steady | none | state (then ``speed_rpm``, ``map_kpa``)."""

    mode: str = "steady"
    speed_rpm: float | None = None
    map_kpa: float | None = None


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario; compare two by ``digest`` (a hash of everything but the paths)."""

    duration_s: float
    initial: Initial
    loop: bool
    inputs: dict[str, Trajectory]
    source: str = ""
    description: str = ""
    digest: str = field(default="")
    #: the ``faults:`` entries as written (mappings); validated by the run that applies them
    #: (:mod:`hil.runner.faults`: the catalogues live in ``hil.can`` and ``hil.io``)
    faults: tuple[Any, ...] = ()

    def compile(self) -> CompiledScenario:
        """The flat-array form for njit loops (see :mod:`hil.scenario.compiled`)."""
        return CompiledScenario.from_scenario(self)

    def sample(self, t_s: Any) -> np.ndarray:
        """All inputs at the times ``t_s`` (1-D, s): shape ``(len(t_s), N_INPUTS)``, NaN = not given.

        The numpy reference of :func:`sample_into`; applies ``loop``.
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        if self.loop:
            t = np.mod(t, self.duration_s)
        out = np.full((t.size, N_INPUTS), np.nan)
        for i, name in enumerate(SCENARIO_INPUTS):
            traj = self.inputs.get(name)
            if traj is not None:
                out[:, i] = traj.sample(t)
        return out

    def value_at(self, name: str, t_s: float, default: float = float("nan")) -> float:
        """One input at ``t_s`` (loop applied), or ``default`` when the scenario does not give it."""
        traj = self.inputs.get(name)
        if traj is None:
            if name not in SPEC_BY_NAME:
                raise KeyError(f"unknown scenario input {name!r} (known: {', '.join(SCENARIO_INPUTS)})")
            return default
        return traj.at(float(np.mod(t_s, self.duration_s)) if self.loop else t_s)


def _parse_initial(value: Any, origin: str) -> Initial:
    if value is None or value == "none":
        return Initial("none")
    if value == "steady":
        return Initial("steady")
    if isinstance(value, dict):
        for key in value:
            if key not in _INITIAL_STATE:
                raise ScenarioError(f"{origin}: initial.{key}: unknown key "
                                    f"(known keys here: {', '.join(_INITIAL_STATE)})")
        got = {}
        for key, spec in _INITIAL_STATE.items():
            if key not in value:
                raise ScenarioError(f"{origin}: initial.{key}: missing key ({spec.describe()})")
            if not spec.check_scalar(value[key]):
                raise scenario_error(origin, f"initial.{key}", spec.describe(), value[key])
            got[key] = float(value[key])
        return Initial("state", got["speed_rpm"], got["map_kpa"])
    raise scenario_error(origin, "initial", "steady, none or {speed_rpm: .., map_kpa: ..}", value)


def _parse_inputs(value: Any, origin: str, base_dir: Path) -> dict[str, Trajectory]:
    if not isinstance(value, dict):
        raise scenario_error(origin, "inputs", "a mapping of input names", value)
    for name in value:
        if name not in SPEC_BY_NAME:
            raise ScenarioError(f"{origin}: inputs.{name}: unknown input "
                                f"(known inputs: {', '.join(SCENARIO_INPUTS)})")
    if "throttle_deg" not in value:
        raise ScenarioError(f"{origin}: inputs.throttle_deg: missing key (the throttle angle is "
                            f"required: {SPEC_BY_NAME['throttle_deg'].range.describe()})")
    for a, b in EXCLUSIVE_INPUTS:
        if a in value and b in value:
            raise ScenarioError(f"{origin}: inputs.{b}: expected either {a} or {b}, got both")
    inputs = {}
    for spec in INPUT_SPECS:  # catalogue order, whatever the file's order
        if spec.name in value:
            inputs[spec.name] = parse_input(spec.name, value[spec.name], spec.range, origin,
                                            base_dir)
    inputs.setdefault("load_torque_nm", Trajectory.constant("load_torque_nm", 0.0))
    return inputs


def _digest(duration_s: float, initial: Initial, loop: bool, inputs: dict[str, Trajectory],
            description: str) -> str:
    blob = {
        "duration_s": duration_s,
        "initial": [initial.mode, initial.speed_rpm, initial.map_kpa],
        "loop": loop,
        "description": description,
        "inputs": {k: [v.t_s.tolist(), v.values.tolist()] for k, v in inputs.items()},
    }
    return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


def parse_scenario(tree: Any, origin: str = "<scenario>", base_dir: str | Path = ".") -> Scenario:
    """Validate a scenario already loaded from YAML (a mapping); see the module docstring.

    :param origin: the name used in error messages (the file path).
    :param base_dir: where ``csv:`` paths are resolved from.
    :raises ScenarioError: ``<origin>: <key.path>: expected <what>, got <value>``.
    """
    if not isinstance(tree, dict):
        raise scenario_error(origin, "<top level>", "a mapping of keys", tree)
    for key in tree:
        if key not in TOP_LEVEL_KEYS:
            raise ScenarioError(f"{origin}: {key}: unknown key "
                                f"(known keys here: {', '.join(TOP_LEVEL_KEYS)})")
    for key in ("duration_s", "inputs"):
        if key not in tree:
            raise ScenarioError(f"{origin}: {key}: missing key")
    duration_spec = Num(0.0, lo_open=True, unit="s")
    if not duration_spec.check_scalar(tree["duration_s"]):
        raise scenario_error(origin, "duration_s", duration_spec.describe(), tree["duration_s"])
    duration_s = float(tree["duration_s"])
    loop = tree.get("loop", False)
    if not isinstance(loop, bool):
        raise scenario_error(origin, "loop", "true or false", loop)
    description = tree.get("description", "")
    if not isinstance(description, str):
        raise scenario_error(origin, "description", "a string", description)
    initial = _parse_initial(tree.get("initial", "steady"), origin)
    inputs = _parse_inputs(tree["inputs"], origin, Path(base_dir))
    faults = tree.get("faults") or []
    if not isinstance(faults, list) or not all(isinstance(e, dict) for e in faults):
        raise scenario_error(origin, "faults", "a list of fault entries (mappings with at_s, "
                             "target, kind; docs/faults.md)", faults)
    digest = _digest(duration_s, initial, loop, inputs, description.strip())
    if faults:  # a fault-free scenario keeps the digest it had before faults existed
        blob = json.dumps([digest, faults], sort_keys=True, default=str)
        digest = hashlib.sha256(blob.encode()).hexdigest()[:16]
    return Scenario(
        duration_s=duration_s,
        initial=initial,
        loop=loop,
        inputs=inputs,
        source=origin,
        description=description.strip(),
        digest=digest,
        faults=tuple(faults),
    )


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file: a path, or a shipped name such as ``paper_tipin``.

    :raises ScenarioError: on unreadable or invalid YAML, unknown keys or inputs, bad values,
        non-increasing times, negative durations or wrong shapes; the message names the file,
        the key path, the value and what was expected.
    :raises FileNotFoundError: when ``path`` is neither a file nor a shipped scenario.
    """
    file = scenario_path(str(path))
    try:
        tree = read_yaml(file, kind="scenario")
    except ConfigError as err:
        raise ScenarioError(str(err)) from err
    return parse_scenario(tree, str(file), file.parent)
