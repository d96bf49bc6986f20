"""Case files: what is accepted, and the exact error for what is not (file, case, entry, key)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hil.errors import ConfigError
from hil.verify.spec import collect_files, load_case_file

GOOD = """\
hil_test: 1
cases:
  - name: a
    scenario: paper_tipin
    set: {ecu.ego.enabled: true}
    expect:
      - {signal: af_port, within: [12.0, 40.0], during: [1.0, 1.5], realtime: {within: [11.0, 41.0]}}
      - {signal: af_port, settles_to: [14.0, 15.0], within_s: 0.5, after_s: 2.0}
      - {event: fail_safe_entered, absent: true}
      - {dtc: P0107, absent: true}
      - {counter: can.rx.ECU_Command.accepted, min: 10}
      - {report: counters.overrun_count, max: 5}
"""


def write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_file_parses(tmp_path: Path) -> None:
    (case,) = load_case_file(write(tmp_path, GOOD))
    assert case.name == "a" and case.ecu == "ams" and case.seed == 0 and case.clock == "any"
    assert case.overrides == ("ecu.ego.enabled=true",)
    kinds = [e.kind for e in case.expectations]
    assert kinds == ["signal", "signal", "event", "dtc", "counter", "report"]
    band = case.expectations[0]
    assert band.for_clock(False)["within"] == [12.0, 40.0]
    assert band.for_clock(True)["within"] == [11.0, 41.0]


@pytest.mark.parametrize(("entry", "message"), [
    ("{signal: af_port, within: [15.0, 14.0]}",
     "expect[1].within: expected lo <= hi, got [15.0, 14.0]"),
    ("{signal: af_port, within: 14}",
     "expect[1].within: expected a list [lo, hi] of two numbers, got 14"),
    ("{signal: af_port, within: [1, 2], color: red}",
     "expect[1].color: expected one of the keys of a signal expectation (signal, relative_to, "
     "within, during, settles_to, within_s, after_s, after_event, until_s, max, min, overshoot_pct, "
     "target, realtime, name), got an unknown key"),
    ("{signal: af_port, settles_to: [14, 15], within_s: 1}",
     "expect[1]: expected one of after_s or after_event, got both or neither"),
    ("{event: fail_safe_entered, within_s: 0.015}",
     "expect[1]: expected one of of_event or after_s with within_s, got both or neither"),
    ("{event: x, count: -1}", "expect[1].count: expected an integer >= 0, got -1"),
    ("{dtc: P0107}", "expect[1]: expected one of present: true or absent: true, got both or neither"),
    ("{signal: a, event: b}",
     "expect[1]: expected exactly one of the keys signal, event, dtc, counter, report, "
     "got signal, event in ['event', 'signal']"),
    ("{signal: af_port, within: [1, 2], realtime: {max: 3}}",
     "expect[1].realtime: expected one of within, settles_to, max/min, overshoot_pct, "
     "got within, max"),
])
def test_bad_expectation_names_file_case_entry_key(tmp_path: Path, entry: str, message: str) -> None:
    text = f"""\
hil_test: 1
cases:
  - name: ok
    scenario: idle
    expect: [{{signal: af_port, max: 20}}]
  - name: broken
    scenario: idle
    expect:
      - {{signal: af_port, max: 20}}
      - {entry}
"""
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_case_file(path)
    assert str(info.value) == f"{path}: case 'broken' (cases[1]): {message}"


@pytest.mark.parametrize(("case", "message"), [
    ("{name: x, scenario: idle, expect: [], ecu: ams}",
     "expect: expected a non-empty list of expectations, got []"),
    ("{name: x, scenario: idle, expect: [{event: a, present: true}], ecu: diesel}",
     "ecu: expected ams | speed-density | none, got 'diesel'"),
    ("{name: x, scenario: idle, expect: [{event: a, present: true}], seed: 1.5}",
     "seed: expected an integer, got 1.5"),
    ("{name: x, scenario: idle, expect: [{event: a, present: true}], speed: 3}",
     "speed: expected one of the keys name, description, scenario, ecu, seed, clock, "
     "duration_s, set, faults, expect, excluded, ecu_silence, got an unknown key"),
    ("{name: x, expect: [{event: a, present: true}]}", "scenario: expected this key, got nothing"),
])
def test_bad_case_keys(tmp_path: Path, case: str, message: str) -> None:
    path = write(tmp_path, f"hil_test: 1\ncases:\n  - {case}\n")
    with pytest.raises(ConfigError) as info:
        load_case_file(path)
    assert str(info.value) == f"{path}: case 'x' (cases[0]): {message}"


def test_marker_and_duplicates(tmp_path: Path) -> None:
    path = write(tmp_path, "cases: []\n")
    with pytest.raises(ConfigError, match=r"hil_test: expected the marker 'hil_test: 1'"):
        load_case_file(path)
    dup = write(tmp_path, "hil_test: 1\ncases:\n" + "  - {name: x, scenario: idle, expect: "
                "[{event: a, present: true}]}\n" * 2, "dup.yaml")
    with pytest.raises(ConfigError) as info:
        load_case_file(dup)
    assert str(info.value) == (f"{dup}: case 'x' (cases[1]): name: expected a name unique in "
                               "the file, got a second 'x'")


def test_folders_keep_only_marked_files(tmp_path: Path) -> None:
    write(tmp_path, GOOD, "b.yaml")
    write(tmp_path, "duration_s: 1\ninputs: {throttle_deg: 5}\n", "scenario.yaml")
    (tmp_path / "sub").mkdir()
    write(tmp_path / "sub", GOOD, "a.yaml")
    assert [p.name for p in collect_files([tmp_path])] == ["b.yaml", "a.yaml"]
    with pytest.raises(FileNotFoundError, match="no such test-case file or folder"):
        collect_files([tmp_path / "missing.yaml"])


def test_shipped_suite_is_valid() -> None:
    files = collect_files([Path(__file__).resolve().parents[2] / "configs" / "testcases"])
    cases = [c for f in files for c in load_case_file(f)]
    assert len([c for c in cases if not c.excluded]) >= 12
    assert not [c.name for c in cases if c.excluded]  # the diagnosis cases run since it exists
    assert {"dtc"} <= {e.kind for c in cases for e in c.expectations}


def test_scenario_copy_keeps_its_csv_files(tmp_path: Path) -> None:
    """A real-time case writes its scenario into the case folder: CSV inputs must still load."""
    from hil.scenario import load_scenario
    from hil.verify.prepare import with_absolute_files

    src = tmp_path / "src"
    src.mkdir()
    (src / "trace.csv").write_text("time_s,throttle_deg\n0,5\n1,20\n")
    tree = {"duration_s": 1.0, "inputs": {"throttle_deg": {
        "csv": "trace.csv", "time_column": "time_s", "value_column": "throttle_deg"}}}
    copy = tmp_path / "case" / "scenario.yaml"
    copy.parent.mkdir()
    copy.write_text(yaml.safe_dump(with_absolute_files(tree, src)))
    assert tree["inputs"]["throttle_deg"]["csv"] == str(src / "trace.csv")
    assert load_scenario(str(copy)).duration_s == 1.0
