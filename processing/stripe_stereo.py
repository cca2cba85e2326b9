"""Stereo correspondence and triangulation of laser-stripe points (paper Sec. 3).

The laser plane is not calibrated: each 3D point is triangulated from the stripe as seen by the
two calibrated video cameras. With one laser plane per frame, the epipolar line of a left
stripe point crosses the right stripe once. The right stripe is a polyline through its per-row
peaks; the crossing is found in undistorted normalised coordinates, where epipolar lines are
straight (x_r^T E x_l = 0 with the essential matrix E = [t]_x R), and mapped back to a distorted
right pixel on the same segment, so no rectified resampling is needed and slanted stripes are
interpolated along their own direction. Segments are joined only between nearby peaks
(``max_row_gap``, ``max_column_jump``), and crossings at grazing angles are rejected. Points are
then triangulated and filtered by reprojection error and depth range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from processing.camera import Camera
from processing.stereo_geometry import relative_pose, triangulate
from processing.stripe_peaks import DEFAULT_PEAKS, PeakOptions, detect_stripe


@dataclass(frozen=True)
class StereoOptions:
    """Matching and outlier settings (pixels, mm, world z)."""

    max_row_gap: int = 2  # right stripe peaks at most this many rows apart are joined
    max_column_jump: float = 3.0  # ... and at most this many columns apart
    min_crossing_sine: float = 0.05  # epipolar line and stripe segment: minimum angle (sine)
    max_reprojection_px: float = 0.5
    z_range_mm: tuple[float, float] = (-5.0, 200.0)


DEFAULT_STEREO = StereoOptions()


def essential_matrix(left: Camera, right: Camera) -> np.ndarray:
    """E with x_r^T E x_l = 0 for normalised undistorted coordinates (homogeneous)."""
    R, t = relative_pose(left, right)
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return tx @ R


def _normalised(camera: Camera, pixels: np.ndarray) -> np.ndarray:
    norm = camera.normalised(pixels)
    return np.column_stack([norm, np.ones(len(norm))])


def match_stripe(left: Camera, right: Camera, left_pixels: np.ndarray, right_pixels: np.ndarray,
                 right_rows: np.ndarray, options: StereoOptions = DEFAULT_STEREO
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Right pixels (m, 2) matching a subset of ``left_pixels`` (n, 2), and that subset's indices.

    ``right_pixels`` (k, 2) are the right stripe's peaks in increasing row order ``right_rows``.
    A left point is matched where its epipolar line crosses exactly one polyline segment.
    """
    empty = (np.zeros((0, 2)), np.zeros(0, dtype=np.int64))
    if len(left_pixels) == 0 or len(right_pixels) < 2:
        return empty
    xl = _normalised(left, left_pixels)
    xr = _normalised(right, right_pixels)
    lines = xl @ essential_matrix(left, right).T  # (n, 3): l = E x_l
    lines /= np.hypot(lines[:, 0], lines[:, 1])[:, None]
    joined = ((np.diff(right_rows) <= options.max_row_gap)
              & (np.abs(np.diff(right_pixels[:, 0])) <= options.max_column_jump))
    seg_start = np.flatnonzero(joined)
    a, b = xr[seg_start], xr[seg_start + 1]
    seg_len = np.hypot(*(b - a)[:, :2].T)
    sa = lines @ a.T  # signed distances of segment ends to each line, (n, s)
    sb = lines @ b.T
    crosses = (sa * sb <= 0.0) & (sa != sb)
    crosses &= np.abs(sa - sb) >= options.min_crossing_sine * seg_len[None, :]
    count = crosses.sum(axis=1)
    matched = np.flatnonzero(count == 1)
    if matched.size == 0:
        return empty
    seg = np.argmax(crosses[matched], axis=1)
    fa, fb = sa[matched, seg], sb[matched, seg]
    frac = fa / (fa - fb)
    start = right_pixels[seg_start[seg]]
    end = right_pixels[seg_start[seg] + 1]
    return start + frac[:, None] * (end - start), matched


def reprojection_errors(camera: Camera, points: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Pixel distance (n,) between projected ``points`` and observed ``pixels``."""
    return np.linalg.norm(camera.project(points) - pixels, axis=1)


def triangulate_stripe(left: Camera, right: Camera, left_pixels: np.ndarray,
                       right_pixels: np.ndarray, right_rows: np.ndarray,
                       options: StereoOptions = DEFAULT_STEREO) -> np.ndarray:
    """World points (m, 3) of one frame's stripe seen by both cameras (paper Sec. 3)."""
    right_match, index = match_stripe(left, right, left_pixels, right_pixels, right_rows,
                                      options)
    if index.size == 0:
        return np.zeros((0, 3))
    left_match = left_pixels[index]
    points = triangulate(left, right, left_match, right_match)
    error = np.maximum(reprojection_errors(left, points, left_match),
                       reprojection_errors(right, points, right_match))
    z_low, z_high = options.z_range_mm
    keep = ((error <= options.max_reprojection_px) & (points[:, 2] >= z_low)
            & (points[:, 2] <= z_high) & np.isfinite(points).all(axis=1))
    return points[keep]


def stripe_frame_points(left: Camera, right: Camera, left_frame: np.ndarray,
                        left_background: np.ndarray, right_frame: np.ndarray,
                        right_background: np.ndarray, peaks: PeakOptions = DEFAULT_PEAKS,
                        stereo: StereoOptions = DEFAULT_STEREO) -> np.ndarray:
    """World points (m, 3) of one stereo laser frame: per-row peaks in both images, epipolar
    matching and triangulation (paper Sec. 3)."""
    lp = detect_stripe(left_frame, left_background, peaks)
    rp = detect_stripe(right_frame, right_background, peaks)
    return triangulate_stripe(left, right, lp.pixels, rp.pixels, rp.rows, stereo)
