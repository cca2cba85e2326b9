"""Quality measures of restorations against the simulator's ground truth (paper Sec. 6.1)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

MM_PER_INCH = 25.4


@dataclass(frozen=True)
class CornerAccuracy:
    """Checkerboard-corner agreement of a restored image with the flat control (paper Fig. 8)."""

    errors_px: np.ndarray  # per-corner distance after projective alignment, output pixels
    scale_error: float  # relative error of physical size implied by the resolution tag
    orientation_error_deg: float  # rotation of the restored content w.r.t. upright

    @property
    def mean_px(self) -> float:
        return float(self.errors_px.mean())

    @property
    def std_px(self) -> float:
        return float(self.errors_px.std())


def find_checkerboard_corners(gray: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Inner corners (rows*cols, 2) ordered row by row from the top-left, or None if not found."""
    image = np.ascontiguousarray(gray)
    found, corners = cv2.findChessboardCornersSB(
        image, pattern, flags=cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found:
        return None
    cols, rows = pattern
    grid = corners.reshape(rows, cols, 2)
    if grid[0, 0, 1] > grid[-1, 0, 1]:
        grid = grid[::-1]
    if grid[0, 0, 0] > grid[0, -1, 0]:
        grid = grid[:, ::-1]
    return grid.reshape(-1, 2).astype(np.float64)


def fit_similarity(source: np.ndarray, target: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Least-squares similarity target ~ s R source + t (Umeyama); returns (s, angle_rad, t)."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    a, b = source - mu_s, target - mu_t
    cov = b.T @ a / len(a)
    u, sig, vt = np.linalg.svd(cov)
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ d @ vt
    scale = float(np.trace(np.diag(sig) @ d) / (a**2).sum(axis=1).mean())
    return scale, float(np.arctan2(rot[1, 0], rot[0, 0])), mu_t - scale * rot @ mu_s


def corner_accuracy(
    restored_corners_px: np.ndarray, dpi: float, true_corners_mm: np.ndarray,
    control_corners_px: np.ndarray,
) -> CornerAccuracy:
    """Paper Fig. 8 measure plus the physical scale and orientation of the restored image."""
    homography, _ = cv2.findHomography(restored_corners_px, control_corners_px, 0)
    mapped = cv2.perspectiveTransform(restored_corners_px.reshape(-1, 1, 2), homography)
    errors = np.linalg.norm(mapped.reshape(-1, 2) - control_corners_px, axis=1)
    scale, angle, _ = fit_similarity(restored_corners_px * MM_PER_INCH / dpi, true_corners_mm)
    return CornerAccuracy(errors, abs(1.0 / scale - 1.0), float(np.degrees(abs(angle))))


def psnr(image: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Peak signal-to-noise ratio in dB of float images in [0, 1] over the masked pixels."""
    diff = (np.asarray(image, np.float64) - np.asarray(reference, np.float64)) ** 2
    if mask is not None:
        diff = diff[mask]
    mse = float(diff.mean())
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def gain_fitted(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The image times one least-squares gain per channel towards the reference (over mask)."""
    img = np.asarray(image, np.float64)
    ref = np.asarray(reference, np.float64)
    gains = (img[mask] * ref[mask]).sum(axis=0) / np.maximum((img[mask] ** 2).sum(axis=0), 1e-12)
    return img * gains
