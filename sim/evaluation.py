"""Quality measures of restorations against the simulator's ground truth (paper Sec. 6.1)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from processing.texture_map import MM_PER_INCH
from sim.scene import Scene

DETECT_SQUARE_PX = 48.0
REFINE_BLUR_PX = 2.0  # cornerSubPix snaps towards pixel positions on sharply antialiased edges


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


def find_checkerboard_corners(
    gray: np.ndarray, pattern: tuple[int, int], square_px: float
) -> np.ndarray | None:
    """Inner corners (rows*cols, 2) ordered row by row from the top-left, or None if not found.

    Found on a copy scaled to about DETECT_SQUARE_PX per square (the detectors fail on very large
    squares), then refined at full resolution with cv2.cornerSubPix on a slightly blurred copy.
    """
    scale = min(1.0, DETECT_SQUARE_PX / square_px)
    small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    found, corners = cv2.findChessboardCorners(
        small, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found:
        found, corners = cv2.findChessboardCornersSB(small, pattern,
                                                     flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    corners = (corners.reshape(-1, 2) + 0.5) / scale - 0.5
    half = max(3, int(square_px / 4))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    start = corners.astype(np.float32).reshape(-1, 1, 2)
    smooth = cv2.GaussianBlur(np.ascontiguousarray(gray), (0, 0), REFINE_BLUR_PX)
    refined = cv2.cornerSubPix(smooth, start, (half, half), (-1, -1), criteria)
    cols, rows = pattern
    grid = refined.reshape(rows, cols, 2)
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


def page_rotation_in_image(scene: Scene, samples: int = 25) -> float:
    """Rotation (radians) of the best similarity from the flat page to its still image.

    "Upright" output shows the document as the still image does, so this is the rotation a
    correctly oriented restoration has relative to the page's own axes.
    """
    width, height = scene.page_size
    u, v = np.meshgrid(np.linspace(0, width, samples), np.linspace(0, height, samples))
    page = np.column_stack([u.ravel(), v.ravel()])
    pixels = scene.still.project(scene.sheet.points(page[:, 0], page[:, 1]))
    return fit_similarity(page, pixels)[1]


def corner_accuracy(
    restored_corners_px: np.ndarray, dpi: float, true_corners_mm: np.ndarray,
    control_corners_px: np.ndarray, expected_rotation: float = 0.0,
) -> CornerAccuracy:
    """Paper Fig. 8 measure plus the physical scale and orientation of the restored image.

    ``expected_rotation`` (radians) is the rotation of a correctly upright output relative to
    the page axes (see page_rotation_in_image).
    """
    homography, _ = cv2.findHomography(restored_corners_px, control_corners_px, 0)
    mapped = cv2.perspectiveTransform(restored_corners_px.reshape(-1, 1, 2), homography)
    errors = np.linalg.norm(mapped.reshape(-1, 2) - control_corners_px, axis=1)
    scale, angle, _ = fit_similarity(restored_corners_px * MM_PER_INCH / dpi, true_corners_mm)
    error = np.angle(np.exp(-1j * (angle + expected_rotation)))
    return CornerAccuracy(errors, abs(1.0 / scale - 1.0), float(np.degrees(abs(error))))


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
