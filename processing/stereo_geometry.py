"""Two-view geometry of calibrated cameras: relative pose and triangulation (paper Sec. 3)."""

from __future__ import annotations

import cv2
import numpy as np

from processing.camera import Camera


def relative_pose(left: Camera, right: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Right-from-left rotation and translation (x_right = R @ x_left + t)."""
    R = right.R @ left.R.T
    return R, right.t - R @ left.t


def triangulate(left: Camera, right: Camera, left_pixels: np.ndarray,
                right_pixels: np.ndarray) -> np.ndarray:
    """World points (n, 3) seen at corresponding distorted pixels of two cameras (linear
    triangulation on undistorted normalised coordinates)."""
    norm = [cam.normalised(p).T for cam, p in ((left, left_pixels), (right, right_pixels))]
    P = [np.hstack([cam.R, cam.t.reshape(3, 1)]) for cam in (left, right)]
    homogeneous = cv2.triangulatePoints(P[0], P[1], norm[0], norm[1])
    return (homogeneous[:3] / homogeneous[3]).T
