"""The restored page at full resolution in tiles, as a Deep Zoom image (DZI) for the page's
zoomable viewer (OpenSeadragon).

A DZI of a W x H image has levels 0..L with L = ceil(log2(max(W, H))); level k is the image
scaled by 2^(k - L) (each side rounded up), cut into tiles of ``TILE`` pixels with ``OVERLAP``
pixels shared with each neighbour. Tiles are 8-bit sRGB JPEG for the screen (a master in Adobe
RGB or eciRGB v2, as its embedded profile says, is converted tile by tile); the master itself
is not changed.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tifffile

from processing.icc_profile import space_of_profile, to_srgb

TILE = 256
OVERLAP = 1
JPEG_QUALITY = 88
CACHED_PAGES = 2


def max_level(width: int, height: int) -> int:
    """The deepest level of a ``width`` x ``height`` image (its full size)."""
    return max(0, math.ceil(math.log2(max(width, height, 1))))


def level_size(width: int, height: int, level: int) -> tuple[int, int]:
    """(width, height) of ``level``."""
    scale = 2.0 ** (level - max_level(width, height))
    return max(1, math.ceil(width * scale)), max(1, math.ceil(height * scale))


def tile_box(width: int, height: int, level: int, col: int, row: int
             ) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) of tile (col, row) of ``level`` in that level's pixels, overlap
    included; None for a tile outside the level."""
    if not 0 <= level <= max_level(width, height) or col < 0 or row < 0:
        return None
    lw, lh = level_size(width, height, level)
    x, y = col * TILE, row * TILE
    if x >= lw or y >= lh:
        return None
    return (max(0, x - OVERLAP), max(0, y - OVERLAP), min(lw, x + TILE + OVERLAP),
            min(lh, y + TILE + OVERLAP))


def dzi_descriptor(width: int, height: int) -> str:
    """The DZI XML of a ``width`` x ``height`` image with JPEG tiles."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<Image xmlns="http://schemas.microsoft.com/deepzoom/2008" Format="jpg" '
            f'Overlap="{OVERLAP}" TileSize="{TILE}"><Size Width="{width}" Height="{height}"/>'
            "</Image>\n")


def display_rgb8(image: np.ndarray) -> np.ndarray:
    """The master's pixels as 8-bit RGB (16-bit scaled, alpha dropped), in its own space."""
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    image = image[..., :3]
    if image.dtype == np.uint16:
        return (image >> 8).astype(np.uint8)
    return image.astype(np.uint8)


def screen_tile(part: np.ndarray, space: str) -> np.ndarray:
    """An 8-bit tile of a master in ``space`` as 8-bit sRGB."""
    if space == "sRGB":
        return part
    converted = to_srgb(part.astype(np.float32) / 255.0, space)
    return np.round(converted * 255.0).astype(np.uint8)


@dataclass
class _Pyramid:
    levels: dict[int, np.ndarray]
    width: int
    height: int
    space: str  # the master's colour space (processing.icc_profile.SPACES)

    def level(self, level: int) -> np.ndarray:
        if level not in self.levels:
            full = self.levels[max_level(self.width, self.height)]
            size = level_size(self.width, self.height, level)
            self.levels[level] = cv2.resize(full, size, interpolation=cv2.INTER_AREA)
        return self.levels[level]


class PageTiles:
    """Tiles of the few pages looked at last, each page read once."""

    def __init__(self) -> None:
        self._pages: OrderedDict[Path, _Pyramid] = OrderedDict()
        self._lock = threading.Lock()
        self._loading = threading.Lock()  # a master is read once, however many tiles ask

    def _pyramid(self, master: Path) -> _Pyramid:
        with self._loading:
            return self._cached(master) or self._load(master)

    def _cached(self, master: Path) -> _Pyramid | None:
        with self._lock:
            if master in self._pages:
                self._pages.move_to_end(master)
                return self._pages[master]
        return None

    def _load(self, master: Path) -> _Pyramid:
        with tifffile.TiffFile(master) as tiff:
            page = tiff.pages[0]
            full = display_rgb8(page.asarray())
            profile = page.tags.get(34675)  # InterColorProfile
            space = space_of_profile(profile.value if profile is not None else None)
        height, width = full.shape[:2]
        pyramid = _Pyramid({max_level(width, height): full}, width, height, space)
        with self._lock:
            self._pages[master] = pyramid
            while len(self._pages) > CACHED_PAGES:
                self._pages.popitem(last=False)
        return pyramid

    def size(self, master: Path) -> tuple[int, int]:
        pyramid = self._pyramid(master)
        return pyramid.width, pyramid.height

    def tile(self, master: Path, level: int, col: int, row: int) -> bytes | None:
        """Tile (col, row) of ``level`` as JPEG, None when there is no such tile."""
        pyramid = self._pyramid(master)
        box = tile_box(pyramid.width, pyramid.height, level, col, row)
        if box is None:
            return None
        x0, y0, x1, y1 = box
        with self._lock:
            part = pyramid.level(level)[y0:y1, x0:x1]
        part = screen_tile(part, pyramid.space)
        ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(part, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        return encoded.tobytes() if ok else None
