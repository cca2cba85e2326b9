"""Seams along folds in a restored page, measured against the flat ground truth.

A restored page's shading (the output over the true albedo, one gain per channel) should be
flat where the page was folded: a fold whose illumination edge was found only in part, or
whose two sides were corrected differently, leaves a line of pixels along it that is lighter
or darker than its neighbours (issue-level measure beyond the paper's Sec. 6.1). Dividing by
the truth takes the content out of the measure, so a checkerboard's squares or a map's lines
do not read as seams; pixels on the truth's own edges are left out, since a sub-pixel shift
of the output would make them differ from the truth there whatever the shading.

Coordinates are the restored image's pixels; a fold is a straight line across which the
coordinate ``s = x cos(phi) + y sin(phi)`` (pixels) is constant. Each pixel is compared with its
own neighbours across the fold, so shading that changes along the fold, where content edges
leave different rows measurable at different distances from it, is not taken for a seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

DARKEST_TRUTH = 0.15  # truth albedo below this carries too little signal for a ratio
EDGE_GRADIENT = 0.02  # truth albedo change per pixel above which a pixel is on content's edge
MIN_BIN_PIXELS = 20  # a profile bin with fewer usable pixels is not measured


def placed_truth(truth: np.ndarray, output_grey: np.ndarray, alpha: np.ndarray,
                 top_left_px: tuple[float, float]) -> tuple[np.ndarray, tuple[float, float]]:
    """The flat truth (h, w, 3) in the output's pixel grid (H, W, 3), and where its top-left
    corner went: first put at ``top_left_px`` (x, y; output pixels, the truth rendered at the
    output's sampling), then moved by the translation that maximises the enhanced
    correlation coefficient (``cv2.findTransformECC``) between the two over the page
    (``alpha``)."""
    height, width = output_grey.shape
    grey = cv2.cvtColor(truth.astype(np.float32), cv2.COLOR_RGB2GRAY)
    first = np.float32([[1, 0, top_left_px[0]], [0, 1, top_left_px[1]]])
    placed_grey = cv2.warpAffine(grey, first, (width, height), flags=cv2.INTER_LINEAR,
                                 borderValue=1.0)
    residual = np.eye(2, 3, dtype=np.float32)  # output pixels to the placed truth's
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
    _, residual = cv2.findTransformECC(output_grey.astype(np.float32), placed_grey, residual,
                                       cv2.MOTION_TRANSLATION, criteria,
                                       (alpha > 0).astype(np.uint8), 5)
    shift = first.copy()
    shift[:, 2] -= residual[:, 2]
    placed = cv2.warpAffine(truth.astype(np.float32), shift, (width, height),
                            flags=cv2.INTER_LINEAR, borderValue=(1.0, 1.0, 1.0))
    return placed, (float(shift[0, 2]), float(shift[1, 2]))


def shading_against_truth(output: np.ndarray, truth: np.ndarray, page: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """The output's shading (H, W): its grey level over the truth's after one least-squares
    gain per channel towards the output over ``page``, and where that ratio means anything
    (on the page, truth bright enough and away from the truth's edges)."""
    out = np.asarray(output, np.float64)
    ref = np.asarray(truth, np.float64)
    gains = (out[page] * ref[page]).sum(axis=0) / np.maximum((ref[page] ** 2).sum(axis=0),
                                                             1e-12)
    ref_grey = cv2.cvtColor((ref * gains).astype(np.float32), cv2.COLOR_RGB2GRAY)
    out_grey = cv2.cvtColor(out.astype(np.float32), cv2.COLOR_RGB2GRAY)
    gx = cv2.Sobel(ref_grey, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(ref_grey, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    steep = cv2.dilate((np.hypot(gx, gy) > EDGE_GRADIENT * float(gains.mean())).astype(np.uint8),
                       np.ones((5, 5), np.uint8)) > 0
    usable = page & ~steep & (ref_grey > DARKEST_TRUTH * float(gains.mean()))
    shading = np.divide(out_grey, ref_grey, out=np.zeros_like(out_grey), where=usable)
    return shading.astype(np.float64), usable


@dataclass(frozen=True)
class FoldSeam:
    """The largest step along a fold: in robust standard deviations of the steps elsewhere
    (within the noise: <= 3) and as a share of the shading (%)."""

    sigmas: float
    percent: float


def steps_across(shading: np.ndarray, usable: np.ndarray, direction_deg: float,
                 neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's shading minus the mean of its ``neighbours`` either side across a fold
    running at ``direction_deg`` (one pixel apart along ``(cos phi, sin phi)``, bilinear), and
    where that step is measured: the pixel and every neighbour usable. Comparing a pixel with
    its own neighbours keeps shading that changes along the fold out of the measure."""
    phi = np.radians(direction_deg)
    rows, cols = np.indices(shading.shape, dtype=np.float64)
    weight = usable.astype(np.float64)
    total = np.zeros(shading.shape)
    measured = usable.copy()
    for j in [*range(-neighbours, 0), *range(1, neighbours + 1)]:
        at = [rows + j * np.sin(phi), cols + j * np.cos(phi)]
        total += ndimage.map_coordinates(shading, at, order=1, mode="nearest")
        measured &= ndimage.map_coordinates(weight, at, order=1, mode="constant") > 0.999
    return shading - total / (2 * neighbours), measured


def fold_seam(shading: np.ndarray, usable: np.ndarray, fold_offsets_px: list[float],
              direction_deg: float, reach_px: float, neighbours: int = 2) -> FoldSeam:
    """The largest step of the shading across the folds, in robust standard deviations
    (1.4826 MADs) of the same steps away from them.

    Each pixel's step is its difference from the mean of its ``neighbours`` either side across
    the folds (:func:`steps_across`); the profile is the mean step in bins one pixel wide along
    ``s``; the folds lie at ``fold_offsets_px`` of ``s`` and run at ``direction_deg``. Bins
    within ``reach_px`` of a fold are "at" it. A bin's noise falls with the square root of its
    pixel count (content edges leave fewer pixels in some), so the steps are compared scaled by
    it. Within the noise: <= 3; NaN where nothing near a
    fold can be measured (it runs along the content's edges)."""
    phi = np.radians(direction_deg)
    step_map, measured_map = steps_across(shading, usable, direction_deg, neighbours)
    ys, xs = np.nonzero(measured_map)
    if len(ys) == 0:
        return FoldSeam(float("nan"), float("nan"))
    s = xs * np.cos(phi) + ys * np.sin(phi)
    lowest = float(np.floor(s.min()))
    bins = (s - lowest).astype(np.int64)
    count = np.bincount(bins)
    measured = count >= MIN_BIN_PIXELS
    steps = np.full(len(count), np.nan)
    np.divide(np.bincount(bins, weights=step_map[ys, xs]), count, out=steps, where=measured)
    level = np.divide(np.bincount(bins, weights=shading[ys, xs]), count,
                      out=np.ones(len(count)), where=measured)
    centre = np.arange(len(count)) + lowest + 0.5
    at_fold = np.zeros(len(count), bool)
    for offset in fold_offsets_px:
        at_fold |= np.abs(centre - offset) <= reach_px
    away = ~at_fold & np.isfinite(steps)
    near = at_fold & np.isfinite(steps)
    if not near.any() or away.sum() < 10:  # a fold along the content's edges, or too little
        return FoldSeam(float("nan"), float("nan"))
    # a bin's mean step is noisier the fewer pixels it has: each is scaled by sqrt(count)
    scaled = steps * np.sqrt(count)
    sigma = 1.4826 * float(np.median(np.abs(scaled[away] - np.median(scaled[away]))))
    worst = int(np.flatnonzero(near)[np.argmax(np.abs(scaled[near]))])
    return FoldSeam(float(abs(scaled[worst]) / max(sigma, 1e-9)),
                    float(100.0 * abs(steps[worst]) / max(level[worst], 1e-9)))
