"""The flat ground-truth page: the content rendered on an axis-aligned grid of the flat page
(the paper's control image of Sec. 6.1, imaged before the page was distorted).

Pixel (c, r) has its centre at flat-page mm ``origin_mm + (c, r) * 25.4 / dpi`` with
``origin_mm`` = half a pixel, so the page's top-left corner is the top-left corner of pixel
(0, 0), matching the restored-image convention of processing.texture_map. Pixels reaching past
the page's right or bottom edge are blended with white (no surface).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from processing.texture_map import MM_PER_INCH
from sim.content import Checkerboard, Content

ROWS_PER_CHUNK = 128


@dataclass(frozen=True)
class FlatPage:
    """The flat page image (h, w, 3) float32 RGB at ``dpi``, and checkerboard truth if any."""

    image: np.ndarray
    dpi: float
    origin_mm: np.ndarray  # (2,) flat-page mm of the centre of pixel (0, 0)
    corners_mm: np.ndarray | None  # (n, 2) inner checkerboard corners, flat-page mm

    @property
    def mm_per_pixel(self) -> float:
        return MM_PER_INCH / self.dpi

    @property
    def corners_px(self) -> np.ndarray | None:
        """Inner checkerboard corners (n, 2) in this image's pixel coordinates (x, y)."""
        if self.corners_mm is None:
            return None
        return (self.corners_mm - self.origin_mm) / self.mm_per_pixel


def render_flat_page(content: Content, dpi: float, *, supersample: int = 2) -> FlatPage:
    """Render ``content`` flat at ``dpi``, box-filtered over each pixel (supersample^2 samples,
    each filtered over its own footprint)."""
    pitch = MM_PER_INCH / dpi
    cols = math.ceil(content.width / pitch - 1e-9)
    rows = math.ceil(content.height / pitch - 1e-9)
    origin = np.array([0.5 * pitch, 0.5 * pitch])
    offsets = ((np.arange(supersample) + 0.5) / supersample - 0.5) * pitch
    image = np.empty((rows, cols, 3), dtype=np.float32)
    xs = origin[0] + np.arange(cols) * pitch
    for start in range(0, rows, ROWS_PER_CHUNK):
        ys = origin[1] + np.arange(start, min(start + ROWS_PER_CHUNK, rows)) * pitch
        total = np.zeros((len(ys), cols, 3), dtype=np.float32)
        for oy in offsets:
            for ox in offsets:
                u, v = np.meshgrid(xs + ox, ys + oy)
                on_page = (u <= content.width) & (v <= content.height)
                albedo = content.albedo(u, v, pitch / supersample)
                total += np.where(on_page[..., None], albedo, 1.0)
        image[start:start + len(ys)] = total / supersample**2
    corners = content.corners_mm() if isinstance(content, Checkerboard) else None
    return FlatPage(image, float(dpi), origin, corners)
