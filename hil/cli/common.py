"""Options shared by several subcommands: configuration layering and seeds."""

from __future__ import annotations

import argparse

from hil.config import Config, load_config


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` (repeatable overlays on the default engine) and ``--set key.path=value``."""
    group = parser.add_argument_group("configuration")
    group.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="FILE",
        help="configuration overlay (YAML) on the default 3.8 L V6; repeatable, later wins",
    )
    group.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override one configuration value, e.g. --set engine.inertia_kg_m2=0.12",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    """Load and validate the configuration named by the common options."""
    return load_config(args.config, args.overrides)
