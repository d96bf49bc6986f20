"""``hil plot``: the paper's Figs. 14-19 panels from one signal log, or several logs overlaid."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    """Add the ``plot`` subcommand."""
    p = sub.add_parser("plot", help="draw the paper's figure panels from signal logs (CSV)")
    p.add_argument("logs", nargs="+", help="signal log(s) written by hil sim / hil run")
    p.add_argument("--out", required=True, metavar="PNG", help="output image")
    p.add_argument("--labels", nargs="*", help="legend labels when overlaying several logs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plot one log, or overlay several."""
    from hil.plot import compare_logs, plot_log

    if len(args.logs) == 1:
        plot_log(args.logs[0], args.out)
    else:
        compare_logs(args.logs, args.labels or args.logs, args.out)
    print(f"plot: {args.out}")
    return 0
