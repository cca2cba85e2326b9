"""Cloud smoothing done while a sweep runs, with exactly the result of smoothing afterwards.

A point's smoothed position (processing.cloud_smoothing) depends only on the cloud's points
within the smoothing radius of it. A sweep delivers the cloud one stripe at a time, and a
point's neighbours come from stripes close to its own, so most points can be smoothed long
before the sweep ends. Every ``batch`` stripes, the points of stripes at least ``guard``
stripes old are smoothed against the cloud so far. A settled point is re-opened if a later
stripe brings a point within the radius of it, whatever the geometry (a grazing stripe, a
stripe out of order), so the final cloud is the same as ``smooth_cloud`` of the whole sweep;
what is left when the sweep ends is fewer than the last ``guard + batch`` stripes and any
re-opened points. The wider fits tried where a point's narrow fit is noisy (dark ink) reach
twice as far and are made when the sweep ends, over the whole cloud, from the narrow fits kept
for them: done while sweeping they would slow the sweep itself.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from processing.cloud_smoothing import (
    DEFAULT_SMOOTHING,
    NarrowFits,
    SmoothingOptions,
    narrow_fits,
    neighbour_count,
    widened_positions,
)


def _inside(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.all((points >= low) & (points <= high), axis=1)


class StreamingSmoother:
    """Smooths a cloud that arrives stripe by stripe (see module doc)."""

    def __init__(self, options: SmoothingOptions = DEFAULT_SMOOTHING, batch: int = 16,
                 guard: int = 12):
        self.options = options
        self.batch = batch
        self.guard = guard
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # stripes not yet appended
        self._points = np.zeros((0, 3))
        self._weights = np.zeros(0)
        self._stripe = np.zeros(0, dtype=np.int64)  # each point's stripe number
        self._fits = NarrowFits.unfitted(np.zeros((0, 3)))  # each point's narrow fit
        self._settled = np.zeros(0, dtype=bool)
        self._taken = 0  # stripes appended to the arrays
        self.reopened = 0  # settled points re-opened by a later stripe

    def add(self, points: np.ndarray, weights: np.ndarray) -> None:
        """Take one stripe's points (n, 3) and weights (n,)."""
        self._pending.append((np.asarray(points, np.float64), np.asarray(weights, np.float64)))
        if len(self._pending) == self.batch:
            self._settle(final=False)

    @property
    def settled(self) -> int:
        """Points smoothed so far (and not re-opened since)."""
        return int(self._settled.sum())

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All points in arrival order: raw (n, 3), weights (n,) and smoothed (n, 3)."""
        self._settle(final=True)
        if len(self._points) < 2:
            return self._points, self._weights, self._points.copy()
        smoothed = widened_positions(self._points, self._weights, cKDTree(self._points),
                                     self._points, self._fits,
                                     neighbour_count(len(self._points), self.options),
                                     self.options)
        return self._points, self._weights, smoothed

    def _take_new_stripes(self) -> np.ndarray:
        """Append the stripes added since the last settling; returns the new points' indices."""
        first = len(self._points)
        new, self._pending = self._pending, []
        if new:
            counts = [len(p) for p, _ in new]
            self._points = np.concatenate([self._points, *(p for p, _ in new)])
            self._weights = np.concatenate([self._weights, *(w for _, w in new)])
            self._stripe = np.concatenate([self._stripe, np.repeat(
                np.arange(self._taken, self._taken + len(new)), counts)])
            self._fits = NarrowFits.joined(
                [self._fits, *(NarrowFits.unfitted(p) for p, _ in new)])
            self._settled = np.concatenate([self._settled, np.zeros(sum(counts), bool)])
            self._taken += len(new)
        return np.arange(first, len(self._points))

    def _reopen_near(self, new: np.ndarray) -> None:
        """Settled points within the radius of the ``new`` points are no longer settled."""
        radius = self.options.radius_mm
        if not len(new) or not self._settled.any():
            return
        fresh = self._points[new]
        candidates = np.flatnonzero(self._settled & _inside(
            self._points, fresh.min(axis=0) - radius, fresh.max(axis=0) + radius))
        if not len(candidates):
            return
        distance, _ = cKDTree(fresh).query(self._points[candidates], k=1,
                                           distance_upper_bound=radius)
        near = candidates[np.isfinite(distance)]
        self._settled[near] = False
        self.reopened += len(near)

    def _settle(self, final: bool) -> None:
        self._reopen_near(self._take_new_stripes())
        total = len(self._points)
        if total < 2:
            self._settled[:] = True
            return
        if not final and total <= self.options.neighbours:
            return  # the neighbour count is not yet the final cloud's
        ready = ~self._settled if final else ~self._settled & (
            self._stripe <= self._taken - 1 - self.guard)
        chosen = np.flatnonzero(ready)
        if not len(chosen):
            return
        here = self._points[chosen]
        radius = self.options.radius_mm
        window = np.flatnonzero(_inside(self._points, here.min(axis=0) - radius,
                                        here.max(axis=0) + radius))
        local = self._points[window]
        fits = narrow_fits(local, self._weights[window], cKDTree(local), here,
                           neighbour_count(total, self.options), self.options)
        for mine, theirs in zip(self._fits.columns, fits.columns, strict=True):
            mine[chosen] = theirs
        self._settled[chosen] = True
