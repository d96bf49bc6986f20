"""``run_target(before_start=...)``: the hook runs once, set up and bus open, before the clock; an
error it raises ends the call with no report (``hil demo`` waits there for its ECU process)."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from hil.config import load_config
from hil.errors import HilError
from hil.runner.wallclock import TargetOptions, run_target


def _options(tmp_path: Path) -> TargetOptions:
    return TargetOptions(scenario="paper_tipin", duration_s=0.05, open_loop=True,
                         report=str(tmp_path / "r.json"), handle_signals=False, verbose=False)


def test_the_hook_runs_once_before_the_clock(tmp_path: Path) -> None:
    cfg = load_config(overrides=["realtime.record_ticks=2000"])
    calls: list[int] = []
    with can.Bus(interface="virtual", channel="before-start-1") as bus, \
            can.Bus(interface="virtual", channel="before-start-1") as peer:
        def hook() -> None:
            calls.append(len(calls))
            assert peer.recv(0) is None  # no tick has sent a frame yet: the clock has not started
        report = run_target(cfg, {}, _options(tmp_path), bus=bus, before_start=hook)
    assert calls == [0]
    assert report["run"]["ticks_released"] > 0


def test_an_error_in_the_hook_ends_the_call_without_a_report(tmp_path: Path) -> None:
    cfg = load_config(overrides=["realtime.record_ticks=2000"])

    def hook() -> None:
        raise HilError("hil demo: the ECU process ended (exit code 1) before it sent a command")

    with can.Bus(interface="virtual", channel="before-start-2") as bus, \
            pytest.raises(HilError, match=r"^hil demo: the ECU process ended \(exit code 1\)"):
        run_target(cfg, {}, _options(tmp_path), bus=bus, before_start=hook)
    assert not (tmp_path / "r.json").exists()
