"""Scalar table lookups: linear/bilinear interpolation with the edges held."""

from __future__ import annotations

import pytest

from hil.lookup import Lookup1D, Lookup2D


def test_lookup1d_interpolates_and_holds_edges() -> None:
    table = Lookup1D((0.0, 25.0, 50.0, 100.0), (0.0, 5.0, 10.0, 16.0))
    assert table(25.0) == pytest.approx(5.0, abs=1e-12)
    assert table(75.0) == pytest.approx(13.0, abs=1e-12)
    assert table(-10.0) == pytest.approx(0.0, abs=1e-12)
    assert table(150.0) == pytest.approx(16.0, abs=1e-12)


def test_lookup2d_bilinear_matches_hand_value() -> None:
    # VE at (2000, 25) 0.6534, (2000, 30) 0.696, (2500, 25) 0.6646, (2500, 30) 0.708
    table = Lookup2D((2000.0, 2500.0), (25.0, 30.0), ((0.6534, 0.696), (0.6646, 0.708)))
    assert table(2250.0, 27.5) == pytest.approx((0.6534 + 0.696 + 0.6646 + 0.708) / 4, abs=1e-12)
    assert table(2000.0, 28.0) == pytest.approx(0.6534 + 0.6 * (0.696 - 0.6534), abs=1e-12)
    assert table(9000.0, 5.0) == pytest.approx(0.6646, abs=1e-12)  # clamped to (2500, 25)
    assert not table.is_zero()
    assert Lookup2D((0.0, 1.0), (0.0, 1.0), ((0.0, 0.0), (0.0, 0.0))).is_zero()
