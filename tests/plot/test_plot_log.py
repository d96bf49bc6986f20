"""Plots from a small synthetic signal log: files appear, bad input gives clear errors."""

from __future__ import annotations

import builtins
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil import plot
from hil.plot import PAPER_PANELS, compare_logs, plot_log, read_log_csv

COLUMNS = ("time_s", "throttle_deg", "speed_rad_s", "map_kpa", "pexh_kpa", "mdot_throt_kg_s",
           "mdot_ai_kg_s", "mdot_ao_kg_s", "mdot_egri_kg_s", "mdot_fi_kg_s", "mdot_fo_kg_s",
           "af_port", "torque_ind_nm", "torque_fp_nm", "spark_adv_deg", "ego_v")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic_log(n: int = 300, lean: float = 0.0) -> dict[str, np.ndarray]:
    """A tip-in shaped log: first-order rises of the paper's magnitudes (not a model run)."""
    t = np.linspace(0.0, 3.0, n)
    up = np.clip((t - 1.0) / 0.016667, 0.0, 1.0) - np.clip((t - 2.0) / 0.016667, 0.0, 1.0)
    rise = 1.0 - np.exp(-np.clip(t - 1.0, 0.0, None) / 0.4)
    air = 0.0152 + 0.051 * up
    af = 14.6 + (8.0 + lean) * np.exp(-((t - 1.03) / 0.02) ** 2) - 7.0 * np.exp(
        -((t - 2.1) / 0.02) ** 2)
    return {
        "time_s": t, "throttle_deg": 5.0 + 15.0 * up, "speed_rad_s": 263.5 + 410.0 * rise * up,
        "map_kpa": 25.0 + 20.0 * up, "pexh_kpa": 101.5 + 3.8 * up, "mdot_throt_kg_s": air - 0.005,
        "mdot_ai_kg_s": air, "mdot_ao_kg_s": air, "mdot_egri_kg_s": np.zeros(n),
        "mdot_fi_kg_s": air / 14.6, "mdot_fo_kg_s": air / af, "af_port": af,
        "torque_ind_nm": 50.0 + 80.0 * up, "torque_fp_nm": 50.0 + 30.0 * rise,
        "spark_adv_deg": 30.0 - 10.0 * up, "ego_v": np.where(af > 14.6, 0.1, 0.9),
    }


def write_csv(path: Path, cols: dict[str, np.ndarray], comment: str = "") -> Path:
    names = list(cols)
    rows = np.column_stack([cols[c] for c in names])
    text = comment + ",".join(names) + "\n" + "\n".join(
        ",".join(repr(float(v)) for v in row) for row in rows) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 20_000, len(data)


def test_read_log_csv_round_trip_with_comments_and_empty_cells(tmp_path: Path) -> None:
    cols = synthetic_log(50)
    path = write_csv(tmp_path / "log.csv", cols, comment="# hil 0.1.0, config abc\n")
    back = read_log_csv(path)
    assert list(back) == list(COLUMNS)
    for name in COLUMNS:
        np.testing.assert_array_equal(back[name], cols[name], err_msg=name)
    # empty and nan cells become NaN (the log writer's "no EGO" case)
    (tmp_path / "gap.csv").write_text("time_s,ego_v\n0.0,\n0.5,nan\n1.0,0.9\n")
    gap = read_log_csv(tmp_path / "gap.csv")
    assert np.isnan(gap["ego_v"][:2]).all() and gap["ego_v"][2] == 0.9
    assert gap["time_s"].tolist() == [0.0, 0.5, 1.0]


def test_read_log_csv_errors(tmp_path: Path) -> None:
    (tmp_path / "empty.csv").write_text("# only a comment\n")
    with pytest.raises(ValueError) as info:
        read_log_csv(tmp_path / "empty.csv")
    assert str(info.value) == (f"{tmp_path / 'empty.csv'}: expected a header row of column "
                               "names, got an empty file")
    (tmp_path / "wide.csv").write_text("time_s,x\n0,1,2\n1,2,3\n")
    with pytest.raises(ValueError) as info:
        read_log_csv(tmp_path / "wide.csv")
    assert str(info.value) == (f"{tmp_path / 'wide.csv'}: expected 2 fields per row (one per "
                               "column of the header), got 3")


def test_plot_log_paper_panels_from_csv(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "log.csv", synthetic_log())
    out = plot_log(path, tmp_path / "figs" / "paper.png", title="synthetic tip-in")
    assert out == tmp_path / "figs" / "paper.png"
    assert_png(out)


def test_plot_log_from_arrays_without_ego_and_a_zoom(tmp_path: Path) -> None:
    cols = synthetic_log()
    del cols["ego_v"]  # optional: the panel is dropped, not an error
    assert_png(plot_log(cols, tmp_path / "noego.png", t_range_s=(0.9, 1.5)))
    cols["ego_v"] = np.full(cols["time_s"].size, np.nan)  # all NaN: dropped too
    assert_png(plot_log(cols, tmp_path / "nanego.png", panels=["af", "ego"]))


def test_compare_logs_overlays(tmp_path: Path) -> None:
    a = write_csv(tmp_path / "ams.csv", synthetic_log())
    out = compare_logs([a, synthetic_log(200, lean=4.0)], ["air-mass", "speed-density"],
                       tmp_path / "cmp.png", panels="all")
    assert_png(out)
    with pytest.raises(ValueError) as info:
        compare_logs([a, a], ["one"], tmp_path / "x.png")
    assert str(info.value) == "expected one label per log (2), got 1 labels"


def test_missing_column_names_column_panel_and_present_columns(tmp_path: Path) -> None:
    cols = synthetic_log(20)
    del cols["torque_fp_nm"]
    with pytest.raises(ValueError) as info:
        plot_log(cols, tmp_path / "x.png")
    assert str(info.value) == (
        "<log>: column 'torque_fp_nm' missing (needed by panel 'torque', Indicated and friction "
        "+ pumping torque (Fig. 18)); columns present: " + ", ".join(c for c in COLUMNS
                                                                      if c != "torque_fp_nm"))
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(ValueError) as info:
        plot_log({"speed_rad_s": [1.0, 2.0]}, tmp_path / "x.png")
    assert str(info.value) == ("<log>: column 'time_s' missing (the shared time axis); "
                               "columns present: speed_rad_s")
    with pytest.raises(ValueError) as info:
        plot_log({"time_s": [0.0, 1.0], "speed_rad_s": [1.0]}, tmp_path / "x.png", "speed")
    assert str(info.value) == "<log>: column 'speed_rad_s' has 1 values, expected 2 (as many as time_s)"
    with pytest.raises(ValueError, match="panel 'rpm' unknown"):
        plot_log(synthetic_log(20), tmp_path / "x.png", ["rpm"])


def test_missing_matplotlib_names_the_extra(tmp_path: Path, monkeypatch: Any) -> None:
    real_import = builtins.__import__

    def no_matplotlib(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("matplotlib"):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(ImportError, match=r"pip install hil\[plot\]"):
        plot_log(synthetic_log(20), tmp_path / "x.png")


def test_importing_hil_plot_does_not_import_matplotlib() -> None:
    import subprocess

    code = "import sys, hil.plot; print('matplotlib' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"


def test_paper_panels_cover_the_figures() -> None:
    cols = {c for name in PAPER_PANELS for c, _ in plot.PANELS[name].traces}
    assert cols == set(COLUMNS) - {"time_s", "mdot_throt_kg_s", "mdot_egri_kg_s",
                                   "spark_adv_deg"}


def test_figure_holds_the_log_data() -> None:
    cols = synthetic_log(120)
    fig = plot.make_figure([cols, synthetic_log(80, lean=4.0)], ["a", "b"],
                           ["speed", "torque", "ego"])
    axes = fig.get_axes()
    assert [ax.get_title() for ax in axes] == [
        "Engine speed (Fig. 19)", "Indicated and friction + pumping torque (Fig. 18)",
        "EGO sensor voltage"]
    speed_a, speed_b = axes[0].get_lines()
    np.testing.assert_array_equal(speed_a.get_xdata(), cols["time_s"])
    np.testing.assert_array_equal(speed_a.get_ydata(), cols["speed_rad_s"])
    assert len(speed_b.get_xdata()) == 80 and speed_b.get_color() != speed_a.get_color()
    assert [ln.get_label() for ln in axes[1].get_lines()] == [
        "a: indicated", "a: friction + pumping", "b: indicated", "b: friction + pumping"]
    assert [ln.get_linestyle() for ln in axes[1].get_lines()] == ["-", "--", "-", "--"]


def test_af_view_is_capped_during_fuel_cut() -> None:
    cols = synthetic_log(100)
    cols["af_port"][50] = 1.0e6  # fuel cut-off: A/F explodes
    ax = plot.make_figure([cols], panels=["af"]).get_axes()[0]
    assert ax.get_ylim()[1] == pytest.approx(40.0)
    assert np.nanmax(ax.get_lines()[0].get_ydata()) == 1.0e6  # the data itself is untouched
