"""The njit controller step against the former pure-Python controller: bit-identical outputs.

``reference_controller.py`` is the pure-Python :class:`ReferenceEcu` as it was before the step
became an njit kernel (kept verbatim). Both are driven with the same seeded, partly random input
sequences (operating points from idle to the rev limiter, sensor noise, implausible, NaN and
infinite values, stale and missing frames, repeated, irregular and backward times) under several
calibrations, and every output field must agree bit for bit (``-0.0`` vs ``0.0`` and NaN included)
at every step, as must the integrators. No tolerance: the kernel repeats the reference's float
operations in the same order.
"""

from __future__ import annotations

import copy
import itertools
import math
import struct
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from reference_controller import ReferenceEcu as PythonEcu

from hil.ecu import EcuCalibration, EcuInputs, EcuOutputs, ReferenceEcu, calibration_from_config
from hil.ecu import layout as lay
from hil.ecu.packed import pack_calibration
from hil.ecu.tables import lookup1d, lookup2d
from hil.lookup import Lookup1D, Lookup2D

PERIOD_S = 0.005
N_STEPS = 3000

#: a non-zero EGR schedule (the default one is all zero, so the EGR path would be skipped); values
#: outside [0, 100] % exercise the clamp
EGR_SCHEDULE = {
    "speed_rpm": [0.0, 1500.0, 3000.0, 7000.0],
    "map_kpa": [10.0, 40.0, 70.0, 105.0],
    "values": [[0.0, 0.0, 0.0, 0.0],
               [0.0, 12.5, 20.0, -5.0],
               [0.0, 18.0, 35.0, 5.0],
               [0.0, 4.0, 130.0, 0.0]],
}


def _variant(default_tree: dict[str, Any], *, fuel_mode: str = "ams", transient: bool = False,
             ego: bool = False, injector: str = "linear", egr: bool = False,
             idle: bool = True) -> EcuCalibration:
    tree = copy.deepcopy(default_tree)
    ecu = tree["ecu"]
    ecu["fuel_mode"] = fuel_mode
    ecu["fuel"]["transient"]["enabled"] = transient
    ecu["ego"]["enabled"] = ego
    ecu["injector"]["model"] = injector
    if injector == "table":
        # long pulses allowed, so fuel beyond the table's last point (its last slope) is reached
        ecu["injector"].update(max_pulse_width_ms=65.0, max_duty=1.0)
    if egr:
        ecu["egr"]["schedule"] = copy.deepcopy(EGR_SCHEDULE)
    ecu["idle"]["enabled"] = idle
    return calibration_from_config(tree)


VARIANTS: dict[str, dict[str, Any]] = {
    "ams-default": {},
    "ams-transient-ego": {"transient": True, "ego": True},
    "sd-transient-ego-egr": {"fuel_mode": "speed-density", "transient": True, "ego": True,
                             "egr": True},
    "ams-table-egr-ego": {"injector": "table", "egr": True, "ego": True},
    "sd-table-noidle": {"fuel_mode": "speed-density", "injector": "table", "idle": False,
                        "ego": True},
    "sd-linear-transient": {"fuel_mode": "speed-density", "transient": True},
}
#: the variants also run with a wideband EGO (the trim on ego_lambda)
WIDEBAND: dict[str, dict[str, Any]] = {
    "ams-transient-ego-wideband": {"transient": True, "ego": True},
    "sd-table-noidle-wideband": {"fuel_mode": "speed-density", "injector": "table",
                                 "idle": False, "ego": True},
}

#: operating points (speed_rpm, map_kpa, maf_g_s, throttle_deg): idle, part load, full load, the
#: rev limiter's band, cranking, stopped, a rich low-speed full-MAF point (long pulses)
POINTS = (
    (700.0, 30.0, 3.8, 0.0),
    (650.0, 32.0, 4.2, 0.5),
    (1160.0, 35.0, 6.0, 0.8),
    (2500.0, 25.0, 15.2, 5.0),
    (2500.0, 60.0, 40.0, 20.0),
    (4000.0, 95.0, 150.0, 80.0),
    (6900.0, 100.0, 240.0, 90.0),
    (7100.0, 100.0, 245.0, 90.0),
    (150.0, 95.0, 1.0, 2.0),
    (0.0, 101.3, 0.0, 0.0),
    (1000.0, 100.0, 200.0, 60.0),
)

#: replacements for a sensor value: implausible, NaN and infinite
BAD_VALUES = (math.nan, math.inf, -math.inf, -1.0e3, 1.0e5, -0.0)


def input_sequence(seed: int, n: int = N_STEPS) -> Iterator[tuple[EcuInputs, float]]:
    """``n`` (inputs, t_s) pairs: piecewise operating points with noise, faults and odd times."""
    rng = np.random.default_rng(seed)
    t_s = float(rng.uniform(-1.0, 10.0))
    point = POINTS[0]
    ego_v = 0.45
    for k in range(n):
        if k % 150 == 0:
            point = POINTS[int(rng.integers(len(POINTS)))]
        speed, map_kpa, maf, tps = point
        if rng.random() < 0.01:  # a throttle step (an EGO transient) within the segment
            tps += float(rng.uniform(-3.0, 10.0))
        # a switching EGO sensor: flips between lean and rich every few tens of ms
        if rng.random() < 0.08:
            ego_v = 0.1 if ego_v > 0.5 else 0.8
        values = {
            "speed_rpm": speed + float(rng.normal(0.0, 15.0)),
            "map_kpa": map_kpa + float(rng.normal(0.0, 0.5)),
            "maf_g_s": maf * (1.0 + float(rng.normal(0.0, 0.02))),
            "throttle_deg": tps + float(rng.normal(0.0, 0.05)),
            "maf_v": 2.0,
            "ego_v": ego_v + float(rng.normal(0.0, 0.02)),
            "ego_lambda": (0.93 if ego_v > 0.5 else 1.06) + float(rng.normal(0.0, 0.01)),
            "manifold_temp_degc": 27.0 + float(rng.normal(0.0, 1.0)),
            "coolant_temp_degc": 90.0 if k % 1000 > 100 else 40.0,  # a cold phase now and then
            "ambient_temp_degc": 25.0,
            "baro_kpa": 101.3,
            "engine1_age_s": float(rng.uniform(0.0, 0.01)),
            "engine2_age_s": float(rng.uniform(0.0, 0.02)),
        }
        for name in ("speed_rpm", "map_kpa", "maf_g_s", "throttle_deg", "ego_v", "ego_lambda",
                     "manifold_temp_degc", "coolant_temp_degc"):
            if rng.random() < 0.01:
                values[name] = BAD_VALUES[int(rng.integers(len(BAD_VALUES)))]
        for name in ("engine1_age_s", "engine2_age_s"):
            r = rng.random()
            if r < 0.01:
                values[name] = math.inf  # never received
            elif r < 0.02:
                values[name] = 0.05 + float(rng.uniform(0.0, 0.1))  # beyond the timeout
            elif r < 0.025:
                values[name] = 0.05  # exactly the timeout (not stale)
            elif r < 0.03:
                values[name] = math.nan
        yield EcuInputs(**values), t_s
        r = rng.random()
        if r < 0.03:
            pass  # repeated time: dt = 0
        elif r < 0.05:
            t_s += float(rng.uniform(0.0, 0.02))  # irregular
        elif r < 0.06:
            t_s += float(rng.uniform(0.05, 2.0))  # a pause beyond 4 periods
        elif r < 0.065:
            t_s -= 0.003  # backwards: dt clamped to 0
        else:
            t_s += PERIOD_S


def _bits(values: Any) -> list[int]:
    """Every field as its IEEE-754 bit pattern (so -0.0 != 0.0 and NaN == NaN of the same bits)."""
    return [struct.unpack("<q", struct.pack("<d", float(v)))[0] for v in values]


def assert_same(got: EcuOutputs, want: EcuOutputs, msg: str) -> None:
    """``got`` and ``want`` equal bit for bit, and of the same Python types."""
    assert [type(v) for v in got] == [type(v) for v in want], msg
    if _bits(got) != _bits(want):
        diff = {f: (g, w) for f, g, w in zip(EcuOutputs._fields, got, want, strict=True)
                if _bits([g]) != _bits([w])}
        pytest.fail(f"{msg}: {diff}")


@pytest.mark.parametrize("variant", [*VARIANTS, *WIDEBAND])
@pytest.mark.parametrize("seed", [1, 2])
def test_kernel_matches_python_reference(default_tree: dict[str, Any], variant: str,
                                         seed: int) -> None:
    wideband = variant in WIDEBAND
    cal = _variant(default_tree, **(WIDEBAND if wideband else VARIANTS)[variant])
    fast = ReferenceEcu(cal, wideband_ego=wideband)
    slow = PythonEcu(cal, wideband_ego=wideband)
    seen = np.zeros(lay.N_OUT)
    for k, (inputs, t_s) in enumerate(input_sequence(seed)):
        got, want = fast.step(inputs, t_s), slow.step(inputs, t_s)
        msg = f"{variant}, seed {seed}, step {k}, t={t_s!r}, inputs {inputs}"
        assert_same(got, want, msg)
        assert _bits([fast.idle_integrator_pct, fast.ego_integrator]) == _bits(
            [slow.idle_integrator_pct, slow.ego_integrator]), msg
        seen += np.array(got, dtype=np.float64) != 0.0
        if k == N_STEPS // 2:  # a power-on reset in the middle of the run
            fast.reset()
            slow.reset()
    # the sequence reaches the branches it is meant to test
    assert seen[lay.O_FUEL_CUT] > 0 and seen[lay.O_FAULTS] > 0 and seen[lay.O_PULSE_WIDTH_MS] > 0
    assert seen[lay.O_IDLE_ACTIVE] > 0 if cal.idle.enabled else seen[lay.O_IDLE_ACTIVE] == 0
    if cal.ego.enabled:
        assert seen[lay.O_EGO_ACTIVE] > 0
    if not cal.egr_schedule.is_zero():
        assert seen[lay.O_EGR_PCT] > 0


def test_step_into_is_step_on_arrays(cal: EcuCalibration) -> None:
    """The array path writes the same outputs as the NamedTuple path, into one reused array."""
    a, b = ReferenceEcu(cal), ReferenceEcu(cal)
    out = None
    for k, (inputs, t_s) in enumerate(input_sequence(3, n=500)):
        want = a.step(inputs, t_s)
        out = b.step_into(np.array(inputs, dtype=np.float64), t_s)
        assert _bits(out) == _bits(want), f"step {k}"
        assert out is b.out
    assert out is not None and out.dtype == np.float64 and out.flags.c_contiguous


def test_integer_time_is_a_float_time(cal: EcuCalibration) -> None:
    """``step(inputs, 0)`` (an int time, as some callers pass) equals the float time."""
    inputs = EcuInputs(speed_rpm=2500.0, map_kpa=25.0, maf_g_s=15.2, throttle_deg=5.0)
    assert_same(ReferenceEcu(cal).step(inputs, 0), PythonEcu(cal).step(inputs, 0), "t=0")


def test_layout_follows_the_namedtuples() -> None:
    for i, name in enumerate(EcuInputs._fields):
        assert getattr(lay, f"I_{name.upper()}") == i
    for i, name in enumerate(EcuOutputs._fields):
        assert getattr(lay, f"O_{name.upper()}") == i


def test_packed_scalars_are_the_calibration(cal: EcuCalibration) -> None:
    c, _, _ = pack_calibration(cal)
    assert c[lay.C_SD_C1] == cal.speed_density_c1
    assert c[lay.C_IDLE_HOLD_PCT] == cal.idle.hold_pct
    assert (c[lay.C_COOLANT_TEMP_DEGC_RANGE], c[lay.C_COOLANT_TEMP_DEGC_RANGE + 1]) == \
        cal.inputs.coolant_temp_degc
    assert c[lay.C_DEFAULT_MANIFOLD_TEMP_DEGC] == cal.inputs.default_manifold_temp_degc
    assert c[lay.C_EGR_OFF] == 1.0 and c[lay.C_SPEED_DENSITY] == 0.0


@pytest.mark.parametrize("table_id", [lay.T_VOLUMETRIC_EFFICIENCY, lay.T_MBT_SPARK,
                                      lay.T_EGR_SCHEDULE])
def test_lookup2d_matches_hil_lookup(default_tree: dict[str, Any], table_id: int) -> None:
    cal = _variant(default_tree, egr=True)
    table: Lookup2D = {lay.T_VOLUMETRIC_EFFICIENCY: cal.volumetric_efficiency,
                       lay.T_MBT_SPARK: cal.mbt_spark, lay.T_EGR_SCHEDULE: cal.egr_schedule}[table_id]
    _, tables, offsets = pack_calibration(cal)
    rng = np.random.default_rng(table_id)
    # every breakpoint pair, random points between them and beyond the edges, extreme values
    xs = [*table.x, *rng.uniform(-500.0, 7500.0, 40).tolist(), -0.0, 1e300, -math.inf]
    ys = [*table.y, *rng.uniform(0.0, 120.0, 40).tolist(), -0.0, -1e300, math.inf]
    for x, y in itertools.product(xs, ys):
        assert _bits([lookup2d(tables, offsets, table_id, x, y)]) == _bits([table(x, y)]), (x, y)


@pytest.mark.parametrize("table_id", [lay.T_INJECTOR_INVERSE, lay.T_EGR_SPARK_CORRECTION])
def test_lookup1d_matches_hil_lookup(cal: EcuCalibration, table_id: int) -> None:
    table: Lookup1D = {lay.T_INJECTOR_INVERSE: cal.injector_inverse,
                       lay.T_EGR_SPARK_CORRECTION: cal.egr_spark_correction}[table_id]
    _, tables, offsets = pack_calibration(cal)
    rng = np.random.default_rng(10 + table_id)
    xs = [*table.x, *rng.uniform(-10.0, 150.0, 500).tolist(), -0.0, math.inf, -math.inf]
    for x in xs:
        assert _bits([lookup1d(tables, offsets, table_id, x)]) == _bits([table(x)]), x


# ---- EcuNode: the same ECU_Command bytes as the Python controller with the former encoding ------
def _frame_data(message: Any, values: dict[str, float], rng: np.random.Generator) -> bytes:
    """The frame's bytes for physical ``values`` (raw counts clipped to the signal's bits; a NaN, or
    now and then any signal, becomes a random count), packed by hand from the DBC layout."""
    raw = 0
    for sig in message.signals:
        top = (1 << sig.length) - 1
        value = values.get(sig.name, 0.0)
        if math.isnan(value) or rng.random() < 0.01:
            count = int(rng.integers(top + 1))
        else:
            count = min(max(round((value - sig.offset) / sig.scale), 0), top) \
                if math.isfinite(value) else (top if value > 0 else 0)
        raw |= count << sig.start
    return raw.to_bytes(message.length, "little")


class _FormerNode:
    """What EcuNode.step did before the kernel: cantools-decoded inputs, the Python controller,
    each command clamped to its DBC range, cantools encoding, the alive counter."""

    def __init__(self, db: Any, cal: EcuCalibration) -> None:
        # the former node's own tables (the node now takes them from the signal map)
        self.signals = {
            "EngineSpeed": "speed_rpm", "ManifoldPressure": "map_kpa", "MassAirFlow": "maf_g_s",
            "ThrottlePosition": "throttle_deg", "MafSensorVoltage": "maf_v", "EgoVoltage": "ego_v",
            "ManifoldTemp": "manifold_temp_degc", "CoolantTemp": "coolant_temp_degc",
            "AmbientTemp": "ambient_temp_degc", "BaroPressure": "baro_kpa",
        }
        commands = {"InjectorPulseWidth": "pulse_width_ms", "SparkAdvance": "spark_adv_deg",
                    "SoiToIvc": "soi_to_ivc_deg", "EgrValveCmd": "egr_pct",
                    "IacValveCmd": "iac_pct"}
        self.ecu = PythonEcu(cal)
        self.command = db.get_message_by_name("ECU_Command")
        sigs = {s.name: s for s in self.command.signals}
        self.fields = [(f, float(sigs[n].minimum), float(sigs[n].maximum))
                       for n, f in commands.items()]
        self.names = [*commands, "AliveCounter"]
        self.latest = EcuInputs()._asdict()
        self.arrival = {1: -math.inf, 2: -math.inf}
        self.alive = 0
        self.last: EcuOutputs | None = None

    def on_frame(self, message: Any, data: bytes, which: int, t_s: float) -> None:
        decoded = message.decode(data, decode_choices=False)
        for name, value in decoded.items():
            if name in self.signals:
                self.latest[self.signals[name]] = float(value)
        self.arrival[which] = t_s

    def step(self, t_s: float) -> bytes:
        inputs = EcuInputs(**{**self.latest, "engine1_age_s": t_s - self.arrival[1],
                              "engine2_age_s": t_s - self.arrival[2]})
        out = self.last = self.ecu.step(inputs, t_s)
        values: list[float] = []
        for field, lo, hi in self.fields:
            value = getattr(out, field)
            values.append(lo if not value >= lo else (hi if value > hi else value))
        values.append(self.alive)
        self.alive = (self.alive + 1) & 0xF
        # cantools (not strict: the values are clamped to the DBC range already)
        return bytes(self.command.encode(dict(zip(self.names, values, strict=True)),
                                         strict=False))


@pytest.mark.parametrize("variant", ["ams-transient-ego", "sd-transient-ego-egr",
                                     "ams-table-egr-ego"])
def test_node_frames_match_former_encoding(default_tree: dict[str, Any], db: Any,
                                           variant: str) -> None:
    import can

    from hil.ecu import EcuNode

    cal = _variant(default_tree, **VARIANTS[variant])
    # the controller's encoding path: the diagnosis would substitute the random out-of-range
    # inputs this test feeds (tests/ecu/test_diagnosis_node.py covers the node with it)
    plain = replace(cal, diagnosis=replace(cal.diagnosis, enabled=False))
    node, former = EcuNode(db, plain), _FormerNode(db, cal)
    engine1, engine2 = db.get_message_by_name("HIL_Engine1"), db.get_message_by_name("HIL_Engine2")
    rng = np.random.default_rng(7)
    faults: set[int] = set()
    pulses = 0
    names1 = {"EngineSpeed": "speed_rpm", "ManifoldPressure": "map_kpa", "MassAirFlow": "maf_g_s",
              "ThrottlePosition": "throttle_deg", "MafSensorVoltage": "maf_v"}
    names2 = {"EgoVoltage": "ego_v", "ManifoldTemp": "manifold_temp_degc",
              "CoolantTemp": "coolant_temp_degc", "AmbientTemp": "ambient_temp_degc",
              "BaroPressure": "baro_kpa"}
    for k, (inputs, t_s) in enumerate(input_sequence(11, n=2000)):
        phys = inputs._asdict()
        # HIL_Engine1 every step and HIL_Engine2 every other, with gaps (stale) and short frames
        for which, message, names, every in ((1, engine1, names1, 1), (2, engine2, names2, 2)):
            if k % every or rng.random() < 0.03 or (400 <= k < 430 and which == 1):
                continue
            data = _frame_data(message, {s: phys[f] for s, f in names.items()}, rng)
            if rng.random() < 0.01:
                data = data[:3]  # too short: rejected by both
            else:
                former.on_frame(message, data, which, t_s)
            node.on_frame(can.Message(arbitration_id=message.frame_id, is_extended_id=False,
                                      data=data), t_s)
        want = former.step(t_s)
        got = bytes(node.step(t_s).data)
        assert got == want, f"{variant}, step {k}, t={t_s!r}: {got.hex()} != {want.hex()}"
        assert node.last_outputs is not None and former.last is not None
        assert_same(node.last_outputs, former.last, f"{variant}, step {k}")
        faults.add(node.last_outputs.faults)
        pulses += node.last_outputs.pulse_width_ms > 0.0
    # stale frames, implausible counts and injection all occurred
    assert {0b01, 0b10} <= {f & 0b11 for f in faults} and max(faults) > 0b11 and pulses > 500
