"""Isolated outliers of a scanned point cloud (points several mm off the document surface).

A point is an outlier when it lies far from the coordinate-wise median of its nearest
neighbours, measured against the local point spacing; the median keeps the test valid next
to a few other outliers and at folds and page edges, where the neighbourhood is one-sided.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from processing.errors import InputError

DEFAULT_NEIGHBOURS = 8
DEFAULT_SPACING_FACTOR = 3.0
NEIGHBOUR_EPS = 0.5  # approximate neighbours (within 1.5x the true distances) suffice here


def outliers_from_neighbours(
    points: np.ndarray,
    neighbours: np.ndarray,
    nearest_distance: np.ndarray,
    threshold_mm: float | None = None,
    spacing_factor: float = DEFAULT_SPACING_FACTOR,
) -> np.ndarray:
    """Outlier flags (N,) bool from precomputed neighbour lists.

    ``neighbours`` (N, k) indexes each point's k nearest other points, ``nearest_distance`` (N,)
    is each point's distance to its nearest other point. A point is an outlier when its distance
    to the median of its neighbours exceeds ``threshold_mm``, by default ``spacing_factor`` times
    the local spacing (the median nearest-neighbour distance of its neighbours, which an
    isolated point does not inflate).
    """
    centre = _median_along_axis1(points[neighbours])
    offset = np.linalg.norm(points - centre, axis=1)
    if threshold_mm is None:
        local_spacing = _median_along_axis1(nearest_distance[neighbours])
        threshold = spacing_factor * local_spacing
    else:
        threshold = np.full(len(points), float(threshold_mm))
    return offset > threshold


def remove_outliers(
    points: np.ndarray,
    neighbours: int = DEFAULT_NEIGHBOURS,
    threshold_mm: float | None = None,
    spacing_factor: float = DEFAULT_SPACING_FACTOR,
) -> np.ndarray:
    """Keep mask (N,) bool: False for isolated points off the surface (see module docstring)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError("cloud", f"points must have shape (N, 3), got {pts.shape}")
    if len(pts) <= neighbours:
        return np.ones(len(pts), dtype=bool)
    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    dist, idx = tree.query(pts, k=neighbours + 1, eps=NEIGHBOUR_EPS, workers=-1)
    return ~outliers_from_neighbours(pts, idx[:, 1:], dist[:, 1], threshold_mm, spacing_factor)


def _median_along_axis1(values: np.ndarray) -> np.ndarray:
    """Median over axis 1 of a small axis (a sort is faster than np.median there)."""
    ordered = np.sort(values, axis=1)
    k = values.shape[1]
    return 0.5 * (ordered[:, (k - 1) // 2] + ordered[:, k // 2])
