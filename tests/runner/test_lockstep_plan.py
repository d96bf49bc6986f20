"""The lockstep runner's chunking against a step-by-step reference loop.

The runner hands everything between two ECU steps to one fused njit call and sends a frame due in
between (HIL_Engine2, 2.5 ms after HIL_Engine1) from a copy of the sensor state taken at its own
step. The reference here does the slow obvious thing: one model step at a time, every frame sent
at its own step. Both must give the same bytes on the bus and the same log (the ``meas_*``
columns log what the ECU was sent, so they change when the ECU's frames are sent: for
HIL_Engine2 at its own step in the reference, with the next ECU step in the runner)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.config import load_config
from hil.runner import steady_start
from hil.runner.datapath import DataPath
from hil.runner.offline import _Lockstep, simulate
from hil.scenario import load_scenario

DURATION_S = 0.6


def _reference(seed: int) -> tuple[np.ndarray, list[tuple[float, int, bytes]]]:
    cfg = load_config()
    dp = DataPath(cfg, load_scenario("paper_tipin"), dt_s=5e-4, record_period_s=1e-3, seed=seed,
                  with_ecu=True, record_rows=math.ceil(DURATION_S / 1e-3) + 2)
    dp.initialise()
    ls = _Lockstep(dp, "ams")
    steady_start.settle(dp, ls.node.cal)  # initial: steady with an ECU, as simulate does
    frames: list[tuple[float, int, bytes]] = []
    n_total = round(DURATION_S / dp.dt_s)
    try:
        while dp.step_index < n_total:
            k = dp.step_index
            t_s = k * dp.dt_s
            for frame in dp.encode_due_frames(k * dp.dt_ns, k, 0):
                frames.append((t_s, frame.arbitration_id, bytes(frame.data)))
                frame.timestamp = t_s
                dp.send_frames(ls.hil_bus, [frame])
            if k % ls.ecu_every == 0:
                while (msg := ls.ecu_bus.recv(0.0)) is not None:
                    ls.node.on_frame(msg, t_s)
                cmd = ls.node.step(t_s)
                frames.append((t_s, cmd.arbitration_id, bytes(cmd.data)))
                ls.ecu_bus.send(cmd)
                if (diag := ls.node.diag_message(t_s)) is not None:  # ECU_Diag, as the runner
                    frames.append((t_s, diag.arbitration_id, bytes(diag.data)))
                    ls.ecu_bus.send(diag)
                dp.service_commands(ls.hil_bus, k * dp.dt_ns)
            dp.advance(1)
    finally:
        ls.hil_bus.shutdown()
        ls.ecu_bus.shutdown()
    return dp.result({}).data, frames


@pytest.fixture(scope="module")
def runs() -> dict[str, object]:
    ref_data, ref_frames = _reference(seed=4)
    fast = simulate(load_config(), load_scenario("paper_tipin"), ecu="ams", seed=4,
                    duration_s=DURATION_S)
    return {"ref": ref_data, "ref_frames": ref_frames, "fast": fast}


def test_chunked_run_matches_step_by_step_reference(runs: dict[str, object]) -> None:
    fast = runs["fast"]
    ref = runs["ref"]
    assert isinstance(ref, np.ndarray)
    assert fast.data.shape == ref.shape
    for j, name in enumerate(fast.columns):
        if name in ("meas_ego_v",):
            continue
        np.testing.assert_array_equal(fast.data[:, j], ref[:, j], err_msg=name)


def test_engine2_measurement_logged_at_the_next_ecu_step(runs: dict[str, object]) -> None:
    """meas_ego_v (HIL_Engine2, sent at 2.5 ms + k*10 ms) shows the same values in both, the
    runner's 2.5 ms later, when its ECU step reads the frame: a frame sent at step k shows from
    the log row after it (rows every 1 ms), 3 rows later in the runner than in the reference."""
    fast = runs["fast"]
    ref = runs["ref"]
    assert isinstance(ref, np.ndarray)
    j = fast.columns.index("meas_ego_v")
    np.testing.assert_array_equal(fast.data[6:, j], ref[3:-3, j])
    assert np.isnan(fast.data[:6, j]).all()  # nothing sent before the first ECU step reads it
    assert np.unique(fast.data[6:, j]).size >= 2  # the EGO switches in this run


def test_due_times_from_the_schedule() -> None:
    cfg = load_config()
    dp = DataPath(cfg, load_scenario("idle"), dt_s=5e-4, record_period_s=1e-3, seed=0,
                  with_ecu=True, record_rows=10)
    tx = dp.transmitter
    assert tx.due_times_ns(0, 10_000_000) == []  # not started
    assert tx.due(0) == [0, 2]  # HIL_Engine1 and HIL_Status at 0
    ms = 1_000_000
    assert tx.due_times_ns(0, 10 * ms) == [2_500_000, 5 * ms]
    assert tx.due_times_ns(0, 5 * ms) == [2_500_000]  # before_ns is excluded
    assert tx.due_times_ns(5 * ms, 30 * ms) == [10 * ms, 12_500_000, 15 * ms, 20 * ms,
                                               22_500_000, 25 * ms]
    assert tx.due_times_ns(95 * ms, 101 * ms) == [100 * ms]
