"""Target, ECU and a third-party reader as three processes over ``udp_multicast`` in a private netns.

One namespace run (module fixture): ``python -m can.logger`` records the bus, ``hil ecu`` runs the
reference ECU and ``hil run`` the target for 3 s of paper_tipin, all on the multicast group
:data:`netns.GROUP` inside ``unshare -n`` (see :mod:`.netns`; nothing is opened outside it).
"""

from __future__ import annotations

import json
from typing import Any

import can
import numpy as np
import pytest

from hil.testing import netns

from .conftest import ENV, PYTHON, RING_OVERRIDE, cantools_decode, events_of, figures, read_log

pytestmark = [
    pytest.mark.netns,
    pytest.mark.slow,
    pytest.mark.skipif(netns.netns_unavailable_reason() is not None,
                       reason=f"no private network namespace: {netns.netns_unavailable_reason()}"),
]

DURATION_S = 3.0
BUS = f"-i udp_multicast -c {netns.GROUP}"

SCRIPT = f"""\
set -m   # job control: background jobs keep SIGINT (can.logger stops on KeyboardInterrupt)
wait_for() {{  # file, text, seconds
  for _ in $(seq 1 $(( $3 * 10 ))); do grep -q "$2" "$1" 2>/dev/null && return 0; sleep 0.1; done
  echo "timeout waiting for '$2' in $1" >&2; cat "$1" >&2 || true; return 1
}}
{PYTHON} -m can.logger {BUS} -f bus.log > logger.out 2>&1 &
LOGGER=$!
{PYTHON} -m hil ecu {BUS} --duration 120 > ecu.out 2>&1 &
ECU=$!
wait_for logger.out "Connected to" 60
wait_for ecu.out "hil ecu:" 60
sleep 0.5
RC=0
{PYTHON} -m hil run {BUS} --duration {DURATION_S} --report report.json --log log.csv \\
    --set {RING_OVERRIDE} > run.out 2> run.err || RC=$?
kill -TERM $ECU; kill -INT $LOGGER
wait $ECU || echo "ecu exit $?" >&2
wait $LOGGER || echo "logger exit $?" >&2
exit $RC
"""


@pytest.fixture(scope="module")
def netns_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run the three processes in one namespace; keep report, logs and the bus log."""
    tmp = tmp_path_factory.mktemp("netns")
    proc = netns.run_in_netns(SCRIPT, cwd=tmp, env=ENV, timeout_s=240)
    outputs = {name: (tmp / name).read_text() if (tmp / name).exists() else ""
               for name in ("run.out", "run.err", "ecu.out", "logger.out")}
    assert proc.returncode == 0, (proc.stdout, proc.stderr, outputs)
    report = json.loads((tmp / "report.json").read_text())
    print(f"\nudp_multicast in netns: {figures(report)}\n{outputs['ecu.out'].strip()}")
    return {"report": report, "log": read_log(tmp / "log.csv"), "tmp": tmp, "out": outputs}


def test_commands_accepted_no_fail_safe_after_start(netns_run: dict[str, Any]) -> None:
    report = netns_run["report"]
    rx = report["can"]["rx"]["ECU_Command"]
    expected = DURATION_S / 5e-3
    assert rx["accepted"] >= 0.9 * expected
    assert rx["accepted"] >= 0.98 * rx["received"]
    # the target opens its socket after prepare(), so its first tick may come before the first
    # command (fail-safe at t = 0, left within a command period or two); none after that
    entered = events_of(report, "fail_safe_entered")
    assert len(entered) <= 1
    assert all(e["t_s"] < 0.02 for e in entered), entered
    # a timeout is counted only across a stall of the target itself (>= 15 ms without a tick is
    # >= 30 missed releases, always a real-time violation) - see test_rt_receiver_semantics.py
    violations = report["counters"]["rt_violations"] + report["startup"]["counters"]["rt_violations"]
    assert report["can"]["command_timeouts"] <= violations
    left = events_of(report, "fail_safe_left")
    assert len(left) == len(entered)
    assert all(e["t_s"] < 0.05 for e in left), left
    log = netns_run["log"]
    assert np.all(log["fail_safe"][log["time_s"] > 0.05] == 0.0)
    assert report["run"]["stop_reason"] == "duration"
    # the ECU process ran and said so on its way out
    assert "hil ecu: stopped: cycles " in netns_run["out"]["ecu.out"]


def test_deadlines_with_the_ecu_in_another_process(netns_run: dict[str, Any]) -> None:
    report = netns_run["report"]
    ticks = report["run"]["ticks_executed"]
    assert ticks >= 0.95 * DURATION_S / 5e-4
    assert report["counters"]["overrun_count"] <= 0.02 * ticks  # generous: a shared VM


def _bus_log(netns_run: dict[str, Any]) -> list[can.Message]:
    path = netns_run["tmp"] / "bus.log"
    assert path.exists(), netns_run["out"]["logger.out"]
    return list(can.LogReader(str(path)))


@pytest.mark.parametrize(("frame_id", "period_s"), [(0x100, 5e-3), (0x101, 10e-3), (0x200, 5e-3)])
def test_third_party_reader_sees_dbc_periods(netns_run: dict[str, Any], frame_id: int,
                                             period_s: float) -> None:
    msgs = [m for m in _bus_log(netns_run) if m.arbitration_id == frame_id]
    stamps = np.array([m.timestamp for m in msgs])
    if frame_id != 0x200:
        # the target's sensor frames: all of them, over the run
        assert len(msgs) == pytest.approx(DURATION_S / period_s, rel=0.05)
    period = np.diff(stamps)
    # kernel receive stamps of a UDP socket: the median is the period, within 2 %
    assert float(np.median(period)) == pytest.approx(period_s, rel=0.02)
    # and nearly all intervals are near it (host stalls produce a few outliers)
    near = np.abs(period - period_s) < 0.5 * period_s
    assert near.mean() > 0.9


def test_cantools_decodes_plausible_values(netns_run: dict[str, Any]) -> None:
    msgs = _bus_log(netns_run)
    # the ECU runs before and after the target: keep what was on the bus during the run (once
    # the ECU has seen sensor frames; before that it commands 0 ms)
    sensor_t = [m.timestamp for m in msgs if m.arbitration_id == 0x100]
    msgs = [m for m in msgs if sensor_t[0] + 0.02 <= m.timestamp <= sensor_t[-1]]
    decoded = cantools_decode(msgs)  # the cantools command line tool, on the logger's frames
    assert len(decoded) == len(msgs)
    engine1 = [v for name, v in decoded if name == "HIL_Engine1"]
    engine2 = [v for name, v in decoded if name == "HIL_Engine2"]
    cmds = [v for name, v in decoded if name == "ECU_Command"]
    assert engine1 and engine2 and cmds
    rpm = np.array([d["EngineSpeed"] for d in engine1])
    map_kpa = np.array([d["ManifoldPressure"] for d in engine1])
    assert np.all((rpm > 500.0) & (rpm < 7000.0))
    assert np.all((map_kpa > 10.0) & (map_kpa < 105.0))
    # the tip-in is visible on the wire: ~2500 rpm at first, > 3500 rpm on the 20 deg plateau
    assert rpm[0] == pytest.approx(2520.0, rel=0.05)
    assert rpm.max() > rpm[0] + 1000.0
    baro = np.array([d["BaroPressure"] for d in engine2])
    assert np.all(np.abs(baro - 101.3) < 2.0)
    coolant = np.array([d["CoolantTemp"] for d in engine2])
    assert np.all((coolant > 0.0) & (coolant < 130.0))
    pw = np.array([d["InjectorPulseWidth"] for d in cmds])
    assert len(cmds) == pytest.approx(DURATION_S / 5e-3, rel=0.05)
    assert np.all(pw > 1.0) and pw.max() < 30.0
