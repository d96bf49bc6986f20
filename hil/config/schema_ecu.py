"""Schema of the ``ecu`` section: the reference ECU's own calibration (owned by ``hil/ecu``)."""

from __future__ import annotations

from typing import Any

ECU: dict[str, Any] = {}
