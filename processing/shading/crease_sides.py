"""The nearest pixel of a region on a given side of a crease: reading a facet where it lies.

A point a fixed distance across a crease from a pixel lies on that pixel's facet (its side of the
fold). Where the fold meets the surface's edge at an acute angle that point can fall off the
surface, or onto pixels whose values cannot be trusted; the facet still lies on the same side of
the crease's line, nearer the page's interior, so the nearest pixel of the region on that side is
read instead.
"""

from __future__ import annotations

import numpy as np

SEARCH_RADIUS_PX = 24  # farthest such a pixel is looked for (pixels of the region's grid)


def in_region(region: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Whether each integer pixel (``rows``, ``cols``, any shape) is on the grid of ``region``
    (h,w) bool and in it."""
    h, w = region.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = np.zeros(np.shape(rows), bool)
    hit[inside] = region[rows[inside], cols[inside]]
    return hit


def nearest_on_side(region: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    line_r: np.ndarray, line_c: np.ndarray, theta: np.ndarray,
                    side: np.ndarray, margin_px: float | np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point (``rows``, ``cols``; float, on the grid of ``region`` (h,w) bool), the
    nearest pixel of ``region`` at least ``margin_px`` (one, or each point's) on the ``side``
    (+1 or -1) of the line through (``line_r``, ``line_c``) whose normal points along ``theta``
    (rad; x = columns, y = rows), within SEARCH_RADIUS_PX. Returns its row, its column (int)
    and whether one was found (where not, the point's own pixel, clipped to the grid)."""
    h, w = region.shape
    dr, dc = np.mgrid[-SEARCH_RADIUS_PX:SEARCH_RADIUS_PX + 1,
                      -SEARCH_RADIUS_PX:SEARCH_RADIUS_PX + 1].reshape(2, -1)
    order = np.argsort(dr**2 + dc**2, kind="stable")
    dr, dc = dr[order], dc[order]
    base_r = np.clip(np.rint(rows).astype(np.int64), 0, h - 1)
    base_c = np.clip(np.rint(cols).astype(np.int64), 0, w - 1)
    out_r, out_c = base_r.copy(), base_c.copy()
    found = np.zeros(len(base_r), bool)
    margin = np.broadcast_to(np.asarray(margin_px, np.float64), base_r.shape)
    for start in range(0, len(base_r), 256):
        sl = slice(start, start + 256)
        cand_r = base_r[sl, None] + dr[None, :]
        cand_c = base_c[sl, None] + dc[None, :]
        ok = in_region(region, cand_r, cand_c)
        across = ((cand_c - line_c[sl, None]) * np.cos(theta[sl, None])
                  + (cand_r - line_r[sl, None]) * np.sin(theta[sl, None]))
        ok &= side[sl, None] * across >= margin[sl, None]
        pick = (np.arange(len(ok)), np.argmax(ok, axis=1))  # the nearest: offsets by distance
        hit = ok[pick]
        out_r[sl] = np.where(hit, cand_r[pick], out_r[sl])
        out_c[sl] = np.where(hit, cand_c[pick], out_c[sl])
        found[sl] = hit
    return out_r, out_c, found
