"""Checks of the shop's files (fixture.csv, bom.csv) against a catalogue, shared by the hardware tests."""

from __future__ import annotations

import numpy as np
import pandas as pd


def assert_obeys_catalog(fx: pd.DataFrame, catalog, tol: float, bom: pd.DataFrame | None = None) -> None:
    """fixture.csv's rows obey ``catalog``: every hole on its grid and on the plate, one element per
    hole, every id the catalogue's, with its role, height (a tilting element's pivot), reach and tilt
    within the element's ranges (``tol`` mm) and a clamp's force within its rating; with ``bom``,
    bom.csv lists the plate once and each element as often as fixture.csv uses it."""
    plate = catalog.plate
    nx, ny = plate.grid_shape
    ix, iy = fx["hole_x"].to_numpy() / plate.pitch, fx["hole_y"].to_numpy() / plate.pitch
    np.testing.assert_allclose(ix, np.round(ix), atol=1e-9)
    np.testing.assert_allclose(iy, np.round(iy), atol=1e-9)
    assert ((0 <= np.round(ix)) & (np.round(ix) <= nx - 1)).all() and ((0 <= np.round(iy)) & (np.round(iy) <= ny - 1)).all()
    lower, upper = plate.bounds
    assert (fx["hole_x"].between(lower[0], upper[0]) & fx["hole_y"].between(lower[1], upper[1])).all()
    assert len(set(zip(np.round(ix), np.round(iy), strict=True))) == len(fx), "two elements in one hole"
    spec = {e.id: e for e in catalog.elements}
    assert set(fx["element"]) <= set(spec)
    for row in fx.itertuples():
        e = spec[row.element]
        assert e.role == row.role
        # a tilting side element: its setting within its range, its pivot (reach tan(tilt) below the
        # contact) within its height range; every other element has tilt 0
        tilt = row.tilt
        assert e.tilt[0] - 1e-9 <= tilt <= e.tilt[1] + 1e-9
        pivot = row.height - row.reach * np.tan(np.radians(tilt))
        assert e.height[0] - tol <= pivot <= e.height[1] + tol
        assert e.reach[0] - tol <= row.reach <= e.reach[1] + tol
        if row.role == "clamp":
            assert row.force <= e.force_max
    if bom is not None:
        assert set(bom["element"]) == {plate.id} | set(fx["element"])
        counts = fx["element"].value_counts()
        for row in bom.itertuples():
            assert row.quantity == (1 if row.element == plate.id else counts[row.element])


def element_tips(fx: pd.DataFrame) -> np.ndarray:
    """(n, 3) where fixture.csv's elements put their contacts: hole + reach (cos, sin)(angle), height."""
    a = np.radians(fx["angle"].to_numpy())
    return np.column_stack([fx["hole_x"] + fx["reach"] * np.cos(a), fx["hole_y"] + fx["reach"] * np.sin(a),
                            fx["height"]])
