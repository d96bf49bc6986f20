"""Smoke test of the paper's studies (scripts/study_*.py) in --quick mode, and of their metrics.

The studies run the tip-in to 1.5 s only; the trends asserted are the paper's statements
(speed-density misfires longer and stumbles more than air-mass fuelling, Figs. 21-23; SOItoIVC
240 deg beats 0 and 720 deg, Fig. 24; epsilon -> 1 and tau_f -> 0 shrink the A/F error, Figs. 25-26).
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
#: the figures must stay small enough to commit (docs/figures)
MAX_PNG_BYTES = 300_000


def _script(name: str) -> ModuleType:
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    return importlib.import_module(name)


def _assert_pngs(out_dir: Path, names: list[str]) -> None:
    for name in names:
        png = out_dir / name
        assert png.is_file(), f"{png} missing"
        assert 5_000 < png.stat().st_size < MAX_PNG_BYTES, f"{png}: {png.stat().st_size} bytes"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _synthetic_log() -> dict[str, np.ndarray]:
    """3 s at 1 ms: tip-in at 1.0 s, tip-out at 2.0 s, known A/F error, speed dip and MAP."""
    t = np.round(np.arange(3001) * 1e-3, 6)
    throttle = np.where((t > 1.0) & (t <= 2.0), 20.0, 5.0)
    af = np.full(t.size, 14.6)
    af[(t >= 1.1) & (t <= 1.2)] = 16.6        # +2 for 0.1 s: 0.2 in the tip-in window
    af[(t >= 2.1) & (t <= 2.15)] = 10.6       # -4 for 0.05 s: 0.2 in the tip-out window
    speed = np.full(t.size, 260.0)
    speed[(t > 1.05) & (t < 1.1)] = 250.0     # a 10 rad/s dip
    map_kpa = np.where((t > 1.0) & (t < 1.3), 70.0, 25.0)
    misfire = ((t >= 1.05) & (t < 1.075)).astype(float)  # 25 samples
    return {"time_s": t, "throttle_deg": throttle, "af_port": af, "speed_rad_s": speed,
            "map_kpa": map_kpa, "misfire": misfire}


def test_run_metrics_on_a_synthetic_log() -> None:
    sc = _script("_study_common")
    m = sc.run_metrics(_synthetic_log(), "synthetic")
    assert m.af_lean == pytest.approx(16.6)
    assert m.af_rich == pytest.approx(10.6)
    assert m.misfire_ms == pytest.approx(25.0, abs=1e-6)
    assert m.speed_dip_rad_s == pytest.approx(10.0)
    assert m.map_return_s == pytest.approx(1.3, abs=1.5e-3)
    # trapezoids add half a sample of error at each edge of a block: 2 * 1 ms * err / 2
    assert m.iae_tipin == pytest.approx(0.2, abs=2.5e-3)
    assert m.iae_tipout == pytest.approx(0.2, abs=4.5e-3)
    assert m.iae_run == pytest.approx(0.4, abs=7e-3)


def test_metrics_of_a_run_without_tip_out_are_nan() -> None:
    sc = _script("_study_common")
    log = {k: v[:1500] for k, v in _synthetic_log().items()}
    m = sc.run_metrics(log, "short")
    assert math.isnan(m.iae_tipout)
    assert m.iae_tipin == pytest.approx(0.2, abs=2.5e-3)


def test_doc_section_is_replaced_in_place(tmp_path: Path) -> None:
    sc = _script("_study_common")
    doc = tmp_path / "studies.md"
    doc.write_text("# Studies\n\nprose before\n", encoding="utf-8")
    sc.write_doc_section(doc, "x", "table 1")
    with doc.open("a", encoding="utf-8") as f:
        f.write("\nprose after\n")
    sc.write_doc_section(doc, "x", "table 2")
    text = doc.read_text(encoding="utf-8")
    assert "table 1" not in text
    assert text.count("table 2") == 1
    assert text.index("prose before") < text.index("table 2") < text.index("prose after")


def test_baselines_quick(tmp_path: Path) -> None:
    study = _script("study_baselines")
    doc = tmp_path / "studies.md"
    metrics = study.main(["--quick", "--out-dir", str(tmp_path / "fig"), "--doc", str(doc)])
    _assert_pngs(tmp_path / "fig", ["baseline_ams.png", "baseline_sd.png", "baseline_plant.png",
                                    "baseline_overlay.png", "baseline_overlay_tipin.png"])
    ams, sd = metrics["ams"], metrics["speed-density"]
    # Figs. 16/21: a lean spike on tip-in, leaner with speed-density
    assert 25.0 < ams.af_lean < 40.0
    assert sd.af_lean > ams.af_lean + 2.0
    # Figs. 22-23: speed-density misfires longer, and the speed dip is the "stumble"
    assert 5.0 < ams.misfire_ms < 40.0
    assert sd.misfire_ms > ams.misfire_ms + 15.0
    assert 2.0 < ams.speed_dip_rad_s < 15.0
    assert sd.speed_dip_rad_s > 2.0 * ams.speed_dip_rad_s
    # the paper: MAP < 53 kPa after ~1.25 s
    assert 1.2 < ams.map_return_s < 1.4
    assert sd.map_return_s > ams.map_return_s
    assert sd.iae_tipin > ams.iae_tipin
    assert math.isnan(ams.iae_tipout)  # --quick ends before the tip-out
    text = doc.read_text(encoding="utf-8")
    assert "<!-- study:baselines begin -->" in text
    assert "| ECU speed-density |" in text
    assert "](fig/baseline_overlay.png)" in text


def test_fuel_dynamics_quick(tmp_path: Path) -> None:
    study = _script("study_fuel_dynamics")
    doc = tmp_path / "studies.md"
    results = study.main(["--quick", "--out-dir", str(tmp_path), "--doc", str(doc)])
    _assert_pngs(tmp_path, ["fuel_soi_ams.png", "fuel_soi_plant.png", "fuel_soi_speed_density.png",
                            "fuel_eps_ams.png", "fuel_tau_ams.png", "fuel_soi_iae.png"])
    for mode in ("ams", "plant", "speed-density"):
        iae = {m.label: m.iae_run for m in results["soi"][mode]}
        # Fig. 24: the smallest transient A/F error near 240 deg
        assert iae["240"] < iae["0"] - 0.2, (mode, iae)
        assert iae["240"] < iae["720"] - 0.4, (mode, iae)
    for mode in ("ams", "plant"):
        eps = {m.label: m.iae_run for m in results["eps"][mode]}
        tau = {m.label: m.iae_run for m in results["tau"][mode]}
        # Figs. 25-26: epsilon -> 1 or tau_f -> 0 leaves only the pure delays
        assert eps["1"] < 0.5 * eps["0.3"], (mode, eps)
        assert tau["0.05"] < 0.7 * tau["0.5"], (mode, tau)
    assert "<!-- study:fuel-dynamics begin -->" in doc.read_text(encoding="utf-8")
