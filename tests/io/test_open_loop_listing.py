"""What a map leaves to the open-loop configuration, with the values: the listing, ``hil config``,
the deadline report's summary and the offline run summary."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from hil.can.settings import load_can
from hil.cli import main
from hil.io.codec import Codec
from hil.io.open_loop import describe_listing
from hil.rt.report import render_summary
from hil.runner.recorder import SimResult


def subset_tree(tree: dict[str, Any]) -> dict[str, Any]:
    """The default map without the pulse width, spark, EGR and the MAF voltage."""
    from hil.can.signal_map import DEFAULT_MAP

    t = copy.deepcopy(tree)
    smap = copy.deepcopy(DEFAULT_MAP)
    for q in ("pulse_width_ms", "spark_adv_deg", "egr_pct"):
        del smap["commands"][q]
    del smap["sensors"]["maf_v"]
    t["can"]["signal_map"] = smap
    return t


EXPECTED = [
    "commands from the open-loop configuration: pulse_width_ms = ideal feed-forward fuel at "
    "A/F 14.6 (actuators.open_loop.target_af), spark_adv_deg = MBT spark (+ EGR correction) from "
    "the true state (actuators.open_loop.spark), egr_pct = 0 % (actuators.open_loop.egr_pct)",
    "sensors not sent: maf_v",
]


def test_the_listing_names_commands_values_and_sensors(tree: dict[str, Any]) -> None:
    t = subset_tree(tree)
    listing = Codec(load_can(t), t).map_listing
    assert list(listing["open_loop_commands"]) == ["pulse_width_ms", "spark_adv_deg", "egr_pct"]
    assert listing["open_loop_commands"]["egr_pct"] == {
        "from": "actuators.open_loop.egr_pct", "value": 0.0, "unit": "%", "text": "0 %"}
    assert listing["unsent_sensors"] == ["maf_v"]
    assert listing["summary"] == EXPECTED == describe_listing(listing)
    t["actuators"]["open_loop"]["spark"] = 12.5
    spark = Codec(load_can(t), t).map_listing["open_loop_commands"]["spark_adv_deg"]
    assert (spark["value"], spark["text"]) == (12.5, "12.5 deg")
    full = Codec(load_can(tree), tree).map_listing
    assert full["summary"] == ["commands from the open-loop configuration: none",
                               "sensors not sent: none"]


def test_hil_config_with_a_subset_map(tmp_path: Any, tree: dict[str, Any],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    import yaml

    path = tmp_path / "subset.yaml"
    path.write_text(yaml.safe_dump({"can": subset_tree(tree)["can"]}))
    assert main(["config", "--config", str(path), "--section", "can"]) == 0
    out = capsys.readouterr().out
    assert [f"# can: {line}" for line in EXPECTED] == [
        line for line in out.splitlines() if line.startswith("# can: commands")
        or line.startswith("# can: sensors")]


def test_the_reports_list_them(tree: dict[str, Any]) -> None:
    t = subset_tree(tree)
    listing = Codec(load_can(t), t).map_listing
    text = render_summary({"can": {"signal_map": listing}})
    assert text.splitlines()[-2:] == [f"can: {line}" for line in EXPECTED]
    result = SimResult(columns=("time_s", "speed_rad_s", "af_port", "map_kpa", "pexh_kpa",
                                "mdot_ao_kg_s"), data=np.ones((2, 6)),
                       info={"signal_map": listing})
    assert result.summary_text().splitlines()[-2:] == [f"can: {line}" for line in EXPECTED]
