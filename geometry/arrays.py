"""Checked arrays and the small array helpers both pipelines use: points as float64 (N, 3) arrays in metres, unit
vectors, boxes, k-d trees and grid cell numbers. Every function that takes points from a user checks them here."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from reasoner.errors import CloudError


def real_array(values, what: str) -> np.ndarray:
    """``values`` as a float64 array, or raise CloudError naming ``what`` unless they are integers or floats:
    converting booleans, complex numbers, strings or records would lose or invent data; nor are ragged lists."""
    try:
        array = np.asarray(values)
    except (ValueError, TypeError):  # ragged lists, or objects numpy cannot make an array of
        raise CloudError(f"{what}: expected an array of real numbers, got ragged or unconvertible values") from None
    if array.dtype.kind not in "iuf":
        raise CloudError(f"{what}: expected real numbers, got values of type {array.dtype}")
    return np.asarray(array, dtype=float)


def point_array(points, what: str) -> np.ndarray:
    """``points`` as a float64 (N, 3) array with at least one row, NaN allowed, or raise CloudError naming ``what``."""
    array = real_array(points, what)
    if array.ndim != 2 or array.shape[1] != 3:
        raise CloudError(f"{what}: expected an N x 3 array of points, got shape {array.shape}")
    if len(array) == 0:
        raise CloudError(f"{what}: the cloud is empty")
    return array


def check_points(points: np.ndarray, what: str = "cloud") -> np.ndarray:
    """Return ``points`` as a float64 (N, 3) array, or raise CloudError naming what is wrong."""
    array = point_array(points, what)
    if not np.isfinite(array).all():
        raise CloudError(f"{what}: the cloud has NaN or infinite coordinates")
    return array


def unit_vector(vector: Sequence[float], what: str = "vector") -> np.ndarray:
    """``vector`` (3,, any length) scaled to unit length; raise CloudError naming ``what`` if it is zero or not finite."""
    array = np.asarray(vector, dtype=float)
    norm = np.linalg.norm(array) if array.shape == (3,) else 0.0
    if not np.isfinite(norm) or norm < 1e-12:
        raise CloudError(f"{what} must be a non-zero finite 3-vector, got {vector!r}")
    return array / norm


def in_box(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Whether each of ``points`` (n, 3) lies in the box from ``low`` to ``high`` (3,), column by column: numpy's
    ``all(axis=1)`` over (n, 3) is about ten times slower."""
    inside = (points[:, 0] >= low[0]) & (points[:, 0] <= high[0])
    for axis in (1, 2):
        inside &= (points[:, axis] >= low[axis]) & (points[:, axis] <= high[axis])
    return inside


def finite_rows(points: np.ndarray) -> np.ndarray:
    """Whether each row of ``points`` (n, 3) has three finite coordinates, column by column (as :func:`in_box`:
    ``np.isfinite(points).all(axis=1)`` takes ten times as long on a frame)."""
    return np.isfinite(points[:, 0]) & np.isfinite(points[:, 1]) & np.isfinite(points[:, 2])


def kd_tree(points: np.ndarray) -> cKDTree:
    """A k-d tree on ``points`` (n, 3) with sliding-midpoint splits and uncompacted nodes: scipy's defaults (median
    splits, compacted nodes) take about twice as long to build and save nothing in the few hundred to few thousand
    queries made on each tree here. Queries give the same answers either way."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def cell_numbers(cells: np.ndarray, extent: list[int]) -> np.ndarray:
    """Each of ``cells`` (n, 3, whole numbers >= 0, below ``extent`` per axis) numbered in lexicographic order."""
    return (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]


def box_corners(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The low and high corners, (d,) each, of the axis-aligned box around ``points`` (n, d; n > 0)."""
    # Column by column: numpy's axis-0 reductions over a C-ordered (N, 3) array are about ten times slower.
    return (np.array([points[:, axis].min() for axis in range(points.shape[1])]),
            np.array([points[:, axis].max() for axis in range(points.shape[1])]))
