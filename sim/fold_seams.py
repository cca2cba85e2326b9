"""Seams along folds in a restored page, measured against the flat ground truth.

A restored page's shading (the output over the true albedo, one gain per channel) should be
flat where the page was folded: a fold whose illumination edge was found only in part, or
whose two sides were corrected differently, leaves a line of pixels along it that is lighter
or darker than its neighbours (issue-level measure beyond the paper's Sec. 6.1). Dividing by
the truth takes the content out of the measure, so a checkerboard's squares or a map's lines
do not read as seams; pixels on the truth's own edges are left out, since a sub-pixel shift
of the output would make them differ from the truth there whatever the shading.

Coordinates are the restored image's pixels; a fold is a straight line across which the
coordinate ``s = x cos(phi) + y sin(phi)`` (pixels) is constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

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


def fold_seam(shading: np.ndarray, usable: np.ndarray, fold_offsets_px: list[float],
              direction_deg: float, reach_px: float, neighbours: int = 2) -> FoldSeam:
    """The largest step of the shading profile across the folds, in robust standard
    deviations (1.4826 MADs) of the same steps away from them.

    The profile is the mean shading over the usable pixels in bins one pixel wide along
    ``s``; the folds lie at ``fold_offsets_px`` of ``s`` and run at ``direction_deg``. A
    bin's step is its difference from the mean of its ``neighbours`` either side; bins within
    ``reach_px`` of a fold are "at" it. Within the noise: <= 3; NaN where nothing near a fold
    can be measured (it runs along the content's edges)."""
    phi = np.radians(direction_deg)
    ys, xs = np.nonzero(usable)
    s = xs * np.cos(phi) + ys * np.sin(phi)
    lowest = float(np.floor(s.min()))
    bins = (s - lowest).astype(np.int64)
    count = np.bincount(bins)
    total = np.bincount(bins, weights=shading[ys, xs])
    measured = count >= MIN_BIN_PIXELS
    profile = np.divide(total, count, out=np.zeros(len(count)), where=measured)
    k = neighbours
    steps = np.full(len(profile), np.nan)
    for i in range(k, len(profile) - k):
        around = np.r_[i - k:i, i + 1:i + k + 1]
        if measured[i] and measured[around].all():
            steps[i] = profile[i] - profile[around].mean()
    centre = np.arange(len(profile)) + lowest + 0.5
    at_fold = np.zeros(len(profile), bool)
    for offset in fold_offsets_px:
        at_fold |= np.abs(centre - offset) <= reach_px
    away = ~at_fold & np.isfinite(steps)
    near = at_fold & np.isfinite(steps)
    if not near.any() or away.sum() < 10:  # a fold along the content's edges, or too little
        return FoldSeam(float("nan"), float("nan"))
    sigma = 1.4826 * float(np.median(np.abs(steps[away] - np.median(steps[away]))))
    worst = int(np.flatnonzero(near)[np.argmax(np.abs(steps[near]))])
    return FoldSeam(float(abs(steps[worst]) / max(sigma, 1e-9)),
                    float(100.0 * abs(steps[worst]) / max(profile[worst] - steps[worst], 1e-9)))
