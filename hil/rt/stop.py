"""Ending a run cleanly: a stop flag checked once per tick, set by SIGINT/SIGTERM or the work."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterable
from typing import Any


class StopFlag:
    """A flag checked once per tick; set from a signal handler, the work or another caller."""

    __slots__ = ("reason", "requested")

    def __init__(self) -> None:
        """A cleared flag."""
        self.requested = False
        self.reason = ""

    def set(self, reason: str = "stop requested") -> None:
        """Ask the loop to end after the current tick; the first reason given is kept."""
        if not self.requested:
            self.reason = reason
        self.requested = True

    def clear(self) -> None:
        """Clear the flag (before a new run)."""
        self.requested = False
        self.reason = ""


def install_stop_handlers(
    flag: StopFlag, signals: Iterable[signal.Signals] = (signal.SIGINT, signal.SIGTERM)
) -> Callable[[], None]:
    """Make SIGINT/SIGTERM set ``flag`` so Ctrl-C ends a run cleanly, with its report.

    Must be called from the main thread. Returns a function restoring the previous handlers.
    """
    previous: dict[signal.Signals, Any] = {}

    def _handler(signum: int, _frame: Any) -> None:
        flag.set(f"signal {signal.Signals(signum).name}")

    for sig in signals:
        previous[sig] = signal.signal(sig, _handler)

    def restore() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    return restore
