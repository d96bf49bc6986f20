"""The first-run compile notice: say on stderr that Numba is compiling, roughly how long, and when done.

The kernels are ``@njit(cache=True)``: the first run on a machine (or after an upgrade of hil or
Numba) compiles them and writes Numba's on-disk cache; every later run loads them in well under a
second. That first compile takes several seconds of CPU and is silent, so every entry point that
compiles (``hil sim``, ``hil run``, ``hil ecu``, ``hil demo``, the scripts) calls
:func:`compile_notice` once, before its work:

.. code-block:: python

    compile_notice(("sim", "frames", "ecu"))   # names of GROUPS, or KERNELS keys

Detection (:func:`cold_kernels`) reads Numba's cache index of each kernel the command will call and
checks it the way Numba does when it loads: same Numba version, same source file stamp, and an entry
for this CPU (the codegen's magic tuple) and this function's bytecode. When one is missing the
notice is printed *before* the compile starts. As a safety net a listener on Numba's
``numba:compile`` event (fired only for a real compile, never for a cache load) prints the notice at
the first compile that detection did not foresee. The "done" line is printed as soon as every
kernel found cold has been compiled (or :data:`QUIET_S` after the last compile, or at the end of
the process, whichever comes first), with the compile's wall and CPU seconds.
"""

from __future__ import annotations

import atexit
import importlib
import sys
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, TextIO

from numba.core import event as numba_event

#: the kernels the entry points call from Python (``module:function``; the njit functions they call
#: are compiled with them) and a rough compile time of each with its callees, CPU seconds on the
#: reference machine (2-core AMD EPYC VM), from ``scripts/bench_coldstart.py --profile``
KERNELS: dict[str, float] = {
    "hil.engine.trim:trim_nb": 11.0,
    "hil.engine.kernel:evaluate": 5.0,
    "hil.io.sensor_kernel:sensor_reset_packed": 3.5,
    "hil.runner.fused:advance": 1.5,
    "hil.scenario.compiled:sample_into": 1.0,
    "hil.io.sensor_kernel:adc_sample_packed": 2.0,
    "hil.can.layout_kernel:pack": 0.5,
    "hil.ecu.kernel:ecu_step": 7.0,
    "hil.ecu.diagnosis_kernel:ecu_diag_step": 9.0,
    "hil.rt.record:_record_tick": 1.0,
}

#: which kernels each entry point compiles (names of this table or ``KERNELS`` keys)
GROUPS: dict[str, tuple[str, ...]] = {
    # the plant set up and run by the lockstep and the real-time runners
    "sim": ("hil.engine.trim:trim_nb", "hil.engine.kernel:evaluate",
            "hil.io.sensor_kernel:sensor_reset_packed", "hil.runner.fused:advance",
            "hil.scenario.compiled:sample_into"),
    # the sensor frames to an ECU
    "frames": ("hil.io.sensor_kernel:adc_sample_packed", "hil.can.layout_kernel:pack"),
    # the reference ECU
    "ecu": ("hil.ecu.kernel:ecu_step", "hil.ecu.diagnosis_kernel:ecu_diag_step"),
}
GROUPS["target"] = GROUPS["sim"] + GROUPS["frames"] + ("hil.rt.record:_record_tick",)
GROUPS["all"] = tuple(KERNELS)

#: after the last compile, this long without another one also ends the notice (a kernel the
#: command's list names but this run does not call)
QUIET_S = 3.0

_PREFIX = "hil: "


def _dispatcher(name: str) -> Any:
    """The Numba dispatcher ``module:function`` (imported on demand)."""
    module, _, func = name.partition(":")
    return getattr(importlib.import_module(module), func)


def _resolve(kernels: str | Iterable[str]) -> tuple[str, ...]:
    """Kernel names of ``kernels``: :data:`GROUPS` names and ``module:function`` names, in order."""
    items = (kernels,) if isinstance(kernels, str) else tuple(kernels)
    out: list[str] = []
    for item in items:
        for name in GROUPS.get(item, (item,)):
            if name not in out:
                out.append(name)
    return tuple(out)


def is_cached(dispatcher: Any) -> bool:
    """Whether Numba's on-disk cache holds a version of ``dispatcher`` it would load here.

    Mirrors the check Numba makes before loading (``numba.core.caching``): the index file exists,
    was written by this Numba version for the current source file (its stamp), and has an entry
    for this CPU and this function's bytecode. The signature is not compared (each kernel is
    called with one signature), so a kernel compiled for other argument types still counts as
    cached. A dispatcher without a cache (``cache=False``) or already compiled in this process
    needs no compile and counts as cached too; anything unexpected counts as not cached.
    """
    try:
        if dispatcher.overloads:
            return True
        cache = dispatcher._cache
        cache_file = getattr(cache, "_cache_file", None)
        if cache_file is None:  # NullCache: cache=False, nothing on disk to look for
            return False
        index = cache_file._load_index()
        if not index:
            return False
        codegen = dispatcher.targetctx.codegen()
        return any(cache._index_key(key[0], codegen) == key for key in index)
    except Exception:  # a Numba internals change: say "compiling" rather than stay silent
        return False


def cold_kernels(kernels: str | Iterable[str] = "all") -> list[str]:
    """The kernels among ``kernels`` (a :data:`GROUPS` name or ``KERNELS`` keys) Numba must compile.

    :raises KeyError: for a kernel name that is not ``module:function`` of an importable dispatcher.
    """
    cold = []
    for name in _resolve(kernels):
        try:
            disp = _dispatcher(name)
        except (ImportError, AttributeError) as exc:
            raise KeyError(f"compile notice: no kernel {name!r} ({exc})") from exc
        if not is_cached(disp):
            cold.append(name)
    return cold


def estimate_s(kernels: Iterable[str]) -> float:
    """Rough compile time of ``kernels``, s (from :data:`KERNELS`; 1 s for one not listed)."""
    return sum(KERNELS.get(k, 1.0) for k in kernels)


def _round_s(seconds: float) -> int:
    """A figure to quote: whole seconds below 20, else to 5 s."""
    if seconds < 20.0:
        return max(1, round(seconds))
    return int(5 * round(seconds / 5.0))


@dataclass
class CompileNotice(numba_event.Listener):
    """Listener behind :func:`compile_notice`: prints the notice and the "done" line once each.

    ``expected`` are the dispatchers found cold; when all have compiled the "done" line is printed.
    """

    stream: TextIO
    expected: list[Any]
    estimate_s: float
    announced: bool = False
    finished: bool = False
    n_compiled: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    _depth: int = 0
    _t0: tuple[float, float] = (0.0, 0.0)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _timer: threading.Timer | None = None

    def _say(self, text: str) -> None:
        # the stream may be gone by now (a test's captured stderr, a closed pipe): a notice
        # must never fail the compile it reports on
        try:
            print(text, file=self.stream, flush=True)
        except (ValueError, OSError):
            pass

    def announce(self) -> None:
        """Print "compiling ..." (once)."""
        if not self.announced:
            self.announced = True
            self._say(f"{_PREFIX}compiling the engine kernels (first run only, about "
                      f"{_round_s(self.estimate_s)} s)...")

    def finish(self) -> None:
        """Print the "done" line (once, and only if something compiled) and stop listening."""
        with self._lock:
            if self.finished:
                return
            self.finished = True
        if self._timer is not None:
            self._timer.cancel()
        _unregister(self)
        if self.n_compiled:
            n = self.n_compiled
            self._say(f"{_PREFIX}compiled {n} kernel{'s' if n != 1 else ''} in {self.wall_s:.0f} s "
                      f"({self.cpu_s:.0f} s CPU); later runs load them from the cache")

    def on_start(self, event: numba_event.Event) -> None:
        """A compile starts (nested for the callees a kernel's compile pulls in)."""
        if self._depth == 0:
            if self._timer is not None:
                self._timer.cancel()
            self.announce()
            self._t0 = (time.perf_counter(), time.process_time())
        self._depth += 1

    def on_end(self, event: numba_event.Event) -> None:
        """A compile ended; at the outermost level, count it and check for the last one."""
        self._depth -= 1
        if self._depth:
            return
        self.n_compiled += 1
        self.wall_s += time.perf_counter() - self._t0[0]
        self.cpu_s += time.process_time() - self._t0[1]
        if all(d.overloads for d in self.expected):
            self.finish()
        else:
            self._arm_timer()

    def _arm_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer = threading.Timer(QUIET_S, self._quiet)
        self._timer.daemon = True
        self._timer.start()

    def _quiet(self) -> None:
        if self._depth == 0:
            self.finish()


#: the notices still listening (a command's notice ends with the command: :func:`finish_all`)
_ACTIVE: list[CompileNotice] = []


def _unregister(listener: CompileNotice) -> None:
    if listener in _ACTIVE:
        _ACTIVE.remove(listener)
    try:
        numba_event.unregister("numba:compile", listener)
    except (ValueError, KeyError):
        pass


def compile_notice(
    kernels: str | Iterable[str] = "all", *, stream: TextIO | None = None
) -> CompileNotice | None:
    """Announce on ``stream`` (stderr) the compile of ``kernels`` if Numba's cache lacks them.

    Call it once, before the work that compiles. Returns the listener (``None`` when JIT is
    disabled); its :meth:`CompileNotice.finish` prints the "done" line early if wanted.

    :param kernels: :data:`GROUPS` names (``"sim"``, ``"frames"``, ``"ecu"``, ``"target"``,
        ``"all"``) or :data:`KERNELS` keys (``module:function``), one or a tuple.
    """
    from numba.core import config as numba_config

    if getattr(numba_config, "DISABLE_JIT", False):
        return None
    out = sys.stderr if stream is None else stream
    cold = cold_kernels(kernels)
    listener = CompileNotice(
        stream=out, expected=[_dispatcher(k) for k in cold],
        estimate_s=estimate_s(cold or _resolve(kernels)),
    )
    if cold:
        listener.announce()
    numba_event.register("numba:compile", listener)
    _ACTIVE.append(listener)
    atexit.register(listener.finish)
    return listener


def finish_all() -> None:
    """End every notice still listening (the ``hil`` command does this when it returns), so a
    notice never outlives its command in a process that goes on (tests, notebooks)."""
    for listener in list(_ACTIVE):
        listener.finish()


__all__ = [
    "GROUPS",
    "KERNELS",
    "CompileNotice",
    "cold_kernels",
    "compile_notice",
    "estimate_s",
    "finish_all",
    "is_cached",
]
