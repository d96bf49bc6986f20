"""The ECU knows only the DBC: importing it must not pull in the plant or the HIL's I/O models."""

from __future__ import annotations

import subprocess
import sys


def test_ecu_imports_neither_engine_nor_io() -> None:
    code = (
        "import sys, hil.ecu, hil.ecu.process\n"
        "print(','.join(sorted(m for m in sys.modules if m.startswith(('hil.engine', 'hil.io')))))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == ""
