"""Session-wide test set-up: one absolute numba cache directory for this process and its children.

Subprocess tests (``hil run``, ``hil ecu`` in a network namespace) start in temporary folders; a
relative ``NUMBA_CACHE_DIR`` would make each of them compile every kernel again (about a minute).
"""

from __future__ import annotations

import os
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent
os.environ["NUMBA_CACHE_DIR"] = str(
    Path(os.environ.get("NUMBA_CACHE_DIR") or _REPO / ".numba_cache").resolve()
)
