"""``hil demo``: the real-time target and the reference ECU together, then the report's summary.

The ECU always runs as its own process (``hil ecu``), as a real ECU would: on SocketCAN ``vcan0``
where there is one (``scripts/setup_vcan.sh``), otherwise on ``hil_shm``, hil's shared-memory
python-can bus (no kernel module, no privileges), on a fresh channel per run so two demos never
share a bus. Any bus named with ``-i/-c`` is used as given. ``--ecu-thread`` keeps the old way for
comparison: both on python-can's in-process ``virtual`` bus, the ECU in a second thread of the
target's process, where it competes with the loop for the GIL (docs/realtime.md).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.cli.busargs import DEFAULT_CHANNEL, add_bus_arguments, bus_config, describe_bus
from hil.cli.cmd_run import add_target_arguments
from hil.cli.common import add_config_arguments, config_from_args

if TYPE_CHECKING:
    from hil.config import Config
    from hil.runner.wallclock import TargetOptions

#: how long the GIL may be held before another thread gets it while the ECU shares the process;
#: the default 5 ms would let the target's spin-wait starve the ECU thread for a whole ECU period
_SWITCH_INTERVAL_S = 1e-4
#: how long the ECU process gets to stop after SIGTERM (it writes its report on the way out)
_ECU_STOP_S = 10.0
#: how long the ECU process may take to start (interpreter, imports, numba cache) on a busy host
_ECU_START_S = 300.0



def register(sub: Any) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="target + reference ECU (its own process) on vcan0, or on hil_shm without it",
        description="Start the real-time target and the reference ECU as its own process, run the "
        "scenario, print the deadline report's summary. The bus: -i/-c when given, else "
        "SocketCAN vcan0 when it exists, else hil_shm (shared memory, a fresh channel per run).",
    )
    add_bus_arguments(p)
    add_config_arguments(p)
    add_target_arguments(p)
    p.set_defaults(func=run_demo, report="out/demo_report.json", log="out/demo_log.csv", duration=10.0,
                   loop=True)
    p.add_argument("--fuel-mode", choices=("ams", "speed-density"), default=None,
                   help="the ECU's fuelling baseline (default: ecu.fuel_mode of the config)")
    p.add_argument("--ecu-report", metavar="FILE", default=None,
                   help="the ECU process's own deadline report (hil ecu --report)")
    p.add_argument("--ecu-thread", action="store_true",
                   help="run the ECU in a thread of the target's process on python-can's virtual "
                   "bus instead of as its own process (for comparison; shares the GIL)")


def _bus_given(args: argparse.Namespace) -> bool:
    return any(key in args for key in ("interface", "channel", "bus_kwargs"))


def choose_bus(args: argparse.Namespace) -> dict[str, Any]:
    """The demo's bus: as given; else vcan0 when it exists; else a fresh ``hil_shm`` channel."""
    from hil.can.bus import vcan_available

    if _bus_given(args) or vcan_available(DEFAULT_CHANNEL):
        return bus_config(args)
    return {"interface": "hil_shm", "channel": f"hil-demo-{uuid.uuid4().hex[:8]}"}


def ecu_command(args: argparse.Namespace, config: dict[str, Any]) -> list[str]:
    """The ``hil ecu`` command line for the demo's ECU process on the bus ``config``."""
    cmd = [sys.executable, "-m", "hil", "ecu"]
    for key, flag in (("interface", "-i"), ("channel", "-c"), ("bitrate", "-b")):
        if key in config:
            cmd += [flag, str(config[key])]
    for path in args.config:
        cmd += ["--config", path]
    for override in args.overrides:
        cmd += ["--set", override]
    if getattr(args, "dbc", None):
        cmd += ["--dbc", str(args.dbc)]
    if args.fuel_mode:
        cmd += ["--fuel-mode", args.fuel_mode]
    if getattr(args, "ecu_report", None):
        cmd += ["--report", args.ecu_report]
    return cmd


def wait_for_ecu(config: dict[str, Any], ecu: subprocess.Popen[Any], cfg_tree: Mapping[str, Any],
                 timeout_s: float = _ECU_START_S) -> None:
    """Wait until the ECU process's first ECU_Command is on the bus, so the run starts under
    control even when a busy host takes many seconds to start the ECU's interpreter.

    :raises HilError: when the ECU process ends first or does not send within ``timeout_s``.
    """
    import time

    import can

    from hil.can.settings import load_can
    from hil.errors import HilError

    frame = load_can(cfg_tree).command_frame
    if frame is None:
        return  # a map without commands: nothing to wait for
    command_id = frame.layout.frame_id  # the signal map's command frame
    print("hil demo: waiting for the ECU process's first command ...", flush=True)
    deadline = time.monotonic() + timeout_s
    with can.Bus(**config) as probe:
        while time.monotonic() < deadline:
            if ecu.poll() is not None:
                raise HilError(f"hil demo: the ECU process ended (exit code {ecu.returncode}) "
                               "before it sent a command")
            msg = probe.recv(0.2)
            if msg is not None and msg.arbitration_id == command_id:
                return
    raise HilError(f"hil demo: no ECU_Command from the ECU process within {timeout_s:g} s")


def run_demo(args: argparse.Namespace) -> int:
    """Run target and ECU for ``--duration`` seconds; print the summary; return the exit code."""
    from hil.jit import compile_notice
    from hil.rt.report import render_summary
    from hil.runner.wallclock import TargetOptions, run_target

    cfg = config_from_args(args)
    options = TargetOptions.from_args(args)
    if args.ecu_thread:
        print("hil demo: target and ECU (a thread of the target's process) on python-can's "
              "in-process virtual bus (--ecu-thread)", flush=True)
        compile_notice(("target", "ecu"))
        report = _run_in_process(cfg, options, args.fuel_mode)
    else:
        config = choose_bus(args)
        note = "" if _bus_given(args) or config.get("interface") != "hil_shm" else (
            f" (no {DEFAULT_CHANNEL} here: hil's shared-memory bus; scripts/setup_vcan.sh makes one)")
        print(f"hil demo: target and ECU (its own process) on {describe_bus(config)}{note}",
              flush=True)
        ecu = subprocess.Popen(ecu_command(args, config))  # says itself when it compiles
        compile_notice("target")
        try:
            # the target sets up (DBC, trim, kernels) while the ECU process starts; the clock
            # starts once its first command is on the bus
            report = run_target(cfg, config, options,
                                before_start=lambda: wait_for_ecu(config, ecu, cfg.tree))
        finally:
            ecu.terminate()
            try:
                ecu.wait(timeout=_ECU_STOP_S)
            except subprocess.TimeoutExpired:
                ecu.kill()
                ecu.wait()
    print(render_summary(report))
    ecu_cmds = report.get("can", {}).get("rx", {}).get("ECU_Command", {})
    print(f"ECU commands accepted: {ecu_cmds.get('accepted', 0)} of {ecu_cmds.get('received', 0)}"
          f"; fail-safe entries: {report.get('can', {}).get('fail_safe_entries', 0)}")
    for label, path in (("report", options.report), ("signal log", options.log)):
        if path:
            print(f"{label}: {path}")
    if options.report:
        print(f"histogram: {Path(options.report).with_suffix('.png')}   "
              f"(hil report {options.report} prints the summary again)")
    return 0


def _run_in_process(cfg: Config, options: TargetOptions, fuel_mode: str | None) -> dict[str, Any]:
    import can

    from hil.can.settings import load_can
    from hil.ecu.calibration import calibration_from_config
    from hil.ecu.node import EcuNode
    from hil.runner.offline import with_fuel_mode
    from hil.runner.wallclock import run_target

    tree = with_fuel_mode(cfg.tree, fuel_mode) if fuel_mode else cfg.tree
    node = EcuNode(load_can(tree), calibration_from_config(tree))
    channel = f"hil-demo-{uuid.uuid4().hex[:8]}"
    stop = threading.Event()
    previous = sys.getswitchinterval()
    sys.setswitchinterval(_SWITCH_INTERVAL_S)
    with can.Bus(interface="virtual", channel=channel) as target_bus, \
            can.Bus(interface="virtual", channel=channel) as ecu_bus:
        thread = threading.Thread(target=node.run_realtime, args=(ecu_bus, stop), name="hil-ecu",
                                  daemon=True)
        thread.start()
        try:
            return run_target(cfg, {}, options, bus=target_bus)
        finally:
            stop.set()
            thread.join(timeout=2)
            sys.setswitchinterval(previous)
