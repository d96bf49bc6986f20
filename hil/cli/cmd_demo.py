"""``hil demo``: the target and the reference ECU together on the default bus, with a report."""

from __future__ import annotations

import argparse
from typing import Any

from hil.cli.busargs import add_bus_arguments
from hil.cli.cmd_run import add_target_arguments
from hil.cli.common import add_config_arguments


def register(sub: Any) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="target + reference ECU on vcan0 (or python-can's virtual bus when there is none)",
        description="Start the real-time target and the reference ECU on the default bus, run the "
        "scenario, print the deadline report's summary. Without vcan0 both run on python-can's "
        "in-process virtual bus.",
    )
    add_bus_arguments(p)
    add_config_arguments(p)
    add_target_arguments(p)
    p.set_defaults(func=run, report="out/demo_report.json", log="out/demo_log.csv", duration=10.0,
                   loop=True)
    p.add_argument("--fuel-mode", choices=("ams", "speed-density"), default=None,
                   help="the ECU's fuelling baseline (default: ecu.fuel_mode of the config)")


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the summary."""
    from hil.target.demo import run_demo

    return run_demo(args)
