"""Bad scenarios raise ScenarioError naming the file, the key path, the value and the expectation.

The messages are asserted exactly (cantools' ``test_encode_signal_strict`` style).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hil.errors import ScenarioError
from hil.scenario import load_scenario, parse_scenario

OK_INPUTS: dict[str, Any] = {"throttle_deg": 5.0}
KNOWN = ("throttle_deg, load_torque_nm, ambient_pressure_kpa, ambient_temperature_k, iac_pct, "
         "egr_pct, spark_adv_deg, soi_to_ivc_deg, target_af, injector_pw_ms")
SEGS = "one of {value, hold_s}, {value, until_s}, {ramp_to, rate_per_s}, {ramp_to, ramp_s}"


def inputs(**kw: Any) -> dict[str, Any]:
    return {"duration_s": 3.0, "inputs": {**OK_INPUTS, **kw}}


CASES = [
    # top level
    ({"duration_s": 1.0, "inputs": OK_INPUTS, "seed": 3},
     "s.yaml: seed: unknown key (known keys here: description, duration_s, faults, initial, inputs, loop)"),
    ({"inputs": OK_INPUTS}, "s.yaml: duration_s: missing key"),
    ({"duration_s": -1.0, "inputs": OK_INPUTS},
     "s.yaml: duration_s: expected a number > 0 s, got -1.0"),
    ({"duration_s": "3 s", "inputs": OK_INPUTS},
     "s.yaml: duration_s: expected a number > 0 s, got '3 s'"),
    ({"duration_s": 1.0, "inputs": OK_INPUTS, "loop": "yes"},
     "s.yaml: loop: expected true or false, got 'yes'"),
    ([1, 2], "s.yaml: <top level>: expected a mapping of keys, got [1, 2]"),
    ({"duration_s": 1.0, "inputs": [5.0]},
     "s.yaml: inputs: expected a mapping of input names, got [5.0]"),
    # initial
    ({**inputs(), "initial": "warm"},
     "s.yaml: initial: expected steady, none or {speed_rpm: .., map_kpa: ..}, got 'warm'"),
    ({**inputs(), "initial": {"speed_rpm": 800}},
     "s.yaml: initial.map_kpa: missing key (a number >= 2 and <= 150 kPa)"),
    ({**inputs(), "initial": {"speed_rpm": -5, "map_kpa": 30}},
     "s.yaml: initial.speed_rpm: expected a number >= 0 and <= 10000 rpm, got -5"),
    ({**inputs(), "initial": {"speed_rpm": 800, "map_kpa": 30, "temp": 1}},
     "s.yaml: initial.temp: unknown key (known keys here: speed_rpm, map_kpa)"),
    # input names
    ({"duration_s": 1.0, "inputs": {"throttle_deg": 5.0, "throttle": 5.0}},
     f"s.yaml: inputs.throttle: unknown input (known inputs: {KNOWN})"),
    ({"duration_s": 1.0, "inputs": {"load_torque_nm": 5.0}},
     "s.yaml: inputs.throttle_deg: missing key (the throttle angle is required: "
     "a number >= 0 and <= 90 deg)"),
    (inputs(target_af=14.6, injector_pw_ms=3.0),
     "s.yaml: inputs.injector_pw_ms: expected either target_af or injector_pw_ms, got both"),
    # constants and points
    (inputs(throttle_deg=95.0),
     "s.yaml: inputs.throttle_deg: expected a number >= 0 and <= 90 deg, got 95.0"),
    (inputs(throttle_deg=True),
     "s.yaml: inputs.throttle_deg: expected a constant (a number >= 0 and <= 90 deg), a list of "
     "[time_s, value] pairs, or a mapping with one of csv, segments, steps, got True"),
    (inputs(throttle_deg=[]),
     "s.yaml: inputs.throttle_deg: expected a non-empty list of [time_s, value] pairs, got []"),
    (inputs(throttle_deg=[[0.0, 5.0], [1.0]]),
     "s.yaml: inputs.throttle_deg[1]: expected a [time_s, value] pair, got [1.0]"),
    (inputs(throttle_deg=[[0.0, 5.0], [1.0, 5.0], [1.0, 20.0]]),
     "s.yaml: inputs.throttle_deg[2][0]: expected a time > 1 s (times must increase), got 1.0"),
    (inputs(throttle_deg=[[0.0, 5.0], [2.0, 5.0], [1.0, 20.0]]),
     "s.yaml: inputs.throttle_deg[2][0]: expected a time > 2 s (times must increase), got 1.0"),
    (inputs(throttle_deg=[[-1.0, 5.0]]),
     "s.yaml: inputs.throttle_deg[0][0]: expected a number >= 0 s, got -1.0"),
    (inputs(load_torque_nm=[[0.0, 5.0], [1.0, float("nan")]]),
     "s.yaml: inputs.load_torque_nm[1][1]: expected a number >= -1000 and <= 1000 N m, got nan"),
    # mapping forms
    (inputs(throttle_deg={"steps": [[0, 1]], "segments": []}),
     "s.yaml: inputs.throttle_deg: expected a constant (a number >= 0 and <= 90 deg), a list of "
     "[time_s, value] pairs, or a mapping with one of csv, segments, steps, got "
     "{'steps': [[0, 1]], 'segments': []}"),
    (inputs(throttle_deg={"steps": [[0, 1]], "rate": 3}),
     "s.yaml: inputs.throttle_deg.rate: unknown key (known keys here: steps)"),
    (inputs(throttle_deg={"steps": [[0, 1], [0, 2]]}),
     "s.yaml: inputs.throttle_deg.steps[1][0]: expected a time > 0 s (times must increase), "
     "got 0.0"),
    (inputs(throttle_deg={"segments": [{"hold_s": 1.0}]}),
     "s.yaml: inputs.throttle_deg.segments[0]: expected a first segment that sets value, "
     "got {'hold_s': 1.0}"),
    (inputs(throttle_deg={"segments": [{"value": 5, "hold_s": -1.0}]}),
     "s.yaml: inputs.throttle_deg.segments[0].hold_s: expected a number >= 0 s, got -1.0"),
    (inputs(throttle_deg={"segments": [{"value": 5, "hold_s": 2.0}, {"until_s": 1.0}]}),
     "s.yaml: inputs.throttle_deg.segments[1].until_s: expected a number >= 2 s, got 1.0"),
    (inputs(throttle_deg={"segments": [{"value": 5}, {"ramp_to": 20, "rate_per_s": 0}]}),
     "s.yaml: inputs.throttle_deg.segments[1].rate_per_s: expected a number > 0 per s, got 0"),
    (inputs(throttle_deg={"segments": [{"value": 5}, {"ramp_to": 20}]}),
     f"s.yaml: inputs.throttle_deg.segments[1]: expected {SEGS}, got {{'ramp_to': 20}}"),
    (inputs(throttle_deg={"segments": [{"value": 5}, {"ramp_to": 20, "hold_s": 1}]}),
     f"s.yaml: inputs.throttle_deg.segments[1]: expected {SEGS}, got {{'ramp_to': 20, 'hold_s': 1}}"),
    (inputs(throttle_deg={"segments": [{"value": 5, "hold": 1}]}),
     "s.yaml: inputs.throttle_deg.segments[0].hold: unknown key (known keys here: hold_s, "
     "ramp_s, ramp_to, rate_per_s, until_s, value)"),
    (inputs(throttle_deg={"segments": [{"value": 5}, {"ramp_to": 95, "ramp_s": 1}]}),
     "s.yaml: inputs.throttle_deg.segments[1].ramp_to: expected a number >= 0 and <= 90 deg, "
     "got 95"),
    (inputs(throttle_deg={"segments": ["hold"]}),
     "s.yaml: inputs.throttle_deg.segments[0]: expected a segment mapping, got 'hold'"),
    (inputs(throttle_deg={"csv": "x.csv", "column": "t"}),
     "s.yaml: inputs.throttle_deg.column: unknown key (known keys here: csv, offset, scale, "
     "time_column, value_column)"),
    (inputs(throttle_deg={"csv": "x.csv"}),
     "s.yaml: inputs.throttle_deg.value_column: expected a non-empty string, got None"),
]


@pytest.mark.parametrize(("tree", "message"), CASES)
def test_exact_message(tree: Any, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(tree, "s.yaml")
    assert str(info.value) == message


def test_errors_are_value_errors_too() -> None:
    with pytest.raises(ValueError):
        parse_scenario({"inputs": OK_INPUTS}, "s.yaml")


@pytest.mark.parametrize(("csv_text", "message"), [
    ("t,x\n0,1\n1,oops\n", "{csv}: line 3: x: expected a finite number, got 'oops'"),
    ("t,x\n0,1\n1,2\n1,3\n", "{csv}: line 4: t: expected a time > 1 s (times must increase), "
                             "got 1.0"),
    ("# c\nt,x\n0,1\n1,99\n", "{csv}: line 4: x: expected a number >= 0 and <= 90 deg, got 99.0"),
    ("t,x\n0,1\n1,2,3\n", "{csv}: line 3: expected 2 fields, got 3"),
    ("t,x\n-1,1\n", "{csv}: line 2: t: expected a number >= 0 s, got -1.0"),
    ("t,x\n", "{csv}: expected at least one data row, got none"),
    ("", "{csv}: expected a header row, got an empty file"),
    ("t,y\n0,1\n", "{scn}: inputs.throttle_deg.value_column: expected a column of {csv} (t, y), "
                   "got 'x'"),
])
def test_csv_trace_errors(tmp_path: Path, csv_text: str, message: str) -> None:
    csv_path = tmp_path / "tr.csv"
    csv_path.write_text(csv_text)
    scn = tmp_path / "s.yaml"
    scn.write_text("duration_s: 1.0\ninputs:\n  throttle_deg: "
                   "{csv: tr.csv, time_column: t, value_column: x}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(scn)
    assert str(info.value) == message.format(csv=csv_path.resolve(), scn=scn)


def test_missing_csv_and_bad_yaml(tmp_path: Path) -> None:
    scn = tmp_path / "s.yaml"
    scn.write_text("duration_s: 1.0\ninputs:\n  throttle_deg: {csv: nope.csv, value_column: x}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(scn)
    assert str(info.value) == (f"{scn}: inputs.throttle_deg.csv: expected a readable CSV file, "
                               f"got '{(tmp_path / 'nope.csv').resolve()}' (No such file or directory)")
    scn.write_text("duration_s: [1.0\n")
    with pytest.raises(ScenarioError, match=r"s\.yaml: invalid YAML at line 2, column 1"):
        load_scenario(scn)
