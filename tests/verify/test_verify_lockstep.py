"""``hil test`` in lockstep: verdicts, reports, logs, exit codes, reproducibility, the pytest plugin.

Real lockstep runs of short cases (the reference ECU on the virtual bus in virtual time).
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import can
import pytest

from hil.cli import main
from hil.verify.prepare import Settings
from hil.verify.suite import load_cases, run_cases

CASES = """\
hil_test: 1
cases:
  - name: steady
    scenario: {duration_s: 0.6, initial: steady, inputs: {throttle_deg: 10.0, load_torque_nm: 56.6}}
    expect:
      - {signal: af_port, within: [13.5, 15.7], during: [0.2, 0.6]}
      - {signal: spark_adv_deg, relative_to: spark_mbt_deg, within: [-1.5, 1.5], during: [0.2, 0.6]}
      - {event: ecu_online, within_s: 0.02, after_s: 0.0}
      - {event: fail_safe_entered, absent: true}
      - {counter: can.rx.ECU_Command.accepted, min: 110}
      - {counter: can.rx.ECU_Command.stale_counter, max: 0}
  - name: later_in_real_time
    clock: realtime
    scenario: idle
    expect: [{event: engine_stalled, absent: true}]
  - name: needs_diagnosis
    excluded: the ECU reports no DTCs yet
    scenario: idle
    expect: [{dtc: P0107, absent: true}]
"""


@pytest.fixture
def case_file(tmp_path: Path) -> Path:
    path = tmp_path / "cases.yaml"
    path.write_text(CASES)
    return path


def junit_cases(path: Path) -> dict[str, ET.Element]:
    root = ET.parse(path).getroot()
    return {str(tc.get("name")): tc for tc in root.iter("testcase")}


def test_pass_reports_and_logs(case_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = main(["test", str(case_file), "--junit", str(tmp_path / "j.xml"), "--html",
                 str(tmp_path / "r.html"), "--out-dir", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "PASS    steady" in text and "SKIPPED later_in_real_time" in text
    assert "excluded from the default run: the ECU reports no DTCs yet" in text
    cases = junit_cases(tmp_path / "j.xml")
    assert cases["steady"].find("failure") is None and cases["steady"].find("error") is None
    assert cases["later_in_real_time"].find("skipped") is not None
    assert (out / "steady" / "log.csv").exists()
    frames = list(can.LogReader(str(out / "steady" / "bus.blf")))
    ids = {m.arbitration_id for m in frames}
    assert {0x100, 0x200} <= ids or len(ids) >= 3  # sensor frames and the ECU's commands
    assert frames[0].timestamp < 0.01 and frames[-1].timestamp <= 0.6  # virtual time
    assert (tmp_path / "r.html").read_text().count("data:image/png;base64,") == 1


def test_miscalibrated_ecu_fails_with_reasons(case_file: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["test", str(case_file), "-k", "steady", "--set", "ecu.injector.flow_g_s=3.25",
                 "--junit", str(tmp_path / "j.xml"), "--out-dir", str(tmp_path / "out"),
                 "--no-progress"])
    text = capsys.readouterr().out
    assert code == 1
    failure = junit_cases(tmp_path / "j.xml")["steady"].find("failure")
    assert failure is not None
    message = failure.get("message", "")
    assert message.startswith("expect[0] (signal af_port): af_port = 1")
    assert "is above 15.7 (within [13.5, 15.7] during [0.2, 0.6] s)" in message
    assert "FAIL    steady" in text


def test_same_seed_same_verdicts_in_parallel_and_serial(case_file: Path, tmp_path: Path) -> None:
    cases = load_cases([str(case_file)])
    mis = Settings(overrides=("ecu.injector.flow_g_s=3.25",), out_dir=str(tmp_path / "a"))
    a = run_cases(cases, mis, workers=2, progress=False)
    b = run_cases(cases, Settings(overrides=mis.overrides, out_dir=str(tmp_path / "b")),
                  workers=1, progress=False)
    assert [r.verdict for r in a] == [r.verdict for r in b] == ["fail", "skipped", "skipped"]
    assert [o.message for o in a[0].outcomes] == [o.message for o in b[0].outcomes]
    assert (tmp_path / "a" / "steady" / "log.csv").read_bytes() == \
        (tmp_path / "b" / "steady" / "log.csv").read_bytes()


def test_a_bad_fault_entry_is_an_error_naming_it(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "f.yaml"
    path.write_text("hil_test: 1\ncases:\n  - name: f\n    scenario: idle\n    duration_s: 0.2\n"
                    "    faults: [{sensor: map, mode: open_circuit, at_s: 0.1}]\n"
                    "    expect: [{event: engine_stalled, absent: true}]\n")
    code = main(["test", str(path), "--out-dir", str(tmp_path / "o"), "--no-progress",
                 "--junit", str(tmp_path / "j.xml")])
    assert code == 1
    error = junit_cases(tmp_path / "j.xml")["f"].find("error")
    assert error is not None and error.get("message") == (
        "the run stopped: ConfigError: faults[0]: missing key 'target'")
    assert "ERROR   f" in capsys.readouterr().out


def test_config_error_in_a_case_is_a_usage_error(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("hil_test: 1\ncases:\n  - name: b\n    scenario: idle\n"
                    "    set: {ecu.injector.flow: 3}\n    expect: [{event: x, absent: true}]\n")
    assert main(["test", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: case 'b': set: --set: ecu.injector.flow: unknown key" in err


def test_pytest_plugin_collects_case_files(case_file: Path, tmp_path: Path) -> None:
    (tmp_path / "not_a_case.yaml").write_text("duration_s: 1.0\ninputs: {throttle_deg: 5}\n")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", str(tmp_path), "-p", "no:cacheprovider", "-q", "-rs",
         "--junitxml", str(tmp_path / "p.xml"), "--hil-out-dir", str(tmp_path / "po"),
         "-o", "addopts=", "--rootdir", str(tmp_path)],
        check=False, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed, 2 skipped" in proc.stdout
    cases = junit_cases(tmp_path / "p.xml")
    assert set(cases) == {"steady", "later_in_real_time", "needs_diagnosis"}
    failing = subprocess.run(
        [sys.executable, "-m", "pytest", str(case_file), "-p", "no:cacheprovider", "-q",
         "--hil-set", "ecu.injector.flow_g_s=3.25", "--hil-out-dir", str(tmp_path / "pf"),
         "-o", "addopts=", "--rootdir", str(tmp_path)],
        check=False, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert failing.returncode == 1
    assert "fail: expect[0] (signal af_port): af_port = 1" in failing.stdout
    assert "Traceback" not in failing.stdout
