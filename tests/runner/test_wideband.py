"""The wideband EGO in lockstep: the example map sends lambda on a page of a multiplexed frame,
and the reference ECU's proportional trim holds the same A/F band as the narrowband trim does
(tests/runner/test_closed_loop.py) despite 10 % richer injectors."""

from __future__ import annotations

import pytest

from hil.config import load_config
from hil.resources import resource_path
from hil.runner.offline import simulate
from hil.scenario import load_scenario


@pytest.mark.slow
def test_wideband_trim_holds_the_narrowband_band() -> None:
    cfg = load_config([resource_path("configs/examples/generic_ems_wideband.yaml")],
                      overrides=["disturbances.injector_flow_scale=1.10", "ecu.ego.enabled=true"])
    r = simulate(cfg, load_scenario("part_load"), ecu="ams", record_period_s=0.01, seed=0,
                 duration_s=6.0)
    t = r["time_s"]
    late = t > 4.5
    # the narrowband case's band: a mean port A/F of 14.6 +- 0.2 (here without a limit cycle)
    assert r["af_port"][late].mean() == pytest.approx(14.6, abs=0.2)
    assert r["af_port"][t < 1.0].mean() == pytest.approx(14.6 / 1.10, abs=0.25)  # before the trim
    # the log says what was sent: the measured lambda at LambdaAct's 0.001, never a voltage
    assert "meas_ego_lambda" in r.columns and "meas_ego_v" not in r.columns
    lam = r["meas_ego_lambda"][late]
    assert lam.mean() == pytest.approx(1.0, abs=0.01)
    assert abs(lam * 1000 - (lam * 1000).round()).max() < 1e-6
    assert "sens_ego_wb_lambda" in r.columns
    summary = r.info["signal_map"]
    assert summary["open_loop_commands"] == {}
    assert summary["unsent_sensors"] == []
