# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The TMRP kernel on small hand-drawn rasters."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from tmrp_ros.core import InputError, tmrp

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def _grid(xs: list[float], ys: list[float], values: ArrayLike) -> tuple[np.ndarray, ...]:
    """Points of a regular source raster at target positions xs (columns) x ys (rows)."""
    rx, ry = np.meshgrid(np.arange(len(xs)), np.arange(len(ys)))
    x, y = np.meshgrid(xs, ys)
    return x.ravel(), y.ravel(), np.asarray(values, float).ravel(), rx.ravel(), ry.ravel()


def test_one_triangle_covers_closed_area_with_planar_values() -> None:
    """Three valid cells: one triangle, edges and vertices included, V interpolated exactly."""
    x = np.array([0.0, 4.0, 0.0])
    y = np.array([0.0, 0.0, 4.0])
    v = 1.0 + 2.0 * x + 3.0 * y
    out = tmrp(x, y, v, [0, 1, 0], [0, 0, 1], 5, 6)
    yy, xx = np.mgrid[0:5, 0:6]
    inside = (xx + yy) <= 4
    assert np.array_equal(np.isfinite(out), inside)
    np.testing.assert_allclose(out[inside], (1.0 + 2.0 * xx + 3.0 * yy)[inside], rtol=0, atol=1e-12)


def test_both_windings_give_the_same_image() -> None:
    """Mirroring the raster flips every triangle's winding; coverage and values stay."""
    x, y, v, rx, ry = _grid([0.0, 3.0, 6.0], [0.0, 3.0], [[1, 2, 3], [4, 5, 7]])
    a = tmrp(x, y, v, rx, ry, 4, 7)
    b = tmrp(x, y, v, -rx, ry, 4, 7)
    np.testing.assert_allclose(a, b, rtol=1e-12, equal_nan=True)


def test_planar_field_reproduced_to_rounding_and_shared_edges_continuous() -> None:
    """Four triangles per full cell blend to the plane itself; no gaps along shared edges."""
    xs = [0.0, 4.0, 8.0, 12.0]
    ys = [0.0, 4.0, 8.0]
    xg, yg = np.meshgrid(xs, ys)
    x, y, v, rx, ry = _grid(xs, ys, 0.5 + 0.25 * xg - 0.125 * yg)
    out = tmrp(x, y, v, rx, ry, 9, 13)
    yy, xx = np.mgrid[0:9, 0:13]
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, 0.5 + 0.25 * xx - 0.125 * yy, rtol=0, atol=1e-14)


def test_saddle_blends_both_splits_not_bilinear() -> None:
    """V = 1 only at BR: 0.25 at the cell centre, 0.0625 at (0.25, 0.75) (bilinear would give 0.1875)."""
    x, y, v, rx, ry = _grid([0.0, 4.0], [0.0, 4.0], [[0, 0], [0, 1]])
    out = tmrp(x, y, v, rx, ry, 5, 5)
    assert out[2, 2] == pytest.approx(0.25, abs=1e-12)
    assert out[3, 1] == pytest.approx(0.0625, abs=1e-12)


def test_clipping_at_the_border_keeps_edge_only_coverage() -> None:
    """A triangle reaching column 0 only with its edge still fills column 0 (the reference's border loss, fixed)."""
    x = np.array([-3.0, 0.0, 0.0])
    y = np.array([0.0, 0.0, 3.0])
    out = tmrp(x, y, [5.0, 5.0, 5.0], [0, 1, 1], [0, 0, 1], 4, 4)
    assert np.array_equal(np.isfinite(out[:, 0]), [True, True, True, True])
    assert np.isnan(out[:, 1:]).all()
    np.testing.assert_allclose(out[:, 0], 5.0)


def test_sub_pixel_triangles() -> None:
    """A triangle holding no pixel centre draws nothing; one holding a single centre draws that pixel only."""
    empty = tmrp([1.1, 1.6, 1.1], [1.1, 1.1, 1.6], [1.0, 1.0, 1.0], [0, 1, 0], [0, 0, 1], 4, 4)
    assert np.isnan(empty).all()
    one = tmrp([1.8, 2.6, 1.8], [1.8, 1.8, 2.6], [2.0, 2.0, 2.0], [0, 1, 0], [0, 0, 1], 4, 4)
    assert np.array_equal(np.argwhere(np.isfinite(one)), [[2, 2]])
    assert one[2, 2] == pytest.approx(2.0)


def test_filter_separates_non_neighbouring_surfaces() -> None:
    """A near cell over a far cell (raster-distant): min keeps near, max keeps far, none mixes them."""
    near = _grid([0.0, 4.0], [0.0, 4.0], np.full((2, 2), 1.0))
    far = _grid([0.0, 4.0], [0.0, 4.0], np.full((2, 2), 3.0))
    x = np.concatenate([near[0], far[0]])
    y = np.concatenate([near[1], far[1]])
    v = np.concatenate([near[2], far[2]])
    rx = np.concatenate([near[3], far[3] + 10])
    ry = np.concatenate([near[4], far[4]])
    assert np.allclose(tmrp(x, y, v, rx, ry, 5, 5, 'min'), 1.0)
    assert np.allclose(tmrp(x, y, v, rx, ry, 5, 5, 'max'), 3.0)
    mixed = tmrp(x, y, v, rx, ry, 5, 5, 'none')
    assert np.all((mixed > 1.0) & (mixed < 3.0))


def test_filter_keeps_raster_neighbours_of_the_reference() -> None:
    """Contributions whose dominant vertex is within 3x3 of the reference's stay: a slope is not cut by min."""
    xs = [0.0, 4.0, 8.0]
    x, y, v, rx, ry = _grid(xs, [0.0, 4.0], [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    np.testing.assert_allclose(tmrp(x, y, v, rx, ry, 5, 9, 'min'), tmrp(x, y, v, rx, ry, 5, 9, 'none'))


def test_min_ties_go_to_the_first_contribution() -> None:
    """
    An exact tie of the min between two raster-distant surfaces goes to the first: its window decides.

    Both cells cover the same 4 x 4 px square (triangle areas 8, so every barycentric is an exact multiple of 1/8).
    The first cell is 1 everywhere; the second, later in raster order, is 1 except its bottom-right corner, so in
    its top-left triangle it ties at 1 and elsewhere it is larger. The first 1 is the reference: only the first
    cell's contributions are kept and the result is exactly 1; a reference moved to the tie would give more than 1.
    """
    first = _grid([0.0, 4.0], [0.0, 4.0], np.ones((2, 2)))
    second = _grid([0.0, 4.0], [0.0, 4.0], [[1.0, 1.0], [1.0, 3.0]])
    x = np.concatenate([first[0], second[0]])
    y = np.concatenate([first[1], second[1]])
    v = np.concatenate([first[2], second[2]])
    rx = np.concatenate([first[3], second[3] + 10])
    ry = np.concatenate([first[4], second[4]])
    out = tmrp(x, y, v, rx, ry, 5, 5, 'min')
    assert out[1, 1] == 1.0  # inside the second cell's tying triangle
    np.testing.assert_array_equal(out, 1.0)
    assert tmrp(x, y, v, rx, ry, 5, 5, 'none')[1, 1] > 1.0  # the second cell does contribute there


def test_invalid_points_leave_gaps_and_nan_is_absent() -> None:
    """An absent (or NaN) cell removes its triangles: only the other cells' triangles draw."""
    x, y, v, rx, ry = _grid([0.0, 2.0, 4.0], [0.0, 2.0, 4.0], np.ones((3, 3)))
    keep = ~((rx == 2) & (ry == 2))
    cut = tmrp(x[keep], y[keep], v[keep], rx[keep], ry[keep], 5, 5)
    v_nan = v.copy()
    v_nan[~keep] = np.nan
    np.testing.assert_array_equal(np.isnan(cut), np.isnan(tmrp(x, y, v_nan, rx, ry, 5, 5)))
    assert np.isnan(cut[4, 4])
    assert np.isnan(cut[3, 4])
    assert np.isfinite(cut[2, 2])
    assert np.isfinite(cut[2, 4])


def test_degenerate_triangle_does_not_poison() -> None:
    """Collinear points give no contribution instead of 0/0 = NaN over valid ones."""
    x = np.array([0.0, 2.0, 4.0, 0.0, 2.0, 4.0])
    y = np.array([0.0, 0.0, 0.0, 4.0, 4.0, 4.0])
    v = np.ones(6)
    base = tmrp(x, y, v, [0, 1, 2, 0, 1, 2], [0, 0, 0, 1, 1, 1], 5, 5)
    # collapse the right cell's bottom-right onto the line of its top edge: degenerate triangles there
    x2, y2 = x.copy(), y.copy()
    y2[5] = 0.0
    y2[4] = 0.0
    deg = tmrp(x2, y2, v, [0, 1, 2, 0, 1, 2], [0, 0, 0, 1, 1, 1], 5, 5)
    assert np.isfinite(base).all()
    # (2, 0) lies on both the degenerate triangles and valid ones of the left cell: the valid ones decide
    np.testing.assert_allclose(deg[0, :3], 1.0)
    # covered by degenerate triangles only: empty, not NaN-poisoned "values"
    assert np.isnan(deg[0, 3:]).all()


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'rx': [0, 0, 1], 'ry': [0, 0, 1]}, 'more than once'),
        ({'rx': [0, 1, 2], 'ry': [0, 0, 0]}, 'at least 2x2'),
        ({'rx': [0.5, 1, 0], 'ry': [0, 0, 1]}, 'integers'),
        ({'filter': 'median'}, 'filter'),
        ({'height': 0}, 'positive'),
        ({'height': 10_000, 'width': 10_000}, 'exceeds'),
    ],
)
def test_bad_input_is_refused(kwargs: dict[str, object], match: str) -> None:
    """Each bad argument gets the package's error naming it."""
    args: dict[str, object] = {
        'x': [0.0, 1.0, 0.0],
        'y': [0.0, 0.0, 1.0],
        'v': [1.0, 1.0, 1.0],
        'rx': [0, 1, 0],
        'ry': [0, 0, 1],
        'height': 3,
        'width': 3,
    }
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        tmrp(**args)  # type: ignore[arg-type]
