"""The report of a host too slow for its period (an emulated CPU), on a fake clock.

Under software emulation a tick of the target takes several periods: the loop executes a
fraction of its releases and catches the model up. The start-up window must stay the first
second of wall time (a tick count would swallow the whole run), the run must be reported
``valid: false`` with the reason, and every figure must stay a number a formatter can take.
An emulated guest also lacks host facts (no cpufreq governor: the null that ``hil demo``'s report
carried in scripts/test-vcan's VM): they are left out and named under ``absent`` with the reason.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import P_NS, FakeClock, FakeWork, make_settings

import hil.rt.privileges as privileges
from hil.cli import main
from hil.rt.report import build_report, render_summary, write_report
from hil.rt.scheduler import RealTimeLoop

RELEASES = 12_000  # 6 s at 0.5 ms
SLOW_TICK_NS = round(3.5 * P_NS)  # each tick runs 3.5 periods: 3 releases skipped, caught up


def _slow_run(startup_s: float = 1.0, collect_env: bool = False) -> dict:
    clock = FakeClock()
    work = FakeWork(clock, phase_ns=(SLOW_TICK_NS // 5,) * 5)
    loop = RealTimeLoop(make_settings(startup_s=startup_s), work, clock=clock, sleep=clock.sleep,
                        privileges=False, collect_env=collect_env)
    return build_report(loop.run(duration_s=RELEASES * 5e-4))


def test_startup_window_is_the_first_second_of_wall_time() -> None:
    run = _slow_run()["run"]
    # every 4th release executes (3 skipped per tick), in the start-up second as after it
    assert run["startup_releases"] == 2000 and run["main_releases"] == RELEASES - 2000
    assert run["startup_ticks"] == 2000 // 4
    assert run["main_ticks_executed"] == (RELEASES - 2000) // 4
    assert run["ticks_executed"] == run["startup_ticks"] + run["main_ticks_executed"]


def test_a_main_window_executing_under_90_percent_is_invalid_with_the_reason() -> None:
    rep = _slow_run()
    run = rep["run"]
    assert rep["counters"]["rt_violations"] == 0  # each overrun within max_catchup_steps
    assert run["valid"] is False
    assert run["invalid_reasons"] == [
        "main window executed 2500 of 10000 releases (25.0 %), fewer than 90 % "
        "(the host is too slow for the period)"]
    summary = render_summary(rep)
    assert "not valid: main window executed 2500 of 10000 releases" in summary


def test_every_figure_of_a_slow_run_is_a_number(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                 ) -> None:
    rep = _slow_run()
    for name, metric in rep["metrics_us"].items():
        assert "absent" not in metric, name
        assert all(isinstance(v, int | float) for v in metric.values()), name
    assert rep["metrics_us"]["TET"]["p99"] == pytest.approx(3.5 * P_NS / 1000, rel=1e-3)
    path = write_report(rep, tmp_path / "slow.json")
    assert "null" not in path.read_text()
    assert main(["report", str(path), "--no-plot"]) == 0
    assert "valid: False" in capsys.readouterr().out


def test_a_run_inside_the_startup_window_has_absent_figures_with_a_reason(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rep = _slow_run(startup_s=10.0)  # the whole 6 s run is start-up
    run = rep["run"]
    assert run["main_releases"] == 0 and run["main_ticks_executed"] == 0
    assert run["invalid_reasons"] == [
        "no main window: the run released 12000 ticks, all inside the start-up window of 10 s"]
    assert rep["metrics_us"]["TET"] == {"absent": "no tick executed in this window"}
    assert rep["load"]["TET_over_P"] == {"absent": "no tick executed in this window"}
    assert rep["startup"]["metrics_us"]["TET"]["p99"] == pytest.approx(3.5 * P_NS / 1000,
                                                                       rel=1e-3)
    text = json.dumps(rep, allow_nan=False)
    assert "null" not in text
    path = write_report(rep, tmp_path / "startup_only.json")
    assert main(["report", str(path), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "TET p99 - |" in out and "TET              (absent: no tick executed" in out


def test_host_facts_an_emulated_guest_lacks_are_absent_with_a_reason(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # a guest as scripts/test-vcan boots it: no cpufreq, no steal time, no per-thread counters
    read = privileges._read_first_line
    monkeypatch.setattr(privileges, "_read_first_line", lambda path: None if "cpufreq" in path
                        or path == "/proc/stat" else read(path))
    monkeypatch.setattr(privileges, "thread_ctx_switches",
                        lambda: {"voluntary": None, "involuntary": None})
    rep = _slow_run(collect_env=True)
    env = rep["run"]["environment"]
    lacking = ("governor", "steal_ms", "loop_thread_involuntary_ctx_switches",
               "loop_thread_voluntary_ctx_switches")
    assert env["absent"] == {key: privileges.ENVIRONMENT_ABSENT[key] for key in lacking}
    assert not set(lacking) & set(env)
    assert "steal_ms_during_run" not in env  # a difference of absent facts is absent too
    assert env["involuntary_ctx_switches_during_run"] >= 0  # what the host does give is there
    assert rep["run"]["valid"] is False
    path = write_report(rep, tmp_path / "guest.json")
    assert "null" not in path.read_text()
    assert main(["report", str(path), "--no-plot"]) == 0
    assert "not valid: main window executed 2500 of 10000 releases" in capsys.readouterr().out
