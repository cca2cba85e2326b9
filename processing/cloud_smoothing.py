"""Noise removal from a stripe-scanned point cloud that keeps creases sharp.

The paper's cloud (Sec. 3) feeds the depth image directly. A stripe on dark ink is a few DN
above the sensor noise, so its points scatter along the viewing rays far more than points on
paper. Each point is therefore moved along its local surface normal onto a robust plane fitted
to its neighbours within ``radius_mm`` (not to itself, so its own error has no say): the
neighbours are weighted by distance (a quartic kernel) and by their stripe weights (inverse
variance from the stripe contrast), and by a Tukey weight on their offset from the plane,
iterated from the median offset. The Tukey weight discounts the far side of a fold, so a crease
is rounded much less than by a plain plane fit (tests/test_cloud_smoothing.py: 0.20 against 0.49
mm on a 120-degree roof); the median start makes the fit side with the majority of the
neighbourhood. Points with too few neighbours, or whose neighbours all lie along one stripe
(sweeps sparser than the radius), are left as they are. Work is done in blocks so memory stays
bounded for clouds of any size.

On dark ink even the fit over all neighbours within the radius keeps a few hundredths of a
millimetre of noise. There a fit over a wider radius is tried, and taken only where it agrees
with the narrow one within a few of the narrow fit's standard errors: a choice of smoothing
scale by agreement of nested estimates (Lepski's method), so the wider plane is used where the
surface is flat at its scale and not where it reaches across a crease or a tight curl.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from processing.smoothing_options import DEFAULT_SMOOTHING, SmoothingOptions

TUKEY_C = 4.685  # Tukey biweight constant, in robust standard deviations
MAD_TO_SIGMA = 1.4826
PLANE_PARAMETERS = 3  # offset and two tilts




def local_normals(neighbourhood: np.ndarray, weights: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (n, 3) of weighted neighbourhoods (n, k, 3), the direction of least
    weighted spread about their weighted centroid, and the ratio (n,) of the middle to the
    largest spread: near 0 where the neighbours lie along a line and give no normal."""
    total = np.maximum(weights.sum(axis=1, keepdims=True), 1e-300)
    centroid = np.matmul(weights[:, None, :], neighbourhood)[:, 0, :] / total
    spread = neighbourhood - centroid[:, None, :]
    covariance = np.matmul(spread.transpose(0, 2, 1) * weights[:, None, :], spread)
    values, vectors = np.linalg.eigh(covariance)
    with np.errstate(divide="ignore", invalid="ignore"):
        breadth = np.nan_to_num(values[:, 1] / values[:, 2])
    return vectors[:, :, 0], breadth


def masked_median(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Median (n,) of each row of ``values`` (n, k) over its ``valid`` entries; 0 for a row
    without any."""
    ordered = np.sort(np.where(valid, values, np.inf), axis=1)
    count = valid.sum(axis=1)
    rows = np.arange(len(values))
    low = ordered[rows, np.maximum(count - 1, 0) // 2]
    high = ordered[rows, np.minimum(count // 2, values.shape[1] - 1)]
    return np.where(count > 0, 0.5 * (low + high), 0.0)


def robust_offsets(offsets: np.ndarray, weights: np.ndarray, valid: np.ndarray,
                   options: SmoothingOptions = DEFAULT_SMOOTHING) -> np.ndarray:
    """Tukey M-estimate (n,) of the plane offset from weighted neighbour offsets (n, k),
    started from their median."""
    centre = masked_median(offsets, valid)
    mad = masked_median(np.abs(offsets - centre[:, None]), valid)
    scale = np.maximum(TUKEY_C * MAD_TO_SIGMA * mad, options.scale_floor_mm)
    for _ in range(options.iterations):
        u = (offsets - centre[:, None]) / scale[:, None]
        w = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0) * weights
        centre = (w * offsets).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-300)
    return centre


def neighbour_count(total_points: int, options: SmoothingOptions = DEFAULT_SMOOTHING) -> int:
    """Neighbours asked of the tree for each point of a cloud of ``total_points``."""
    return min(int(options.neighbours), total_points - 1)


def influence_radius_mm(options: SmoothingOptions = DEFAULT_SMOOTHING) -> float:
    """The farthest (mm) a point's smoothed position can depend on other points."""
    return options.radius_mm * max(options.wider_factor, 1.0)


def plane_fits(points: np.ndarray, weights: np.ndarray, tree: cKDTree, here: np.ndarray,
               k: int, radius_mm: float, options: SmoothingOptions = DEFAULT_SMOOTHING
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robust planes of the ``k`` nearest neighbours within ``radius_mm`` of each point of
    ``here`` (m, 3), the point itself left out (module doc): the offset (m,) of the point's
    plane along its unit normal (m, 3), the offset's standard error (m,; mm: the sandwich
    variance of the neighbours' weighted scatter about the plane), and whether the fit can be
    used (m,; enough neighbours, not all along one stripe)."""
    distance, index = tree.query(here, k=k + 1, distance_upper_bound=radius_mm)
    distance = distance.reshape(len(here), k + 1)[:, 1:]  # the point itself is first
    index = index.reshape(len(here), k + 1)[:, 1:]
    valid = np.isfinite(distance)
    index = np.where(valid, index, 0)
    near = points[index]
    kernel = np.where(valid, (1.0 - (np.where(valid, distance, 0.0) / radius_mm) ** 2) ** 2,
                      0.0)
    kernel *= weights[index]
    normal, breadth = local_normals(near, kernel)
    offsets = np.einsum("nki,ni->nk", near - here[:, None, :], normal)
    shift = robust_offsets(offsets, kernel, valid, options)
    residual = offsets - shift[:, None]
    spread = MAD_TO_SIGMA * masked_median(np.abs(residual), valid)
    kept = kernel * (np.abs(residual) <= TUKEY_C * spread[:, None])  # the Tukey fit's inliers
    total = np.maximum(kept.sum(axis=1), 1e-300)
    # the weighted mean's sandwich variance, with the plane's three parameters' share of the
    # effective number of neighbours
    effective = total ** 2 / np.maximum((kept ** 2).sum(axis=1), 1e-300)
    dof = effective / np.maximum(effective - PLANE_PARAMETERS, 1.0)
    error = np.sqrt((kept ** 2 * residual ** 2).sum(axis=1) * dof) / total
    usable = (valid.sum(axis=1) >= options.min_neighbours) & (breadth >= options.min_breadth)
    return shift, normal, error, usable


def smoothed_positions(points: np.ndarray, weights: np.ndarray, tree: cKDTree,
                       here: np.ndarray, k: int,
                       options: SmoothingOptions = DEFAULT_SMOOTHING) -> np.ndarray:
    """``here`` (m, 3), points of the cloud ``points`` (n, 3) indexed by ``tree``, moved onto
    the robust planes of their ``k`` nearest neighbours within the radius, or of the wider
    radius where the narrow fit is noisy and the two agree (module doc)."""
    smoothed = np.array(here, dtype=np.float64)
    wide_k = min(int(np.ceil(k * options.wider_factor ** 2)), len(points) - 1)
    for start in range(0, len(here), options.block):
        block = smoothed[start:start + options.block]
        shift, normal, error, usable = plane_fits(points, weights, tree, block, k,
                                                  options.radius_mm, options)
        moved = block + np.where(usable, shift, 0.0)[:, None] * normal
        noisy = np.flatnonzero(usable & (error > options.wider_above_mm))
        if options.wider_factor > 1.0 and len(noisy):
            wide_shift, wide_normal, _, wide_usable = plane_fits(
                points, weights, tree, block[noisy], wide_k,
                options.radius_mm * options.wider_factor, options)
            wide = block[noisy] + wide_shift[:, None] * wide_normal
            apart = np.abs(((wide - moved[noisy]) * normal[noisy]).sum(axis=1))
            agree = wide_usable & (apart <= options.wider_agreement * error[noisy])
            moved[noisy[agree]] = wide[agree]
        smoothed[start:start + options.block] = moved
    return smoothed


def smooth_cloud(points: np.ndarray, weights: np.ndarray | None = None,
                 options: SmoothingOptions = DEFAULT_SMOOTHING) -> np.ndarray:
    """Points (n, 3) moved onto robust local planes of their neighbours (see module doc);
    ``weights`` (n,) are the points' relative inverse variances (all equal if None)."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return points.copy()
    point_weights = np.ones(len(points)) if weights is None else np.asarray(weights, float)
    return smoothed_positions(points, point_weights, cKDTree(points), points,
                              neighbour_count(len(points), options), options)
