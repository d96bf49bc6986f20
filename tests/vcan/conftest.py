"""Helpers of the SocketCAN tests: processes through public entry points, readers, interfaces.

These tests need a kernel with SocketCAN: ``vcan0`` (classic CAN, ``sudo scripts/setup_vcan.sh``)
and, for CAN FD, ``vcan1`` with mtu 72 (``$HIL_VCAN_FD_CHANNEL``). ``scripts/test-vcan`` boots a
Linux VM that has both when this host has neither. The target, the ECU and the demo run as
``python -m hil ...`` processes; readers are third-party tools (``candump`` from can-utils,
``python -m can.logger``). Under the VM's software-emulated CPU everything is 10-50x slower, so
no test asserts a rate, a latency or a period: they compare counts (a reader's frames against
the target's own ``sent`` counter) and events.

Tests that shape an interface (a full queue, a link going down) create their own vcan and need
root; inside the VM (``HIL_VCAN_REQUIRED=1``) a missing prerequisite is a failure, not a skip.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import IO, Any

import can
import cantools
import pytest

from hil.can.bus import vcan_available
from hil.resources import default_dbc_path

PYTHON = sys.executable
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
#: the ring of a 10-minute run is 115 MB; these runs last seconds
RING_OVERRIDE = "realtime.record_ticks=100000"
FD_CHANNEL = os.environ.get("HIL_VCAN_FD_CHANNEL", "vcan1")
#: set by scripts/_vcan_guest.sh: every prerequisite is there, so a skip is a broken set-up
REQUIRED = os.environ.get("HIL_VCAN_REQUIRED") == "1"
#: generous: a process's start-up (imports, numba cache) takes tens of seconds when emulated
START_TIMEOUT_S = 600.0
#: set by scripts/_vcan_guest.sh when the VM's CPU is emulated (TCG: 10-50x slower)
EMULATED = os.environ.get("HIL_VCAN_EMULATED") == "1"
#: what hil needs on an emulated CPU, as ``--set`` overrides of the target (``hil demo`` hands
#: them to its ECU process too), so that the target reads what reaches it within the run:
#:
#: - reading on ticks that send (``realtime.rx_on_tx_ticks``): every emulated tick is late, so
#:   frames are due at each and, by default, a tick that sends does not read: the demo's target
#:   read 43 of the ECU's ~2000 commands and none of the injected frames;
#: - no receive time budget per tick (``io.rx_budget_s``, 20 us, sized for a native 4-7 us per
#:   frame): the emulated first frame uses it up, one frame per tick;
#: - no SCHED_FIFO: a loop that can never keep its period never sleeps, and at FIFO priority it
#:   leaves the readers, the test and the kernel's softirq thread 5 % of its CPU.
EMULATED_SETTINGS = ("realtime.rx_on_tx_ticks=true", "io.rx_budget_s=0",
                     "realtime.sched_fifo=false") if EMULATED else ()

DB = cantools.database.load_file(str(default_dbc_path()))
FRAME_ID = {m.name: m.frame_id for m in DB.messages}


def need(condition: bool, reason: str) -> None:
    """Skip unless ``condition``; inside the VM (where everything must run) fail instead."""
    if condition:
        return
    if REQUIRED:
        pytest.fail(f"prerequisite missing in the VM: {reason}")
    pytest.skip(reason)


@pytest.fixture
def vcan0() -> str:
    """The classic SocketCAN interface every process opens by default."""
    need(vcan_available("vcan0"), "no SocketCAN vcan0 here (sudo scripts/setup_vcan.sh, or "
         "scripts/test-vcan for a VM)")
    return "vcan0"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


@contextlib.contextmanager
def own_vcan(mtu: int = 16) -> Iterator[str]:
    """A vcan of the caller's own, deleted afterwards; needs root and ``ip``.

    :param mtu: 16 for classic CAN, 72 for CAN FD.
    """
    need(os.geteuid() == 0 and shutil.which("ip") is not None,
         "an interface of the test's own needs root and iproute2")
    need(vcan_available("vcan0"), "no vcan module here (vcan0 is missing)")
    name = f"vct{uuid.uuid4().hex[:6]}"  # interface names are at most 15 characters
    _ip("link", "add", name, "type", "vcan")
    _ip("link", "set", name, "mtu", str(mtu))
    _ip("link", "set", "up", name)
    try:
        yield name
    finally:
        subprocess.run(["ip", "link", "del", name], capture_output=True, timeout=30, check=False)


def ip(*args: str) -> None:
    """Run ``ip ARGS`` (raises on failure, with ip's message)."""
    _ip(*args)


def tc(*args: str) -> None:
    """Run ``tc ARGS`` (traffic control, iproute2); raises on failure."""
    need(shutil.which("tc") is not None, "tc not found (apt-get install iproute2)")
    subprocess.run(["tc", *args], check=True, capture_output=True, text=True, timeout=30)


def hil(*args: str) -> list[str]:
    """The command line of ``python -m hil ARGS``."""
    return [PYTHON, "-m", "hil", *args]


def target_settings() -> list[str]:
    """The ``--set`` options of every target run here: the short runs' ring, and on an emulated
    CPU :data:`EMULATED_SETTINGS`."""
    return [arg for override in (RING_OVERRIDE, *EMULATED_SETTINGS) for arg in ("--set", override)]


class Proc:
    """A background process with its output in a file; :meth:`stop` ends it gently."""

    def __init__(self, cmd: list[str], out: Path, cwd: Path) -> None:
        self.cmd = cmd
        self.out = out
        self._fh: IO[str] = open(out, "w")
        self.popen = subprocess.Popen(cmd, cwd=cwd, env=ENV, stdout=self._fh,
                                      stderr=subprocess.STDOUT, text=True)

    def text(self) -> str:
        """Its output so far."""
        return self.out.read_text() if self.out.exists() else ""

    def wait_for(self, pattern: str, timeout_s: float = START_TIMEOUT_S) -> re.Match[str]:
        """Block until ``pattern`` (a regular expression) appears in the output."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            match = re.search(pattern, self.text())
            if match:
                return match
            if self.popen.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError(f"no {pattern!r} from {self.cmd} within {timeout_s} s "
                             f"(exit {self.popen.poll()}):\n{self.text()}")

    def wait(self, timeout_s: float) -> int:
        """Wait for the process to end by itself; its exit code."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"{self.cmd} did not end within {timeout_s} s:\n{self.text()}"
                                 ) from None

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 60.0) -> int:
        """Send ``sig`` (if still running), wait, kill after ``timeout_s``; the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._fh.close()
        return int(self.popen.returncode)


def candump(channel: str, out: Path, cwd: Path) -> Proc:
    """``candump -L`` (can-utils) on ``channel``: one ``(t) chan ID#DATA`` line per frame
    (``ID##FDATA`` for CAN FD). ``-D``: it stays on when the interface goes down (without it,
    candump ends at the first ENETDOWN); ``-d``: it reports frames the kernel dropped at its
    socket (``DROPCOUNT`` lines), so a short count says why."""
    need(shutil.which("candump") is not None, "candump not found (apt-get install can-utils)")
    return Proc(["candump", "-L", "-D", "-d", channel], out, cwd)


_CANDUMP_LINE = re.compile(r"^\(\d+\.\d+\)\s+\S+\s+([0-9A-Fa-f]+)#")


def candump_counts(text: str) -> Counter[int]:
    """Frames per arbitration id in ``candump -L`` output."""
    counts: Counter[int] = Counter()
    for line in text.splitlines():
        match = _CANDUMP_LINE.match(line)
        if match:
            counts[int(match.group(1), 16)] += 1
    return counts


def logged_frames(path: Path) -> list[can.Message]:
    """The data frames of a python-can log file (``can.logger -f``), in the order recorded."""
    return [m for m in can.LogReader(str(path)) if not m.is_error_frame and not m.is_remote_frame]


def frame_counts(msgs: list[can.Message]) -> Counter[int]:
    """Frames per arbitration id."""
    return Counter(m.arbitration_id for m in msgs)


class Timeline:
    """Wall-time marks of a fixture's run, printed as one line: where the emulated guest's minutes
    go (process start-up, the loop, the report and log at the end, the readers' parsing)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.t0 = time.time()
        self.marks: list[tuple[str, float]] = []

    def mark(self, label: str, at: float | None = None) -> None:
        """Note ``label`` now (or at the epoch time ``at``)."""
        self.marks.append((label, (time.time() if at is None else at) - self.t0))

    def loop(self, report: dict[str, Any]) -> None:
        """Note the target's loop start and end, from its report."""
        for key in ("start", "end"):
            self.mark(f"loop {key}", datetime.fromisoformat(report["run"][key]).timestamp())

    def __str__(self) -> str:
        return f"{self.name}: " + ", ".join(f"{label} +{t:.0f} s" for label, t in self.marks)


def softnet_dropped() -> int:
    """Frames the kernel dropped at its CPUs' receive backlogs since boot (``/proc/net/
    softnet_stat``, 2nd column, hex). A frame sent on a vcan reaches the other sockets through
    this backlog; one sent as the interface goes down is dropped there, after its sender counted
    it as sent."""
    with open("/proc/net/softnet_stat") as f:
        return sum(int(line.split()[1], 16) for line in f)


def tx_sent(report: dict[str, Any]) -> dict[int, int]:
    """The target's own ``sent`` counter per transmitted frame id, from its report."""
    return {FRAME_ID[name]: int(c["sent"]) for name, c in report["can"]["tx"].items()}


def wait_for_frame(channel: str, frame_id: int, timeout_s: float = START_TIMEOUT_S) -> None:
    """Block until a frame ``frame_id`` appears on ``channel`` (the sender's loop is running)."""
    with can.Bus(interface="socketcan", channel=channel,
                 can_filters=[{"can_id": frame_id, "can_mask": 0x7FF, "extended": False}]) as bus:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None and msg.arbitration_id == frame_id and not msg.is_error_frame:
                return
    raise AssertionError(f"no frame 0x{frame_id:03X} on {channel} within {timeout_s} s")
