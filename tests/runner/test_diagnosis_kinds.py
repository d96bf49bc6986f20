"""The reference ECU's reaction to every remaining sensor fault kind and to the actuator faults,
in lockstep (issue 10's acceptance: one test per sensor × fault kind; the three circuit faults
and the speed faults are in ``test_diagnosis_lockstep.py``).

docs/faults.md ("What each sensor fault sets"): a fault that keeps the input inside its range
(``stuck``, a ``stuck_at`` inside the range, ``offset``, ``gain``, ``drift``, ``noise``, ``slow``,
an ``intermittent`` short whose on parts are shorter than the debounce) sets no code; a
``stuck_at`` outside the range sets the circuit code within its debounce (0.1 s); only the MAF
has a plausibility check, P0101 (1 s), which a moderate rich gain error sets. No actuator fault
sets a code (no misfire, fuel-trim or EGR/IAC flow check is built). In every case the engine
runs on, and is back at its part-load point at the end of the gap after the window.

To keep the suite cheap there is one lockstep run per sensor and one for the actuators: that
group's faults in consecutive windows on ``part_load`` (2500 rpm, 10°, MAP ~40 kPa, ~28 g/s),
separated by gaps in which the engine settles and, after a window that sets a code, longer than
the heal time (1 s), so each code's set event falls in its own window and the next window starts
clean. A module-scoped fixture runs them once (~3 s); each (target, kind) is its own test id
judging its window of the log.

Bounds: the engine must not stall; the speed stays above 2000 rpm (the operating point is
~2490 rpm; the in-range faults moved it by < 80 rpm in the runs that set these bounds) and the
port A/F inside 12-17 (burnable, and what test_diagnosis_lockstep.py asks of limp home), except
where a case says why not (a MAF error fuels the ``ams`` ECU wrongly until P0101 or nothing
catches it: the EGO trim is off in the shipped calibration, ``ecu.ego.enabled: false``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest

from hil.config import Config
from hil.runner.offline import simulate
from hil.runner.recorder import SimResult
from hil.scenario import load_scenario

FIRST_AT_S = 0.2
#: a window of a fault that must set nothing: three debounces (0.1 s) long
WINDOW_S = 0.3
#: the engine settles between two windows
GAP_S = 0.2
#: after a window that set a code: longer than heal_s (1 s), so the next window starts clean
HEAL_GAP_S = 1.2
#: a MAF window: longer than the plausibility debounce (1 s), or "no P0101" would say nothing
MAF_WINDOW_S = 1.3
#: the code's debounce; late by at most one HIL_Engine2 period (10 ms) and one ECU step (5 ms),
#: as in test_diagnosis_lockstep.py, and for P0101 one speed-density evaluation more (every 4th
#: ECU step, 20 ms: hil.ecu.diagnosis_kernel.SD_EVERY)
DEBOUNCE_S = 0.1
PLAUSIBILITY_DEBOUNCE_S = 1.0
LATE_S = 0.010 + 0.005
SD_LATE_S = 0.020
#: the part-load point the engine must be back at, the last SETTLE_S of each gap (and of a
#: window that set a code: limp home)
SETTLE_S = 0.1
SETTLED_RPM = 2000.0
SETTLED_AF = (12.0, 17.0)


@dataclass(frozen=True)
class Case:
    """One fault window and the reaction docs/faults.md documents for it.

    :param kind: the test id's kind (``stuck_at_in``/``stuck_at_out`` name the two ``stuck_at``
        cases).
    :param entry: the fault entry without ``at_s``/``until_s``/``target``.
    :param code: the code it sets within its debounce, or None for none.
    :param window_s: how long the fault is active.
    :param gap_s: the gap after it (None: :data:`GAP_S`, or :data:`HEAL_GAP_S` after a code).
    :param af: the port A/F bounds over the window and its gap (None: not judged, e.g. while
        the fuel is cut); the gap's end is judged against :data:`SETTLED_AF` in every case.
    :param min_rpm: the lowest speed over the window and its gap.
    """

    kind: str
    entry: dict[str, Any]
    code: str | None = None
    window_s: float = WINDOW_S
    gap_s: float | None = None
    af: tuple[float, float] | None = SETTLED_AF
    min_rpm: float = SETTLED_RPM


def _sensor_cases(stuck_v: float, out_v: float, out_code: str) -> list[Case]:
    """The in-range kinds of one analog sensor, then a ``stuck_at`` outside its range."""
    return [
        Case("stuck", {"kind": "stuck"}),
        Case("stuck_at_in", {"kind": "stuck_at", "value_v": stuck_v}),
        Case("offset", {"kind": "offset", "offset_v": 0.1}),
        Case("gain", {"kind": "gain", "gain": 0.95}),
        Case("drift", {"kind": "drift", "rate_v_per_s": 0.5}),  # +0.15 V at the window's end
        Case("noise", {"kind": "noise", "sigma_v": 0.02}),
        Case("slow", {"kind": "slow", "tau_s": 0.2}),
        # a short to ground for the first 50 ms of each 0.1 s: half the debounce, and the
        # debounce restarts whenever the condition is absent, so the code never sets (the
        # substitute does take over for each on part)
        Case("intermittent", {"kind": "intermittent", "inner": "short_to_ground",
                              "duty": 0.5, "period_s": 0.1}),
        Case("stuck_at_out", {"kind": "stuck_at", "value_v": out_v}, code=out_code),
    ]


def _maf_cases() -> list[Case]:
    """The MAF's: every window longer than the 1 s plausibility debounce. At part load the MAF
    reads 2.34 V (1 + 4 sqrt(28/250)); P0101 wants MAF / speed-density outside 0.6-1.6."""
    w = MAF_WINDOW_S
    return [
        Case("stuck", {"kind": "stuck"}, window_s=w),
        # 2.5 V = 35 g/s, ratio ~1.25: in range and plausible, but the ams ECU fuels 25 % rich
        # for as long (measured A/F 11.9)
        Case("stuck_at_in", {"kind": "stuck_at", "value_v": 2.5}, window_s=w, af=(11.0, 17.0)),
        Case("offset", {"kind": "offset", "offset_v": 0.1}, window_s=w, af=(11.0, 17.0)),
        # x 1.17 on the voltage: 47 g/s, ratio ~1.7 -> P0101 at +1 s, then speed-density;
        # until then the engine runs rich (measured A/F 8.6, 2027 rpm). A lean error the same
        # size (x 0.88) stalls the engine before the 1 s debounce (docs/faults.md)
        Case("gain", {"kind": "gain", "gain": 1.17}, code="P0101", window_s=w, af=(8.0, 17.0),
             min_rpm=1800.0),
        Case("drift", {"kind": "drift", "rate_v_per_s": 0.1}, window_s=w, af=(11.0, 17.0)),
        Case("noise", {"kind": "noise", "sigma_v": 0.02}, window_s=w),
        Case("slow", {"kind": "slow", "tau_s": 0.2}, window_s=w),
        Case("intermittent", {"kind": "intermittent", "inner": "short_to_ground",
                              "duty": 0.5, "period_s": 0.1}, window_s=w),
        Case("stuck_at_out", {"kind": "stuck_at", "value_v": 0.3}, code="P0102"),
    ]


# volts at the ADC input (docs/faults.md): MAP/baro 0.25 + 4.5(P-10)/95 (limits 0.15/4.85 V),
# TPS 0.5 + 4a/90 (limits 0.25/4.75 V), EGO (limits 0.03/1.1 V), the NTC divider 4.76 V at
# -40 C, 2.23 V at 25 C, ~0.13 V at 150 C and ~0.36 V at 100 C (the hot limits: coolant and
# intake air 150 C, ambient 100 C); a stuck_at of 0.05 V reads ~205 C
SENSOR_CASES: dict[str, list[Case]] = {
    "map": _sensor_cases(2.5, 0.1, "P0107"),  # 57 kPa; 0.1 V = 6.9 kPa
    "baro": _sensor_cases(4.0, 0.1, "P2228"),  # 89 kPa
    "maf": _maf_cases(),
    "tps": _sensor_cases(1.5, 0.1, "P0122"),  # 22.5 deg; 0.1 V = -9 deg
    "ego": _sensor_cases(0.45, 2.0, "P0132"),
    "coolant": _sensor_cases(1.0, 0.05, "P0117"),  # ~58 C
    "manifold_air": _sensor_cases(2.0, 0.05, "P0112"),  # ~29 C
    "ambient": _sensor_cases(2.0, 0.05, "P0072"),
}

ACTUATOR_CASES: list[tuple[str, Case]] = [
    # all cylinders misfire for 0.1 s: the speed falls ~1300 rpm (the load keeps its 56.6 N m,
    # and the wall film refills before the torque is back) and recovers within ~0.7 s; the port
    # A/F of an unfuelled port means nothing, so it is judged only at the gap's end
    ("actuators.spark", Case("cut", {"kind": "cut"}, window_s=0.1, gap_s=1.0, af=None,
                             min_rpm=1000.0)),
    # 10 % more fuel than commanded, untrimmed (the EGO trim is off): A/F ~13.4
    ("actuators.injector", Case("flow_error", {"kind": "flow_error", "fraction": 0.1})),
    ("actuators.egr", Case("stuck", {"kind": "stuck", "value_pct": 30.0})),  # from 0 %
    ("actuators.iac", Case("stuck", {"kind": "stuck", "value_pct": 20.0})),  # from 32.5 %
    # 1e-5 m^2 choked at ~101 kPa is ~2.4 g/s, 8 % unmetered air: A/F ~16 untrimmed. Last in
    # the run: see test_vacuum_leak_step_ends_with_its_window
    ("engine.vacuum_leak", Case("step", {"kind": "step", "area_m2": 1e-5})),
]


@dataclass(frozen=True)
class Window:
    """A case placed on the run's clock: the fault on ``[at_s, until_s)``, its reaction judged
    on ``[at_s, next_s)`` (the window and the gap after it)."""

    case: Case
    at_s: float
    until_s: float
    next_s: float


def _schedule(target_cases: list[tuple[str, Case]]
              ) -> tuple[list[dict[str, Any]], dict[tuple[str, str], Window], float]:
    """The fault entries, the windows by (target, kind), and the run's length."""
    faults: list[dict[str, Any]] = []
    windows: dict[tuple[str, str], Window] = {}
    t = FIRST_AT_S
    for target, case in target_cases:
        until = t + case.window_s
        gap = case.gap_s if case.gap_s is not None else HEAL_GAP_S if case.code else GAP_S
        faults.append({**case.entry, "target": target, "at_s": t, "until_s": until})
        windows[(target, case.kind)] = Window(case, t, until, until + gap)
        t = until + gap
    return faults, windows, t


@dataclass(frozen=True)
class Run:
    """One group's lockstep run and its windows."""

    result: SimResult
    windows: dict[tuple[str, str], Window]


@pytest.fixture(scope="module")
def runs(cfg: Config) -> dict[str, Run]:
    """One lockstep run per sensor and one for the actuators (``{group: Run}``)."""
    scenario = load_scenario("part_load")
    groups: dict[str, list[tuple[str, Case]]] = {
        s: [(f"sensors.{s}", c) for c in cases] for s, cases in SENSOR_CASES.items()}
    groups["actuators"] = ACTUATOR_CASES
    out = {}
    for name, target_cases in groups.items():
        faults, windows, end_s = _schedule(target_cases)
        r = simulate(cfg, scenario, ecu="ams", seed=0, duration_s=end_s, faults=faults)
        out[name] = Run(r, windows)
    return out


def _settled(r: SimResult, t0_s: float, t1_s: float, what: str) -> None:
    t = r["time_s"]
    sel = (t >= t0_s) & (t < t1_s)
    rpm, af = r["speed_rpm"][sel], r["af_port"][sel]
    assert rpm.min() > SETTLED_RPM, (what, rpm.min())
    assert SETTLED_AF[0] <= af.min() and af.max() <= SETTLED_AF[1], (what, af.min(), af.max())


def _check(run: Run, target: str, kind: str) -> None:
    """The documented reaction to one window: its code (or none) within the debounce, the
    engine running through it, settled at the gap's end (and in limp home after a code)."""
    r, w = run.result, run.windows[(target, kind)]
    code = w.case.code
    target_col = "fault_" + target.replace(".", "_")
    t = r["time_s"]
    inside = (t >= w.at_s + 0.002) & (t < w.until_s - 0.002)
    assert (r[target_col][inside] > 0).all(), "the fault was not active in its window"
    sets = [(e["t_s"], e["code"]) for e in r.event_records
            if e["kind"] == "dtc_set" and w.at_s <= e["t_s"] < w.next_s]
    stalls = [e for e in r.event_records if e["kind"] == "engine_stalled" and e["t_s"] < w.next_s]
    assert not stalls, stalls
    if code is None:
        assert sets == [], sets
    else:
        debounce = PLAUSIBILITY_DEBOUNCE_S if code == "P0101" else DEBOUNCE_S
        late = LATE_S + (SD_LATE_S if code == "P0101" else 0.0)
        assert [c for _, c in sets] == [code], sets
        assert w.at_s + debounce - 1e-9 <= sets[0][0] <= w.at_s + debounce + late, sets
        assert (r["dtc_" + code][(t > sets[0][0] + 0.002) & (t < w.until_s)] == 1.0).all()
        _settled(r, w.until_s - SETTLE_S, w.until_s, "limp home")
    sel = (t >= w.at_s) & (t < w.next_s)
    rpm = r["speed_rpm"][sel]
    assert rpm.min() > w.case.min_rpm, rpm.min()
    if w.case.af is not None:
        af = r["af_port"][sel]
        assert w.case.af[0] <= af.min() and af.max() <= w.case.af[1], (af.min(), af.max())
    _settled(r, w.next_s - SETTLE_S, w.next_s, "after the window")


SENSOR_IDS = [(s, c.kind) for s, cases in SENSOR_CASES.items() for c in cases]


@pytest.mark.parametrize(("sensor", "kind"), SENSOR_IDS, ids=[f"{s}-{k}" for s, k in SENSOR_IDS])
def test_sensor_fault_kind_reaction(runs: dict[str, Run], sensor: str, kind: str) -> None:
    _check(runs[sensor], f"sensors.{sensor}", kind)


@pytest.mark.parametrize(("target", "kind"), [
    pytest.param(t, c.kind, id=f"{t.split('.')[1]}-{c.kind}")
    for t, c in ACTUATOR_CASES])
def test_actuator_fault_reaction(runs: dict[str, Run], target: str, kind: str) -> None:
    _check(runs["actuators"], target, kind)


def test_vacuum_leak_step_ends_with_its_window(runs: dict[str, Run]) -> None:
    """A leak step is one constant extra area on its window (docs/faults.md: 'a leak step is
    added once; the healthy values return at the first service after the window')."""
    r, w = runs["actuators"].result, runs["actuators"].windows[("engine.vacuum_leak", "step")]
    t, leak = r["time_s"], r["mdot_leak_kg_s"]
    early = leak[(t >= w.at_s + 0.02) & (t < w.at_s + 0.05)]
    late = leak[(t >= w.until_s - 0.03) & (t < w.until_s)]
    # an orifice at a near-constant MAP: the flow of a constant area changes little
    assert late.mean() == pytest.approx(early.mean(), rel=0.2), (early.mean(), late.mean())
    assert (leak[t >= w.until_s + 0.01] == 0.0).all(), leak[t >= w.until_s + 0.01].max()


#: the decoded value a stuck_at inside the range must give the ECU (the log's ``meas_*``
#: columns; the NTC inputs have none): MAP 10 + 95 (2.5 - 0.25) / 4.5, MAF 250 ((2.5 - 1) / 4)^2,
#: TPS 90 (1.5 - 0.5) / 4, EGO the voltage itself; within one 8-bit code (10-bit for TPS)
DECODED = [("map", "meas_map_kpa", 57.5, 0.4), ("maf", "meas_maf_g_s", 35.16, 0.6),
           ("tps", "meas_tps_deg", 22.5, 0.1), ("ego", "meas_ego_v", 0.45, 0.02)]


@pytest.mark.parametrize(("sensor", "column", "value", "tol"), DECODED,
                         ids=[d[0] for d in DECODED])
def test_stuck_at_in_range_reaches_the_ecu(runs: dict[str, Run], sensor: str, column: str,
                                           value: float, tol: float) -> None:
    """The in-range faults set nothing because they stay in range, not because they never reach
    the ECU: the decoded input holds the stuck value through the window."""
    r, w = runs[sensor].result, runs[sensor].windows[(f"sensors.{sensor}", "stuck_at_in")]
    t = r["time_s"]
    seen = r[column][(t >= w.at_s + 0.02) & (t < w.until_s)]
    assert abs(seen - value).max() <= tol, (seen.min(), seen.max())
