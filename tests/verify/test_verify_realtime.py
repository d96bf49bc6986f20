"""``hil test --realtime``: the same case files against an ECU on a bus, in wall time.

- ``virtual`` bus, the reference ECU in a thread of this process (an "external" ECU: hil test
  does not start it), the CLI in this thread;
- ``udp_multicast`` inside a private network namespace, ``--with-reference-ecu``: hil test
  starts ``hil ecu`` as its own process, and the ECU-silence case stops it for a window;
- ``hil_shm`` (shared memory), ``--with-reference-ecu``, the whole shipped suite: runs as soon as
  the interface is registered with python-can.

Nothing here asserts a timing figure: the verdicts use the case files' real-time tolerances.
"""

from __future__ import annotations

import json
import os
import sys
import uuid
import xml.etree.ElementTree as ET
from importlib.metadata import entry_points
from pathlib import Path

import can
import pytest

from hil.cli import main
from hil.config import load_config
from hil.testing import netns

REPO = Path(__file__).resolve().parents[2]
SUITE = REPO / "configs" / "testcases"
RING = "realtime.record_ticks=40000"  # seconds-long runs: a small per-tick ring

CASE = """\
hil_test: 1
cases:
  - name: rt_tipin
    scenario: paper_tipin
    duration_s: 2.0
    expect:
      - {signal: speed_rpm, within: [1500, 7000], during: [0.5, 2.0]}   # ~2500 -> ~6150 rpm
      - {event: engine_stalled, absent: true}
      - {counter: can.rx.ECU_Command.accepted, min: 300}
      - {counter: can.rx.ECU_Command.bad_length, max: 0}
      # one stall of the shared host can hold the loop; the report counts, the case bounds it
      - {report: run.ticks_executed, min: 1000}
"""


def hil_shm_registered() -> bool:
    """python-can knows the ``hil_shm`` interface (built in, or a ``can.interface`` plugin)."""
    if "hil_shm" in getattr(can.interfaces, "BACKENDS", {}):
        return True
    return any(ep.name == "hil_shm" for ep in entry_points(group="can.interface"))


@pytest.mark.slow
def test_realtime_external_ecu_on_virtual_bus(tmp_path: Path) -> None:
    sys.path.insert(0, str(REPO / "tests"))
    try:
        from rt_integration.conftest import EcuThread
    finally:
        sys.path.pop(0)
    case_file = tmp_path / "case.yaml"
    case_file.write_text(CASE)
    # no digits at the end: python-can's BLF writer turns a channel name's trailing digits into
    # its 16-bit channel number (channel2int) and fails above 65535
    channel = f"hil-verify-rt-{uuid.uuid4().hex[:8]}-bus"
    previous = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)  # the ECU thread must get the GIL within a command period
    ecu = EcuThread(channel, load_config(overrides=[RING])).start()
    try:
        code = main(["test", "--realtime", "-i", "virtual", "-c", channel, str(case_file),
                     "--set", RING, "--out-dir", str(tmp_path / "out"),
                     "--junit", str(tmp_path / "rt.xml"), "--no-progress"])
    finally:
        ecu.kill()
        sys.setswitchinterval(previous)
    tc = ET.parse(tmp_path / "rt.xml").getroot().find("testsuite/testcase")
    assert tc is not None
    assert code == 0, ET.tostring(tc, encoding="unicode")
    props = {p.get("name"): p.get("value") for p in tc.iter("property")}
    assert props["clock"] == "realtime"
    out = tmp_path / "out" / "rt_tipin"
    assert {"log.csv", "bus.blf", "report.json"} <= {p.name for p in out.iterdir()}


NETNS_SCRIPT = """\
"$PYTHON" -m hil test --realtime --with-reference-ecu -i udp_multicast -c {group} \\
  {cases} --set {ring} --out-dir out --junit rt.xml --no-progress > stdout.txt 2> stderr.txt \\
  || echo "exit $?" >> stdout.txt
"""


@pytest.mark.slow
@pytest.mark.netns
@pytest.mark.skipif(netns.netns_unavailable_reason() is not None,
                    reason=f"no private network namespace: {netns.netns_unavailable_reason()}")
def test_realtime_reference_ecu_process_udp_multicast(tmp_path: Path) -> None:
    case_file = tmp_path / "case.yaml"
    case_file.write_text(CASE)
    cases = f"{case_file} {SUITE / 'fail_safe.yaml'}"
    env = {**os.environ, "PYTHON": sys.executable, "PYTHONUNBUFFERED": "1"}
    script = NETNS_SCRIPT.format(group=netns.GROUP, cases=cases, ring=RING)
    proc = netns.run_in_netns(script, cwd=tmp_path, env=env, timeout_s=600)
    stdout = (tmp_path / "stdout.txt").read_text() if (tmp_path / "stdout.txt").exists() else ""
    stderr = (tmp_path / "stderr.txt").read_text() if (tmp_path / "stderr.txt").exists() else ""
    assert proc.returncode == 0, proc.stderr
    assert "exit" not in stdout, stdout + stderr
    suite = ET.parse(tmp_path / "rt.xml").getroot().find("testsuite")
    assert suite is not None
    names = [tc.get("name") for tc in suite.findall("testcase")]
    assert names == ["rt_tipin", "fail_safe_on_ecu_silence"]
    assert suite.get("failures") == "0" and suite.get("errors") == "0", stdout
    assert (tmp_path / "out" / "fail_safe_on_ecu_silence" / "ecu.txt").exists()


@pytest.mark.slow
@pytest.mark.skipif(not hil_shm_registered(), reason="the hil_shm interface is not registered "
                    "with python-can yet (can.interfaces.BACKENDS / can.interface entry point)")
def test_realtime_cases_on_hil_shm_with_reference_ecu_process(tmp_path: Path) -> None:
    """The shipped cases that only real time can run (``clock: realtime``: the ECU falling
    silent and coming back, the bus contract with the deadline report), against the reference
    ECU as its own process on hil_shm. The cases that run on both clocks are the lockstep
    suite's (tests/verify/test_verify_lockstep.py) and, in real time, rt_tipin above."""
    channel = f"hil-verify-{uuid.uuid4().hex[:8]}-shm"  # no trailing digits (BLF channel2int)
    code = main(["test", "--realtime", "--with-reference-ecu", "-i", "hil_shm", "-c", channel,
                 str(SUITE / "fail_safe.yaml"), str(SUITE / "bus.yaml"), "--set", RING,
                 "--out-dir", str(tmp_path / "out"), "--junit", str(tmp_path / "rt.xml"),
                 "--no-progress"])
    suite = ET.parse(tmp_path / "rt.xml").getroot().find("testsuite")
    assert suite is not None
    failing = [(tc.get("name"), ET.tostring(tc, encoding="unicode")) for tc in suite.findall("testcase")
               if tc.find("failure") is not None or tc.find("error") is not None]
    assert code == 0 and not failing, failing
    ran = [tc.get("name") for tc in suite.findall("testcase") if tc.find("skipped") is None]
    assert ran == ["fail_safe_on_ecu_silence", "bus_health_realtime"]
    # one time base: the target stamped the harness's SIGSTOP/SIGCONT at its model time, so each
    # reaction comes after its cause in the report, whatever the host did to the wall clock
    report = json.loads((tmp_path / "out" / "fail_safe_on_ecu_silence" / "report.json").read_text())
    first = {}
    for e in report["events"]:
        first.setdefault(e["kind"], e)
    # at the first tick at or after the window's ends (a catching-up tick makes several steps)
    steps = 1 + load_config().get("realtime.overrun_policy.max_catchup_steps")
    assert 1.0 <= first["ecu_silent"]["t_s"] <= 1.0 + steps * 5e-4
    assert 1.5 <= first["ecu_resumed"]["t_s"] <= 1.5 + steps * 5e-4
    entered = [e["t_s"] for e in report["events"] if e["kind"] == "fail_safe_entered"]
    left = [e["t_s"] for e in report["events"] if e["kind"] == "fail_safe_left"]
    assert [t for t in entered if t >= 1.0] and [t for t in left if t >= 1.5]
