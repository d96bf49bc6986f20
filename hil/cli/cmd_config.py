"""``hil config``: print the validated configuration after layering and overrides, and which
commands come from the open-loop configuration (with their values) and which sensors are not
sent, as the signal map resolved against the DBC leaves them out."""

from __future__ import annotations

import argparse
from typing import Any

import yaml

from hil.cli.common import add_config_arguments, config_from_args


def register(sub: Any) -> None:
    """Add the ``config`` subcommand."""
    p = sub.add_parser("config", help="print the validated configuration (YAML)")
    add_config_arguments(p)
    p.add_argument("--section", help="print only this section (e.g. engine)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the configuration (or one section), its digest, and what the signal map carries."""
    from hil.can.settings import load_can
    from hil.io.open_loop import describe_listing, open_loop_listing

    cfg = config_from_args(args)
    cmap = load_can(cfg.tree)
    tree = cfg.tree if not args.section else {args.section: cfg.get(args.section)}
    print(f"# sources: {', '.join(cfg.sources)}; overrides: {list(cfg.overrides)}")
    print(f"# digest: {cfg.digest}")
    print(f"# can: {cmap.dbc.path}")
    for line in describe_listing(open_loop_listing(cfg.tree, cmap)):
        print(f"# can: {line}")
    print(yaml.safe_dump(tree, sort_keys=False, width=120))
    return 0
