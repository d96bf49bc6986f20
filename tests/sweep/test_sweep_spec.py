"""Sweep specs: expansion into cases, validation errors (exact strings), sampling, user metrics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil.errors import ConfigError
from hil.sweep.metrics import STUDY_COLUMNS
from hil.sweep.results import is_results_file, read_results, write_results
from hil.sweep.sampling import unit_lhs
from hil.sweep.spec import format_value, load_spec, parse_spec, split_params
from hil.sweep.user_metrics import parse_user_metrics


def _spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_grid_times_seeds_every_combination(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, """
scenario: paper_tipin
ecu: ams
seeds: [0, 7]
grid:
  ecu.injector.soi_to_ivc_deg: [0, 240, 720]
  engine.fuel.fast_fraction: [0.3, 0.8]
"""))
    assert len(spec.cases) == 12
    assert [c.index for c in spec.cases] == list(range(12))
    assert spec.cases[0].params == {"ecu.injector.soi_to_ivc_deg": 0, "engine.fuel.fast_fraction": 0.3}
    assert [c.seed for c in spec.cases[:4]] == [0, 7, 0, 7]
    assert spec.cases[-1].params == {"ecu.injector.soi_to_ivc_deg": 720,
                                     "engine.fuel.fast_fraction": 0.8}
    assert spec.ecu == "ams"
    assert spec.param_keys == ("ecu.injector.soi_to_ivc_deg", "engine.fuel.fast_fraction")


def test_cases_scenario_inputs_and_seed_count(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, """
scenario: paper_tipin
seeds: 3
cases:
  - {scenario.inputs.throttle_deg: 8.0}
  - {scenario.inputs.throttle_deg: [[0.0, 5.0], [0.5, 12.0]], engine.fuel.slow_tau_s: 0.5}
"""))
    assert spec.ecu is None
    assert [c.seed for c in spec.cases] == [0, 1, 2, 0, 1, 2]
    overrides, scen, faults = split_params(spec.cases[3].params)
    assert overrides == ["engine.fuel.slow_tau_s=0.5"]
    assert scen == {"inputs.throttle_deg": [[0.0, 5.0], [0.5, 12.0]]}
    assert faults == {}


@pytest.mark.parametrize("design", ["random", "lhs"])
def test_sampling_in_range_and_reproducible(tmp_path: Path, design: str) -> None:
    text = f"""
scenario: paper_tipin
{design}:
  n: 8
  seed: 3
  ranges: {{engine.fuel.fast_fraction: [0.3, 1.0], engine.fuel.slow_tau_s: [0.05, 0.5]}}
"""
    a, b = load_spec(_spec(tmp_path, text)), load_spec(_spec(tmp_path, text))
    assert [c.params for c in a.cases] == [c.params for c in b.cases]
    eps = np.array([c.params["engine.fuel.fast_fraction"] for c in a.cases])
    assert len(a.cases) == 8 and np.all((eps >= 0.3) & (eps <= 1.0))


def test_lhs_one_point_per_stratum() -> None:
    u = unit_lhs(10, 3, seed=1)
    for j in range(3):
        assert sorted(np.floor(u[:, j] * 10).astype(int)) == list(range(10))


@pytest.mark.parametrize(("text", "message"), [
    ("scenario: paper_tipin\necu: diesel\n",
     "S: ecu: expected one of none, ams, speed-density, got 'diesel'"),
    ("scenario: paper_tipin\nseeds: [0, -1]\n",
     "S: seeds: expected a list of whole numbers >= 0, or a count >= 1, got [0, -1]"),
    ("scenario: paper_tipin\ngrid: {engine.fuel.fast_fraction: 0.5}\n",
     "S: grid.engine.fuel.fast_fraction: expected a non-empty list of values, got 0.5"),
    ("scenario: paper_tipin\nlhs: {n: 4, ranges: {engine.fuel.fast_fraction: [1.0, 0.3]}}\n",
     "S: lhs.ranges.engine.fuel.fast_fraction: expected [lo, hi] with lo < hi, got [1.0, 0.3]"),
    ("scenario: paper_tipin\ngrid: {a: [1]}\ncases: [{a: 1}]\n",
     "S: grid, cases: expected one of grid, cases, random, lhs, not several"),
    ("scenario: paper_tipin\ngrid: {engine.fuel.no_such_key: [1.0]}\n",
     "S: grid[0]: engine.fuel.no_such_key=1.0: --set: engine.fuel.no_such_key: unknown key "
     "(known keys here: cmd_to_soi_deg, fast_fraction, slow_tau_s)"),
    ("scenario: paper_tipin\ncases: [{faults.map_sensor.stuck_kpa: 40.0}]\n",
     "S: cases[0]: faults.map_sensor.stuck_kpa=40.0: faults.map_sensor.stuck_kpa: the offline runner "
     "(hil.runner.offline.simulate) does not accept faults yet; remove the faults.* parameters"),
    ("scenario: paper_tipin\nmetrics: [{name: m, signal: af_port, reduce: median}]\n",
     "S: metrics[0].reduce: expected one of mean, min, max, rms, iae, got 'median'"),
    ("scenario: paper_tipin\nmetrics: [{name: m, signal: speed_rad_s, reduce: iae}]\n",
     "S: metrics[0].target: expected a number (iae needs a target), got None"),
    ("scenario: paper_tipin\nmetrics: [{name: iae_run, signal: af_port, reduce: mean}]\n",
     "S: metrics[0].name: expected a new column name, got 'iae_run' (already a metric)"),
    ("scenario: paper_tipin\nsweeps: 3\n",
     "S: sweeps: unknown key (known keys here: scenario, ecu, seeds, duration_s, set, grid, cases, "
     "random, lhs, metrics, description)"),
])
def test_validation_errors_name_file_key_value_expectation(tmp_path: Path, text: str, message: str) -> None:
    p = _spec(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_spec(p)
    assert str(err.value) == message.replace("S:", f"{p}:", 1)


def test_bad_config_value_names_case_key_value(tmp_path: Path) -> None:
    p = _spec(tmp_path, "scenario: paper_tipin\ngrid: {engine.fuel.fast_fraction: [0.5, -2.0]}\n")
    with pytest.raises(ConfigError) as err:
        load_spec(p)
    text = str(err.value)
    assert text.startswith(f"{p}: grid[1]: engine.fuel.fast_fraction=-2.0: ")
    assert "engine.fuel.fast_fraction" in text.split(": ", 3)[3]


def test_format_value_reads_back_in_yaml() -> None:
    import yaml

    for v in (1e-07, 0.53, 240, True, [[0.0, 5.0]], 3.0e20):
        assert yaml.safe_load(format_value(v)) == v


def test_user_metric_reductions_on_a_known_log() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    log = {"time_s": t, "x": 2.0 * t, "af_port": np.full_like(t, 15.6)}
    ms = {m.name: m for m in parse_user_metrics([
        {"name": "mean", "signal": "x", "reduce": "mean", "window": [0.0, 0.5]},
        {"name": "lo", "signal": "x", "reduce": "min"},
        {"name": "hi", "signal": "x", "reduce": "max", "window": [0.25, 0.5]},
        {"name": "rms", "signal": "x", "reduce": "rms"},
        {"name": "iae", "signal": "af_port", "reduce": "iae", "target": 14.6},
        {"name": "empty", "signal": "x", "reduce": "mean", "window": [2.0, 3.0]},
    ], "S")}
    assert ms["mean"].evaluate(log) == pytest.approx(0.5)
    assert ms["lo"].evaluate(log) == 0.0
    assert ms["hi"].evaluate(log) == pytest.approx(1.0)
    assert ms["rms"].evaluate(log) == pytest.approx(2.0 / math.sqrt(3.0), rel=1e-3)
    assert ms["iae"].evaluate(log) == pytest.approx(1.0)
    assert math.isnan(ms["empty"].evaluate(log))


def test_results_round_trip(tmp_path: Path) -> None:
    key = "engine.fuel.fast_fraction"
    rows = [{"case": 0, key: 0.1 + 0.2, "seed": 0, **dict.fromkeys(STUDY_COLUMNS, 1.5),
             "status": "ok", "error": "", "wall_s": 0.25, "cpu_s": 0.2, "worker": "h:1"},
            {"case": 1, key: 0.5, "seed": 0, **dict.fromkeys(STUDY_COLUMNS, math.nan),
             "status": "error", "error": "ModelError: boom", "wall_s": math.nan, "cpu_s": math.nan,
             "worker": ""}]
    p = write_results(rows, tmp_path / "r.csv")
    assert is_results_file(p)
    back = read_results(p)
    assert back[0]["engine.fuel.fast_fraction"] == 0.1 + 0.2  # repr precision
    assert back[1]["status"] == "error" and math.isnan(back[1]["iae_run"])
    assert list(back[0])[-5:] == ["status", "error", "wall_s", "cpu_s", "worker"]


def test_inline_scenario_spec() -> None:
    tree = {"scenario": {"duration_s": 0.5, "inputs": {"throttle_deg": 5.0}}, "seeds": [1]}
    spec = parse_spec(tree, "inline")
    assert len(spec.cases) == 1 and spec.cases[0].seed == 1 and spec.cases[0].params == {}
