"""``hil sim``: an offline run in virtual time, plant only or in lockstep with the reference ECU."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil.cli.common import add_config_arguments, config_from_args


def register(sub: Any) -> None:
    """Add the ``sim`` subcommand."""
    p = sub.add_parser(
        "sim",
        help="offline run: plant only, or plant + reference ECU in lockstep over a virtual CAN bus",
        description="Run a scenario in virtual time, as fast as possible, and write the signal log.",
    )
    p.add_argument("--scenario", required=True, help="scenario YAML (a path, or a shipped name "
                   "such as paper_tipin)")
    add_config_arguments(p)
    p.add_argument("--dt", type=float, default=None, metavar="S",
                   help="model step in seconds (default: engine.step_s of the config, 0.0005)")
    p.add_argument("--record-period", type=float, default=1e-3, metavar="S",
                   help="signal-log sample period in seconds (default 0.001)")
    p.add_argument("--ecu", choices=("none", "ams", "speed-density"), default="none",
                   help="none: ideal feed-forward fuel and MBT spark (plant only); ams or "
                   "speed-density: the reference ECU in lockstep with that fuelling baseline")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the ADC noise generator (same seed => byte-identical log)")
    p.add_argument("--out", required=True, metavar="FILE", help="signal log (.csv; .mf4 too "
                   "when the mdf extra is installed)")
    p.add_argument("--plot", metavar="PNG", help="also draw the paper's figure panels to PNG")
    p.add_argument("--quiet", action="store_true", help="do not print the summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the scenario, write the log (and plot), print a short summary."""
    from hil.jit import compile_notice
    from hil.runner.offline import simulate
    from hil.runner.recorder import write_log
    from hil.scenario import load_scenario

    cfg = config_from_args(args)
    scenario = load_scenario(args.scenario)
    compile_notice("sim" if args.ecu == "none" else ("sim", "frames", "ecu"))
    result = simulate(
        cfg,
        scenario,
        dt_s=args.dt,
        record_period_s=args.record_period,
        ecu=None if args.ecu == "none" else args.ecu,
        seed=args.seed,
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_log(result, out)
    if args.plot:
        from hil.plot import plot_log

        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        plot_log(result.as_dict(), args.plot)
    if not args.quiet:
        print(result.summary_text())
        print(f"log: {out}" + (f"   plot: {args.plot}" if args.plot else ""))
    return 0
