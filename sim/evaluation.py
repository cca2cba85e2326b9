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


@dataclass(frozen=True)
class OutlineAccuracy:
    """How whole and how square a restored rectangular page is (issue-level measures beyond
    the paper): the share of the true page's area the output covers, the distance (mm) from
    the true page's edge to the output's edge (mean and 95th percentile along the edge), and
    the skew (degrees) of the page's edges from the output's axes; ``centre_px`` is where the
    true page was put (x, y, output pixels)."""

    completeness: float
    outline_mean_mm: float
    outline_p95_mm: float
    skew_deg: float
    centre_px: tuple[float, float]


def outline_accuracy(alpha: np.ndarray, ppi: float,
                     page_mm: tuple[float, float]) -> OutlineAccuracy:
    """Measure a restored page (``alpha`` (H, W) bool, the output's coverage, at ``ppi``)
    against the true ``page_mm`` (width, height) rectangle, turned as the output's
    minimum-area rectangle and centred between the output's median edges (so a clipped corner
    or a spike does not move it)."""
    px_per_mm = ppi / MM_PER_INCH
    pad = max(alpha.shape) // 8
    alpha = np.pad(alpha, pad)  # room for a true edge beyond the output's
    ys, xs = np.nonzero(alpha)
    _, _, angle = cv2.minAreaRect(np.column_stack([xs, ys]).astype(np.float32))
    skew = (angle + 45.0) % 90.0 - 45.0  # the output is upright: u along +x, turned by skew
    centre = _median_edges_centre(alpha, skew)
    a = np.radians(skew)
    axes = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])  # rows: page u, v
    half = 0.5 * px_per_mm * np.array([page_mm[0], page_mm[1]])
    corners = centre + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half) @ axes
    true_page = np.zeros(alpha.shape, np.uint8)
    cv2.fillPoly(true_page, [np.rint(corners).astype(np.int32)], 1)
    true_page = true_page.astype(bool)
    completeness = float((alpha & true_page).sum()) / float(true_page.sum())
    edge = alpha & ~(cv2.erode(alpha.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    to_edge = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    samples = []
    for start, end in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        t = np.linspace(0.0, 1.0, max(2, int(np.hypot(*(end - start)))))[:, None]
        samples.append(start + t * (end - start))
    perimeter = np.rint(np.concatenate(samples)).astype(int)
    inside = ((perimeter[:, 0] >= 0) & (perimeter[:, 0] < alpha.shape[1])
              & (perimeter[:, 1] >= 0) & (perimeter[:, 1] < alpha.shape[0]))
    distance_mm = np.full(len(perimeter), np.inf)
    distance_mm[inside] = to_edge[perimeter[inside, 1], perimeter[inside, 0]] / px_per_mm
    return OutlineAccuracy(completeness, float(np.mean(distance_mm)),
                           float(np.percentile(distance_mm, 95)), float(skew),
                           (float(centre[0]) - pad, float(centre[1]) - pad))


def _median_edges_centre(alpha: np.ndarray, skew_deg: float) -> np.ndarray:
    """Pixel (x, y) midway between the median left and right, top and bottom ends of the
    rows and columns of ``alpha`` turned by ``-skew_deg`` about the image centre."""
    height, width = alpha.shape
    pivot = (width / 2.0, height / 2.0)
    turn = cv2.getRotationMatrix2D(pivot, skew_deg, 1.0)  # undoes the skew (y down)
    level = cv2.warpAffine(alpha.astype(np.uint8), turn, (width, height),
                           flags=cv2.INTER_NEAREST) > 0
    rows, cols = level.any(axis=1), level.any(axis=0)
    left = np.argmax(level[rows], axis=1)
    right = width - 1 - np.argmax(level[rows][:, ::-1], axis=1)
    top = np.argmax(level[:, cols], axis=0)
    bottom = height - 1 - np.argmax(level[::-1][:, cols], axis=0)
    level_centre = np.array([0.5 * (np.median(left) + np.median(right)),
                             0.5 * (np.median(top) + np.median(bottom)), 1.0])
    back = cv2.invertAffineTransform(turn)
    return back @ level_centre
