"""A steady closed-loop start: ``initial: steady`` with an ECU trims the plant under the ECU's
t = 0 command (issue 12, item 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.config import load_config
from hil.errors import ModelError
from hil.io.actuators import Commands
from hil.runner import steady_start
from hil.runner.offline import simulate
from hil.scenario import load_scenario

#: the SOItoIVC values of the injection-timing sweep (configs/sweeps/fuel_soi.yaml)
SOI_DEG = (0.0, 240.0, 312.0, 480.0, 720.0)


@pytest.mark.parametrize("soi_deg", SOI_DEG)
def test_paper_example_starts_steady_for_every_soi(soi_deg: float) -> None:
    # only the ECU's key: the open-loop SOI stays at its default (312 deg)
    cfg = load_config(overrides=[f"ecu.injector.soi_to_ivc_deg={soi_deg}"])
    r = simulate(cfg, load_scenario("paper_tipin"), ecu="ams", duration_s=0.5)
    af = r["af_port"]
    target = float(cfg.get("ecu.fuel.target_af"))
    assert np.all(np.abs(af - target) <= 0.3), (soi_deg, float(af.min()), float(af.max()))
    assert float(np.median(r["cmd_soi_deg"][1:])) == soi_deg
    # the first ECU step finds the plant where the trim left it: nothing moves before the
    # EGO trim starts (its P jump is the first change)
    first_20ms = af[r["time_s"] <= 0.02]
    assert float(np.ptp(first_20ms)) < 0.02


def test_plant_only_start_is_the_open_loop_trim() -> None:
    cfg = load_config(overrides=["ecu.injector.soi_to_ivc_deg=0"])
    r = simulate(cfg, load_scenario("paper_tipin"), duration_s=0.01)
    assert float(r["af_port"][0]) == pytest.approx(float(cfg.get("actuators.open_loop.target_af")))


def test_a_command_that_never_settles_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = iter(range(1000))

    def drifting(*_: object) -> tuple[Commands, bytes]:
        n = next(calls)
        return Commands(4.0 + 0.01 * n, 312.0, 20.0, 0.0, 30.0), n.to_bytes(8, "little")

    monkeypatch.setattr(steady_start, "ecu_command_at_start", drifting)
    cfg = load_config()
    with pytest.raises(ModelError) as err:
        simulate(cfg, load_scenario("paper_tipin"), ecu="ams", duration_s=0.01)
    text = str(err.value)
    assert text.startswith("initial: steady with the ECU: its t = 0 command did not settle in "
                           f"{steady_start.MAX_ITERATIONS} iterations of trim and ECU step")
    assert "(residual of the last one: pulse_width_ms " in text


def test_no_steady_state_under_the_ecu_starts_open_loop_with_an_event(tmp_path: Path) -> None:
    # 25 % lean: the ECU cannot hold 56.6 N m at 10 deg (tests/verify's miscalibrated case)
    path = tmp_path / "load.yaml"
    path.write_text("duration_s: 0.05\ninitial: steady\n"
                    "inputs: {throttle_deg: 10.0, load_torque_nm: 56.6}\n")
    cfg = load_config(overrides=["ecu.injector.flow_g_s=3.25"])
    r = simulate(cfg, load_scenario(str(path)), ecu="ams")
    kinds = [e["kind"] for e in r.event_records]
    assert kinds[0] == "steady_start_open_loop"
    assert r.events[0].startswith("initial: steady: no steady state under the ECU's t = 0 "
                                  "command (pulse_width_ms=")
    assert r.events[0].endswith("; the plant starts from the open-loop steady state")
    assert float(r["af_port"][0]) == pytest.approx(float(cfg.get("actuators.open_loop.target_af")))
