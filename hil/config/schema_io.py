"""Schema of the ``sensors`` section (owned by ``hil/io``)."""

from __future__ import annotations

from typing import Any

SENSORS: dict[str, Any] = {}
