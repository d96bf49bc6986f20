"""The configuration loader: layering, --set overrides and exact error messages (issue 2, item 4)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.config import load_config
from hil.errors import ConfigError
from hil.resources import default_config_path

DEFAULT = str(default_config_path())


def _write(tmp_path: Path, text: str, name: str = "over.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_default_config_loads_with_paper_values() -> None:
    cfg = load_config()
    assert cfg.get("engine.displacement_m3") == pytest.approx(3.8e-3)
    assert cfg.get("engine.manifold.volume_m3") == pytest.approx(3.4e-3)
    assert cfg.get("engine.fuel.fast_fraction") == pytest.approx(0.53)
    assert cfg.get("engine.fuel.slow_tau_s") == pytest.approx(0.22)
    assert cfg.get("actuators.open_loop.soi_to_ivc_deg") == pytest.approx(312.0)
    assert len(cfg.digest) == 16


def test_overlay_changes_only_its_keys(tmp_path: Path) -> None:
    over = _write(tmp_path, "engine:\n  inertia_kg_m2: 0.15\n")
    cfg = load_config([over])
    assert cfg.get("engine.inertia_kg_m2") == pytest.approx(0.15)
    assert cfg.get("engine.manifold.volume_m3") == pytest.approx(3.4e-3)
    assert cfg.digest != load_config().digest


def test_set_override_wins_over_files(tmp_path: Path) -> None:
    over = _write(tmp_path, "engine:\n  inertia_kg_m2: 0.15\n")
    cfg = load_config([over], ["engine.inertia_kg_m2=0.2", "ambient.pressure_kpa=80"])
    assert cfg.get("engine.inertia_kg_m2") == pytest.approx(0.2)
    assert cfg.get("ambient.pressure_kpa") == pytest.approx(80.0)


def test_unknown_key_in_overlay_names_file_and_path(tmp_path: Path) -> None:
    over = _write(tmp_path, "engine:\n  manifold:\n    volume_l: 3.4\n")
    with pytest.raises(ConfigError) as err:
        load_config([over])
    assert str(err.value) == (
        f"{over}: engine.manifold.volume_l: unknown key (known keys here: temperature_k, volume_m3)"
    )


def test_bad_value_names_origin_path_value_and_expectation(tmp_path: Path) -> None:
    over = _write(tmp_path, "engine:\n  manifold:\n    volume_m3: -0.001\n")
    with pytest.raises(ConfigError) as err:
        load_config([over])
    assert str(err.value) == (
        f"{over}: engine.manifold.volume_m3: expected a number > 1e-05 and <= 0.1 m^3, got -0.001"
    )


def test_set_errors_name_the_override() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=["engine.inertia_kg_m2=heavy"])
    assert str(err.value) == (
        "--set: engine.inertia_kg_m2: expected a number > 0 and <= 10 kg m^2, got 'heavy'"
    )
    with pytest.raises(ConfigError, match=r"^--set: engine\.inertia: unknown key \(known keys "
                       r"here: af_stoich, .*inertia_kg_m2, .*\)$"):
        load_config(overrides=["engine.inertia=0.1"])
    with pytest.raises(ConfigError, match=r"^--set: engine\.nosuch: unknown key$"):
        load_config(overrides=["engine.nosuch.x=0.1"])  # a section on the way must exist


def test_set_may_give_a_key_the_shipped_file_leaves_at_its_default() -> None:
    """``ecu.diagnosis.mil_codes`` is not in the shipped file; ``--set`` sets it all the same,
    and the section's own validation still refuses a key it does not know."""
    cfg = load_config(overrides=["ecu.diagnosis.mil_codes=1"])
    assert cfg.tree["ecu"]["diagnosis"]["mil_codes"] == 1
    with pytest.raises(ConfigError, match=r"ecu\.diagnosis\.no_such: unknown key \(expected one "
                       r"of enabled, "):
        load_config(overrides=["ecu.diagnosis.no_such=1"])
    with pytest.raises(ConfigError, match=r"expected key\.path=value"):
        load_config(overrides=["engine.inertia_kg_m2"])


def test_non_monotonic_breakpoints_are_rejected(tmp_path: Path) -> None:
    over = _write(
        tmp_path,
        "engine:\n  throttle:\n    characteristic:\n      angle_deg: [0, 10, 10]\n      tc: [0, 0.5, 1]\n",
    )
    with pytest.raises(ConfigError) as err:
        load_config([over])
    assert str(err.value) == (
        f"{over}: engine.throttle.characteristic.angle_deg[2]: expected strictly increasing "
        "breakpoints (> 10 at index 1), got 10.0"
    )


def test_table_shape_mismatch_is_rejected(tmp_path: Path) -> None:
    over = _write(
        tmp_path,
        "engine:\n  torque:\n    spark_influence:\n      spark_offset_deg: [-10, 0, 10]\n"
        "      si: [0.9, 1.0]\n",
    )
    with pytest.raises(ConfigError) as err:
        load_config([over])
    assert str(err.value) == (
        f"{over}: engine.torque.spark_influence.si: expected 3 values (one per spark_offset_deg "
        "breakpoint), got '2 values'"
    )


def test_2d_table_rows_must_match_breakpoints() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=["engine.volumetric_efficiency.values=[[0.8, 0.9]]"])
    assert str(err.value) == (
        "--set: engine.volumetric_efficiency.values: expected 15 rows (one per speed_rpm "
        "breakpoint), got 1"
    )


def test_yaml_syntax_error_names_line(tmp_path: Path) -> None:
    over = _write(tmp_path, "engine:\n  inertia_kg_m2: [0.1\n")
    with pytest.raises(ConfigError, match=rf"^{over}: invalid YAML at line \d+, column \d+"):
        load_config([over])


def test_missing_key_in_base_is_an_error(tmp_path: Path) -> None:
    text = Path(DEFAULT).read_text(encoding="utf-8").replace("  af_stoich: 14.6", "")
    base = _write(tmp_path, text, "base.yaml")
    with pytest.raises(ConfigError) as err:
        load_config(base=base)
    assert str(err.value) == f"{base}: engine.af_stoich: missing key (a number >= 1 and <= 40)"


def test_config_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        load_config(overrides=["ambient.pressure_kpa=-3"])
