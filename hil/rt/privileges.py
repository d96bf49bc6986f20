"""Real-time privileges (each only when enabled, never fatal) and the environment of a run.

Order, as ``docs/realtime.md`` section 4 recommends: timer slack, ``mlockall``,
``/dev/cpu_dma_latency`` = 0 (held open), CPU affinity, and SCHED_FIFO last, so nothing slow ever
runs at RT priority. What was granted, and the errno text of what was refused, is recorded for
the report. :meth:`PrivilegeState.release` undoes every grant.

:func:`collect_environment` never hands over a null: a fact this host does not give (no cpufreq
governor in a VM, no steal time, no per-thread counters off Linux) is left out and named under
``absent`` with the reason, as the report's figures are (a null crashes every formatter).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
import resource
import socket
import struct
import sys
from dataclasses import dataclass, field
from typing import IO, Any, Final

from hil.rt.settings import RtSettings

MCL_CURRENT: Final = 1
MCL_FUTURE: Final = 2
PR_SET_TIMERSLACK: Final = 29
PR_GET_TIMERSLACK: Final = 30
CPU_DMA_LATENCY_PATH: Final = "/dev/cpu_dma_latency"

_libc: ctypes.CDLL | None = None


def _c() -> ctypes.CDLL:
    global _libc
    if _libc is None:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    return _libc


def _errno_text(prefix: str) -> str:
    err = ctypes.get_errno()
    return f"{prefix}: [Errno {err}] {os.strerror(err)}"


def _os_error_text(err: OSError) -> str:
    return f"[Errno {err.errno}] {err.strerror}"


@dataclass
class PrivilegeState:
    """What was requested, granted and refused; holds what must stay open during the run."""

    requested: dict[str, Any] = field(default_factory=dict)
    granted: dict[str, Any] = field(default_factory=dict)
    refused: dict[str, str] = field(default_factory=dict)
    _dma_file: IO[bytes] | None = None
    _old_slack_ns: int | None = None
    _old_affinity: set[int] | None = None
    _old_sched: tuple[int, int] | None = None
    _locked: bool = False

    def as_dict(self) -> dict[str, Any]:
        """``{"requested": ..., "granted": ..., "refused": ...}`` for the report."""
        return {
            "requested": dict(self.requested),
            "granted": dict(self.granted),
            "refused": dict(self.refused),
        }

    def release(self) -> dict[str, Any]:
        """Undo every grant, in reverse order (SCHED_FIFO first); return :meth:`as_dict`."""
        if self._old_sched is not None:
            policy, prio = self._old_sched
            try:
                os.sched_setscheduler(0, policy, os.sched_param(prio))
            except OSError as err:
                self.refused["restore_sched"] = _os_error_text(err)
            self._old_sched = None
        if self._old_affinity is not None:
            try:
                os.sched_setaffinity(0, self._old_affinity)
            except OSError as err:
                self.refused["restore_affinity"] = _os_error_text(err)
            self._old_affinity = None
        if self._dma_file is not None:
            self._dma_file.close()  # closing the file drops the PM-QoS request
            self._dma_file = None
        if self._locked:
            _c().munlockall()
            self._locked = False
        if self._old_slack_ns is not None:
            _c().prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(self._old_slack_ns), 0, 0, 0)
            self._old_slack_ns = None
        return self.as_dict()


def acquire_privileges(settings: RtSettings) -> PrivilegeState:
    """Request each privilege enabled in ``settings``; refusals are recorded, never raised."""
    st = PrivilegeState()
    libc = _c()
    if settings.timer_slack:
        st.requested["timer_slack_ns"] = 1
        old = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        if libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(1), 0, 0, 0) == 0:
            st._old_slack_ns = int(old) if old > 0 else 50_000
            st.granted["timer_slack_ns"] = 1
        else:
            st.refused["timer_slack_ns"] = _errno_text("prctl(PR_SET_TIMERSLACK)")
    if settings.mlockall:
        st.requested["mlockall"] = "MCL_CURRENT|MCL_FUTURE"
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            st._locked = True
            st.granted["mlockall"] = "MCL_CURRENT|MCL_FUTURE"
        else:
            st.refused["mlockall"] = _errno_text("mlockall")
    if settings.cpu_dma_latency:
        st.requested["cpu_dma_latency_us"] = 0
        try:
            # the PM-QoS request lasts while the file stays open: it is closed in release()
            f = open(CPU_DMA_LATENCY_PATH, "wb", buffering=0)
            try:
                f.write(struct.pack("i", 0))
            except OSError:
                f.close()
                raise
            st._dma_file = f
            st.granted["cpu_dma_latency_us"] = 0
        except OSError as err:
            st.refused["cpu_dma_latency_us"] = f"{CPU_DMA_LATENCY_PATH}: {_os_error_text(err)}"
    if settings.cpu >= 0:
        st.requested["cpu"] = settings.cpu
        try:
            old_aff = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {settings.cpu})
            st._old_affinity = set(old_aff)
            st.granted["cpu"] = settings.cpu
        except OSError as err:
            st.refused["cpu"] = f"sched_setaffinity({{{settings.cpu}}}): {_os_error_text(err)}"
    if settings.sched_fifo:
        st.requested["sched"] = f"SCHED_FIFO/{settings.priority}"
        try:
            old_policy = os.sched_getscheduler(0)
            old_prio = os.sched_getparam(0).sched_priority
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(settings.priority))
            st._old_sched = (old_policy, old_prio)
            st.granted["sched"] = f"SCHED_FIFO/{settings.priority}"
        except OSError as err:
            st.refused["sched"] = f"sched_setscheduler(SCHED_FIFO, {settings.priority}): " + (
                _os_error_text(err)
            )
    return st


def preempt_model(uname_version: str) -> str:
    """The preemption model named in ``uname -v`` (``PREEMPT_RT``, ``PREEMPT_DYNAMIC``, ...)."""
    words = uname_version.split()
    for name in ("PREEMPT_RT", "PREEMPT_DYNAMIC", "PREEMPT_LAZY", "PREEMPT"):
        if name in words:
            return name
    return "none"


def _read_first_line(path: str) -> str | None:
    try:
        with open(path, encoding="ascii") as f:
            return f.readline().strip()
    except OSError:
        return None


def steal_ms() -> float | None:
    """Steal time of all CPUs since boot (``/proc/stat``, 8th value of ``cpu``), ms; None if absent."""
    line = _read_first_line("/proc/stat")
    if not line or not line.startswith("cpu "):
        return None
    values = line.split()[1:]
    if len(values) < 8:
        return None
    return int(values[7]) * 1000.0 / os.sysconf("SC_CLK_TCK")


def thread_ctx_switches() -> dict[str, int | None]:
    """Voluntary and involuntary context switches of the calling thread
    (``/proc/thread-self/status``; ``getrusage`` counts the whole process); ``None`` values where
    the file is missing (not Linux)."""
    out: dict[str, int | None] = {"voluntary": None, "involuntary": None}
    try:
        with open("/proc/thread-self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("voluntary_ctxt_switches:"):
                    out["voluntary"] = int(line.split()[1])
                elif line.startswith("nonvoluntary_ctxt_switches:"):
                    out["involuntary"] = int(line.split()[1])
    except OSError:
        pass
    return out


#: why a fact of :func:`collect_environment` is missing, by key
ENVIRONMENT_ABSENT: Final = {
    "governor": "no cpufreq governor (/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor is "
                "missing: a VM, a container or a kernel without cpufreq)",
    "steal_ms": "the host reports no steal time (/proc/stat)",
    "loop_thread_involuntary_ctx_switches": "no per-thread counters (/proc/thread-self/status)",
    "loop_thread_voluntary_ctx_switches": "no per-thread counters (/proc/thread-self/status)",
}


def collect_environment() -> dict[str, Any]:
    """Host facts and the counters compared before/after a run (steal time, context switches of
    the process and of the calling thread, which is the loop's).

    A fact the host does not give is left out and named under ``absent`` with the reason
    (:data:`ENVIRONMENT_ABSENT`), never a None.
    """
    uname = os.uname()
    usage = resource.getrusage(resource.RUSAGE_SELF)
    thread = thread_ctx_switches()  # collected from the loop's own thread
    try:
        policy = os.sched_getscheduler(0)
        prio = os.sched_getparam(0).sched_priority
        sched = {os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR"}.get(policy, "SCHED_OTHER")
        sched = f"{sched}/{prio}"
    except OSError:
        sched = "unknown"
    env: dict[str, Any] = {
        "host": socket.gethostname(),
        "kernel": uname.release,
        "kernel_version": uname.version,
        "preempt_model": preempt_model(uname.version),
        "realtime_kernel": _read_first_line("/sys/kernel/realtime") == "1",
        "machine": uname.machine,
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "cpu_count": os.cpu_count(),
        "affinity": sorted(os.sched_getaffinity(0)),
        "isolated_cpus": _read_first_line("/sys/devices/system/cpu/isolated") or "",
        "governor": _read_first_line("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
        "sched": sched,
        "steal_ms": steal_ms(),
        "involuntary_ctx_switches": usage.ru_nivcsw,
        "voluntary_ctx_switches": usage.ru_nvcsw,
        "loop_thread_involuntary_ctx_switches": thread["involuntary"],
        "loop_thread_voluntary_ctx_switches": thread["voluntary"],
        "max_rss_kb": usage.ru_maxrss,
    }
    out = {key: value for key, value in env.items() if value is not None}
    absent = {key: ENVIRONMENT_ABSENT.get(key, "not reported by this host")
              for key, value in env.items() if value is None}
    if absent:
        out["absent"] = absent
    return out
