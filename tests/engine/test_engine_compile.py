"""Compile structure of the plant: one specialisation per kernel, no literal-driven recompiles.

Numba compiles a function called from njit code once per distinct argument type, and a module
constant passed as an argument is a *literal* type (``Literal[int](3)``): passing the delay
channels ``H_*`` directly would compile ``ring_read`` six times, a ``True``/``False`` flag the
step core twice. These tests pin the structure that keeps the first compile short: the physics
is compiled once, in ``step`` (``evaluate`` runs ``step``), and the subsystem cores once each,
shared by ``step`` and the trim.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, types

from hil.config.loader import load_config
from hil.engine import delay, flows, fuel, kernel, steady_balance, torque, trim
from hil.engine import layout as lay
from hil.engine.model import EngineModel, default_inputs
from hil.engine.params import params_from_config


def _literal_positions(dispatcher: object) -> set[int]:
    sigs = dispatcher.signatures  # type: ignore[attr-defined]
    return {i for sig in sigs for i, t in enumerate(sig) if isinstance(t, types.Literal)}


def _twin(dispatcher: Any) -> Any:
    """An uncached copy of a kernel: compiling it types every call into the real callees.

    (A kernel loaded from Numba's cache never touches its callees' dispatchers, so their
    ``signatures`` would say nothing.)
    """
    options = {k: v for k, v in dispatcher.targetoptions.items() if k != "nopython"}
    return njit(cache=False, **options)(dispatcher.py_func)


def test_step_evaluate_and_trim_share_one_compiled_core() -> None:
    tree = load_config().tree
    p = params_from_config(tree)
    m = EngineModel(p, 5e-4)
    u = default_inputs(tree)
    u[lay.U_THROTTLE_DEG] = 8.0
    assert _twin(trim.trim_nb)(m.st, p, u, 5e-4) == trim.TRIM_OK
    y_eval = np.empty(lay.N_Y)
    assert _twin(kernel.step)(m.st, p, u, 5e-4, m.y) == lay.STATUS_OK
    # evaluate runs the step (one compiled copy of the physics, inlined into step alone): with
    # the step called as the runners call it, there is still one specialisation of it
    assert kernel.step(m.st, p, u, 5e-4, m.y) == lay.STATUS_OK
    assert kernel.evaluate(m.st, p, u, 5e-4, y_eval) == lay.STATUS_OK
    assert len(kernel.step.signatures) == 1
    # the delay channel reaches ring_read as a plain int64, never as a literal per channel
    assert 3 not in _literal_positions(delay.ring_read)
    # the trim is built from the kernel's own *_tab cores (compiled once, shared with step)
    w = float(m.st.x[kernel.X_SPEED_RAD_S])
    pman, x_egr = _twin(steady_balance.manifold_balance)(p, u, w)
    assert len(steady_balance.steady_point.signatures) == 1
    _twin(steady_balance.steady_point)(p, u, w, pman, x_egr)
    for core in (flows.air_in_tab, flows.port_flow_tab, flows.exhaust_tab, flows.orifice_tab,
                 fuel.injection_tab, torque.indicated_tab, torque.friction_tab, torque.mbt_tab):
        assert len(core.signatures) == 1, core.py_func.__name__
