"""What a signal map leaves to the open-loop configuration, with the values, for the reports.

A map may carry a subset of the contract (docs/can.md, *A subset*): the commands it does not
carry come from ``actuators.open_loop``, the sensors it does not carry are not sent.
:func:`open_loop_listing` says which, with the value each command then has, in one JSON-ready
mapping; :func:`describe_listing` renders it as the lines ``hil config``, the ``hil sim`` summary
and the deadline report's summary print. The codec computes it once (:attr:`Codec.map_listing`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hil.can.signal_map import COMMANDS, CanMap


def _command_value(name: str, ol: Mapping[str, Any]) -> dict[str, Any]:
    """The open-loop value of one command, the key it comes from and what it means."""
    if name == "pulse_width_ms":
        af = float(ol["target_af"])
        return {"from": "actuators.open_loop.target_af", "value": af,
                "text": f"ideal feed-forward fuel at A/F {af:g}"}
    if name == "spark_adv_deg":
        spark = ol["spark"]
        if spark == "mbt":
            return {"from": "actuators.open_loop.spark", "value": "mbt",
                    "text": "MBT spark (+ EGR correction) from the true state"}
        return {"from": "actuators.open_loop.spark", "value": float(spark), "unit": "deg",
                "text": f"{float(spark):g} deg"}
    unit = COMMANDS[name]
    value = float(ol[name])
    return {"from": f"actuators.open_loop.{name}", "value": value, "unit": unit,
            "text": f"{value:g} {unit}"}


def open_loop_listing(tree: Mapping[str, Any], cmap: CanMap) -> dict[str, Any]:
    """The commands the map leaves to the open-loop configuration (with their values) and the
    sensors it does not send.

    :param tree: the validated configuration tree (``actuators.open_loop``).
    :param cmap: the resolved signal map.
    :returns: ``{"dbc": path, "open_loop_commands": {name: {"from", "value", "text"[, "unit"]}},
        "unsent_sensors": [name, ...], "summary": [two lines]}``, commands in the one ordering of
        the commands; ``summary`` is :func:`describe_listing` (a report explains itself).
    """
    ol = tree["actuators"]["open_loop"]
    listing: dict[str, Any] = {
        "dbc": str(cmap.dbc.path),
        "open_loop_commands": {name: _command_value(name, ol) for name in cmap.open_loop_commands},
        "unsent_sensors": list(cmap.unsent_sensors),
    }
    listing["summary"] = describe_listing(listing)
    return listing


def describe_listing(listing: Mapping[str, Any]) -> list[str]:
    """Two lines: the open-loop commands with their values and sources, the sensors not sent.

    ``commands from the open-loop configuration: egr_pct = 0 % (actuators.open_loop.egr_pct)``
    and ``sensors not sent: maf_v`` (``none`` when the map carries everything).
    """
    commands = listing.get("open_loop_commands") or {}
    cmd = ", ".join(f"{name} = {c['text']} ({c['from']})" for name, c in commands.items())
    sensors = ", ".join(listing.get("unsent_sensors") or ())
    return [f"commands from the open-loop configuration: {cmd or 'none'}",
            f"sensors not sent: {sensors or 'none'}"]


__all__ = ["describe_listing", "open_loop_listing"]
