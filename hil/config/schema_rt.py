"""Schema of the ``realtime`` section: scheduler, overrun policy and robust I/O (owned by ``hil/rt``)."""

from __future__ import annotations

from typing import Any

REALTIME: dict[str, Any] = {}
