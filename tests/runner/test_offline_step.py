"""Offline runs step at ``engine.step_s`` and read no ``realtime`` key (issue 8, item 7)."""

from __future__ import annotations

import dataclasses

from hil.config import Config, load_config
from hil.runner.offline import simulate
from hil.scenario import load_scenario


def test_offline_runs_need_no_realtime_section(cfg: Config) -> None:
    # a tree without the section: any read of a realtime key would be a KeyError
    tree = {k: v for k, v in cfg.tree.items() if k != "realtime"}
    no_rt = dataclasses.replace(cfg, tree=tree)
    scenario = load_scenario("paper_tipin")
    for ecu in (None, "ams"):
        res = simulate(no_rt, scenario, ecu=ecu, duration_s=0.02)
        assert res.info["dt_s"] == cfg.get("engine.step_s") == 5e-4


def test_the_step_is_the_engines_not_the_tick_period() -> None:
    cfg = load_config(overrides=["engine.step_s=0.001", "realtime.period_s=0.0002"])
    res = simulate(cfg, load_scenario("paper_tipin"), duration_s=0.02)
    assert res.info["dt_s"] == 0.001
    assert simulate(cfg, load_scenario("paper_tipin"), dt_s=0.0025, duration_s=0.01).info["dt_s"] \
        == 0.0025  # hil sim --dt
