"""Printed page content: albedo(u, v) -> RGB in [0, 1] on the flat page (the reflectance R of
paper Sec. 5, Eq. 4).

``albedo(u, v, footprint)`` samples the content at flat-page points (mm). ``footprint`` is the
side (mm) of the square area each sample stands for; content filters itself over that area so a
renderer that averages a few samples per pixel gets an antialiased image. The checkerboard does
this exactly (analytic box filter, per-sample footprints); raster content (map art, photo) is
defined as the bilinear interpolant of a texture and filters by choosing the texture pyramid
level no coarser than the typical (median) footprint.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from sim.sheets import PAGE_HEIGHT_MM, PAGE_WIDTH_MM

PAPER = (0.93, 0.92, 0.88)
MIN_FOOTPRINT_MM = 1e-6  # a box this small is a point sample
INK = (0.07, 0.07, 0.08)


class Content(ABC):
    """What is printed on a page of ``width`` x ``height`` mm."""

    width: float
    height: float

    @abstractmethod
    def albedo(self, u: np.ndarray, v: np.ndarray,
               footprint: float | np.ndarray = 0.0) -> np.ndarray:
        """RGB albedo (*S, 3) float32 at flat-page points (u, v) (*S,), filtered over footprint
        (mm, a scalar or an array broadcastable to u)."""


def _triangle(t: np.ndarray, q: float) -> np.ndarray:
    """Antiderivative of the square wave that is +1 on [0, q) and -1 on [q, 2q)."""
    period = 2.0 * q
    return q - np.abs(t - period * np.floor(t / period) - q)


@dataclass(frozen=True)
class Checkerboard(Content):
    """A centred board of ``squares`` (columns, rows) squares of ``square`` mm, white margin.

    The four corner squares are dark (odd counts). The default 13 x 9 board of 20 mm squares
    has 12 x 8 = 96 inner corners, as in the paper's Fig. 8 evaluation (Sec. 6.1).
    """

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    squares: tuple[int, int] = (13, 9)
    square: float = 20.0
    paper: tuple[float, float, float] = PAPER
    ink: tuple[float, float, float] = INK

    @property
    def origin(self) -> tuple[float, float]:
        """Flat-page position (mm) of the board's top-left corner."""
        return (0.5 * (self.width - self.squares[0] * self.square),
                0.5 * (self.height - self.squares[1] * self.square))

    @property
    def inner_corners(self) -> tuple[int, int]:
        """Inner-corner pattern size (columns, rows), as cv2.findChessboardCorners expects."""
        return self.squares[0] - 1, self.squares[1] - 1

    def corners_mm(self) -> np.ndarray:
        """Inner corners (n, 2) in flat-page mm, row by row (v), each row along increasing u."""
        nx, ny = self.inner_corners
        i, j = np.meshgrid(np.arange(1, nx + 1), np.arange(1, ny + 1))
        x0, y0 = self.origin
        return np.column_stack([x0 + i.ravel() * self.square, y0 + j.ravel() * self.square])

    def _axis(self, x: np.ndarray, start: float, count: int, footprint):
        """Board indicator and signed square wave along one axis, box-filtered over footprint."""
        q = self.square
        end = start + count * q
        width = np.maximum(footprint, MIN_FOOTPRINT_MM)
        lo = np.minimum(np.maximum(x - 0.5 * width, start), end) - start
        hi = np.minimum(np.maximum(x + 0.5 * width, start), end) - start
        inside = (hi - lo) / width
        wave = (_triangle(hi, q) - _triangle(lo, q)) / width
        return inside, wave

    def albedo(self, u, v, footprint=0.0):
        x0, y0 = self.origin
        in_u, wave_u = self._axis(np.asarray(u, dtype=np.float64), x0, self.squares[0], footprint)
        in_v, wave_v = self._axis(np.asarray(v, dtype=np.float64), y0, self.squares[1], footprint)
        dark = (0.5 * (in_u * in_v + wave_u * wave_v)).astype(np.float32)
        paper = np.asarray(self.paper, dtype=np.float32)
        ink = np.asarray(self.ink, dtype=np.float32)
        return paper + dark[..., None] * (ink - paper)


PYRAMID_LEVELS = 5


class TextureContent(Content):
    """Content defined by a texture of ``px_per_mm`` texels per mm; texel (i, j) has its centre
    at ((j + 0.5) / px_per_mm, (i + 0.5) / px_per_mm) mm. Albedo is its bilinear interpolant."""

    px_per_mm: float

    @abstractmethod
    def _draw(self, rows: int, cols: int) -> np.ndarray:
        """The texture, (rows, cols, 3) float32 RGB in [0, 1]."""

    @cached_property
    def pyramid(self) -> list[np.ndarray]:
        """Texture pyramid: level k averages 2^k x 2^k texels of level 0."""
        block = 2 ** (PYRAMID_LEVELS - 1)
        rows = block * math.ceil(self.height * self.px_per_mm / block)
        cols = block * math.ceil(self.width * self.px_per_mm / block)
        levels = [np.ascontiguousarray(self._draw(rows, cols), dtype=np.float32)]
        for _ in range(1, PYRAMID_LEVELS):
            prev = levels[-1]
            size = (prev.shape[1] // 2, prev.shape[0] // 2)
            levels.append(cv2.resize(prev, size, interpolation=cv2.INTER_AREA))
        return levels

    def albedo(self, u, v, footprint=0.0):
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        level = 0
        typical = float(np.median(footprint))
        if typical > 0.0:
            level = int(np.clip(math.floor(math.log2(typical * self.px_per_mm)), 0,
                                PYRAMID_LEVELS - 1))
        texture = self.pyramid[level]
        scale = self.px_per_mm / 2**level
        flat_u, flat_v = u.ravel(), v.ravel()
        width = 4096
        padded = width * max(1, math.ceil(flat_u.size / width))
        map_x = np.zeros(padded, dtype=np.float32)
        map_y = np.zeros(padded, dtype=np.float32)
        map_x[: flat_u.size] = flat_u * scale - 0.5
        map_y[: flat_v.size] = flat_v * scale - 0.5
        sampled = cv2.remap(texture, map_x.reshape(-1, width), map_y.reshape(-1, width),
                            cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return sampled.reshape(-1, 3)[: flat_u.size].reshape(*u.shape, 3)


def _to_texel(points_mm: np.ndarray, px_per_mm: float) -> np.ndarray:
    """Flat-page mm to cv2 drawing coordinates with 4 fractional bits (shift=4)."""
    return np.round((np.asarray(points_mm) * px_per_mm - 0.5) * 16.0).astype(np.int32)


def _blob(rng: np.random.Generator, centre: np.ndarray, radius: float, n: int = 90) -> np.ndarray:
    """Closed smooth random outline (n, 2) mm around centre, mean radius ``radius``."""
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = np.ones(n)
    for k in range(2, 7):
        r += rng.uniform(-0.35, 0.35) / k * np.cos(k * angle + rng.uniform(0.0, 2.0 * np.pi))
    return centre + radius * r[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])


def _meander(rng: np.random.Generator, start: np.ndarray, length: float) -> np.ndarray:
    """Smooth random open curve (n, 2) mm of about ``length`` mm from start."""
    s = np.linspace(0.0, length, 160)
    heading = rng.uniform(0.0, 2.0 * np.pi)
    for k in (1, 2, 3):
        heading = heading + rng.uniform(-0.9, 0.9) / k * np.sin(
            2.0 * np.pi * k * s / length + rng.uniform(0.0, 2.0 * np.pi))
    steps = np.column_stack([np.cos(heading), np.sin(heading)]) * (s[1] - s[0])
    return start + np.vstack([[0.0, 0.0], np.cumsum(steps[1:], axis=0)])


def _word(rng: np.random.Generator) -> str:
    letters = "ABCDEFGHIKLMNOPRSTUVWZ"
    return "".join(rng.choice(list(letters), size=int(rng.integers(3, 9))))


@dataclass(frozen=True)
class MapArt(TextureContent):
    """Colour map-like art: coloured regions with outlines, lakes, rivers, roads, towns, text
    labels, a graticule and a frame, drawn procedurally from ``seed``."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    seed: int = 1
    px_per_mm: float = 12.0
    margin: float = 9.0

    def _draw(self, rows, cols):
        rng = np.random.default_rng(self.seed)
        ppm = self.px_per_mm
        image = np.empty((rows, cols, 3), dtype=np.uint8)
        image[:] = np.round(np.asarray(PAPER) * 255).astype(np.uint8)
        lo = np.array([self.margin, self.margin])
        hi = np.array([self.width - self.margin, self.height - self.margin])
        aa = cv2.LINE_AA

        def thick(mm: float) -> int:
            return max(1, round(mm * ppm))

        def poly(points, colour, width_mm=None, closed=False):
            pts = [_to_texel(points, ppm)]
            if width_mm is None:
                cv2.fillPoly(image, pts, colour, aa, shift=4)
            else:
                cv2.polylines(image, pts, closed, colour, thick(width_mm), aa, shift=4)

        corners = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])
        poly(corners, (172, 205, 228))
        land = [(200, 222, 170), (236, 224, 160), (226, 190, 170), (190, 214, 196),
                (232, 208, 214), (214, 226, 150)]
        centres = lo + rng.uniform(0.1, 0.9, size=(8, 2)) * (hi - lo)
        for k, c in enumerate(centres):
            outline = np.clip(_blob(rng, c, rng.uniform(28.0, 62.0)), lo, hi)
            poly(outline, land[k % len(land)])
            poly(outline, (96, 96, 104), 0.35, closed=True)
        for c in lo + rng.uniform(0.15, 0.85, size=(4, 2)) * (hi - lo):
            poly(np.clip(_blob(rng, c, rng.uniform(5.0, 11.0)), lo, hi), (120, 170, 215))
        for _ in range(5):
            start = lo + rng.uniform(0.1, 0.9, size=2) * (hi - lo)
            poly(np.clip(_meander(rng, start, rng.uniform(60.0, 150.0)), lo, hi),
                 (70, 120, 200), 0.5)
        towns = lo + rng.uniform(0.08, 0.92, size=(14, 2)) * (hi - lo)
        for a, b in rng.choice(len(towns), size=(9, 2)):
            path = np.linspace(towns[a], towns[b], 12)
            path[1:-1] += rng.normal(0.0, 3.0, size=(10, 2))
            poly(path, (200, 40, 40), 0.8)
            poly(path, (250, 236, 200), 0.3)
        for x in np.arange(lo[0] + 40.0, hi[0], 40.0):
            poly(np.array([[x, lo[1]], [x, hi[1]]]), (110, 110, 130), 0.15)
        for y in np.arange(lo[1] + 40.0, hi[1], 40.0):
            poly(np.array([[lo[0], y], [hi[0], y]]), (110, 110, 130), 0.15)
        font = cv2.FONT_HERSHEY_SIMPLEX
        for town in towns:
            cv2.circle(image, tuple(_to_texel(town, ppm)), round(1.1 * ppm * 16), (30, 30, 30),
                       -1, aa, shift=4)
            size_mm = rng.uniform(2.0, 3.6)
            scale = size_mm * ppm / 22.0
            origin = np.round((town + np.array([2.0, -1.5])) * ppm).astype(int)
            cv2.putText(image, _word(rng), tuple(int(c) for c in origin), font, scale,
                        (25, 25, 35), max(1, round(0.12 * size_mm * ppm)), aa)
        title_origin = np.round((lo + np.array([6.0, hi[1] - lo[1] - 5.0])) * ppm).astype(int)
        cv2.putText(image, _word(rng) + " " + _word(rng), tuple(int(c) for c in title_origin),
                    cv2.FONT_HERSHEY_DUPLEX, 6.0 * ppm / 22.0, (20, 20, 60), thick(0.6), aa)
        poly(corners, (20, 20, 20), 0.8, closed=True)
        outset = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
        poly(corners + outset, (20, 20, 20), 0.25, closed=True)
        return image.astype(np.float32) / 255.0


def _value_noise(rng: np.random.Generator, rows: int, cols: int, cell_px: float) -> np.ndarray:
    """Smooth random field (rows, cols) of unit-order amplitude with feature size cell_px."""
    grid = rng.normal(size=(max(2, math.ceil(rows / cell_px) + 1),
                            max(2, math.ceil(cols / cell_px) + 1))).astype(np.float32)
    return cv2.resize(grid, (cols, rows), interpolation=cv2.INTER_CUBIC)


@dataclass(frozen=True)
class PhotoArt(TextureContent):
    """Photo-like content: smooth colour gradients, multi-octave noise texture, soft-edged
    objects and patches of sinusoidal gratings inside a white margin, drawn from ``seed``."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    seed: int = 2
    px_per_mm: float = 8.0
    margin: float = 8.0

    def _draw(self, rows, cols):
        rng = np.random.default_rng(self.seed)
        ppm = self.px_per_mm
        corner = rng.uniform(0.2, 0.8, size=(2, 2, 3)).astype(np.float32)
        image = cv2.resize(corner, (cols, rows), interpolation=cv2.INTER_LINEAR)
        for cell_mm in (60.0, 30.0, 15.0, 7.5, 3.75, 1.9):
            amplitude = 0.13 * (cell_mm / 60.0) ** 0.6
            luminance = _value_noise(rng, rows, cols, cell_mm * ppm)
            tint = rng.uniform(0.7, 1.3, size=3).astype(np.float32)
            image += (amplitude * luminance)[..., None] * tint
        for _ in range(9):
            centre = np.array([rng.uniform(0.1, 0.9) * cols, rng.uniform(0.1, 0.9) * rows])
            axes = np.array([rng.uniform(8.0, 45.0), rng.uniform(8.0, 35.0)]) * ppm
            angle = rng.uniform(0.0, 180.0)
            sigma = rng.uniform(0.15, 1.5) * ppm
            strength = rng.uniform(0.5, 0.85)
            colour = rng.uniform(0.05, 0.95, size=3).astype(np.float32)
            reach = axes.max() + 4.0 * sigma
            c0, r0 = np.maximum(np.floor(centre - reach).astype(int), 0)
            c1, r1 = np.minimum(np.ceil(centre + reach).astype(int), [cols, rows])
            mask = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
            cv2.ellipse(mask, tuple(int(c) for c in np.round((centre - [c0, r0]) * 16)),
                        tuple(int(a) for a in np.round(axes * 16)), angle, 0, 360, 255, -1,
                        cv2.LINE_AA, shift=4)
            alpha = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), sigma) * strength
            patch = image[r0:r1, c0:c1]
            patch += alpha[..., None] * (colour - patch)
        xs = (np.arange(cols, dtype=np.float32) + 0.5) / ppm
        ys = (np.arange(rows, dtype=np.float32) + 0.5) / ppm
        for _ in range(3):
            period = rng.uniform(2.0, 8.0)
            angle = rng.uniform(0.0, np.pi)
            phase = (xs[None, :] * (math.cos(angle) / period)
                     + ys[:, None] * (math.sin(angle) / period))
            envelope = np.clip(_value_noise(rng, rows, cols, 70.0 * ppm) - 0.4, 0.0, 1.0)
            colour = rng.uniform(-1.0, 1.0, size=3).astype(np.float32)
            image += (0.08 * envelope * np.sin(np.float32(2.0 * np.pi) * phase))[..., None] * colour
        image = np.clip(image, 0.02, 0.98)
        inside_u = (xs >= self.margin) & (xs <= self.width - self.margin)
        inside_v = (ys >= self.margin) & (ys <= self.height - self.margin)
        image[~(inside_v[:, None] & inside_u[None, :])] = PAPER
        return image


@dataclass(frozen=True)
class CoverArt(TextureContent):
    """A book cover, full bleed: yellow paper above ``split`` (a share of the height) with a
    dark title band, and below it a large black-and-white photograph whose deep shadows and
    burnt-in highlights fill whole regions (content a lighting model can take for shadow)."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    seed: int = 11
    px_per_mm: float = 8.0
    split: float = 0.45

    def _draw(self, rows, cols):
        rng = np.random.default_rng(self.seed)
        ppm = self.px_per_mm
        image = np.empty((rows, cols, 3), np.float32)
        image[:] = (0.95, 0.82, 0.30)
        top = round(self.split * rows)
        band = slice(int(0.15 * top), int(0.30 * top))
        words = np.clip(_value_noise(rng, band.stop - band.start, cols, 3.0 * ppm), -1, 1)
        image[band][words > 0.2] = (0.12, 0.10, 0.08)
        luminance = np.zeros((rows - top, cols), np.float32)
        for cell_mm in (80.0, 40.0, 20.0, 10.0, 5.0, 2.5):
            luminance += (cell_mm / 80.0) ** 0.5 * _value_noise(rng, rows - top, cols,
                                                                cell_mm * ppm)
        luminance = 1.0 / (1.0 + np.exp(-2.2 * luminance / luminance.std()))  # deep and burnt
        image[top:] = (0.03 + 0.95 * luminance)[..., None]
        return image



@dataclass(frozen=True)
class LedgerArt(TextureContent):
    """A handwritten ledger: tinted paper with foxing and brown stains, dense small printed
    text (1.8 mm letters on 4 mm lines), handwriting in blue-black ink and ruled line art,
    drawn from ``seed`` (content with fine dark detail on a paper that is not white)."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    seed: int = 21
    px_per_mm: float = 12.0
    margin: float = 14.0

    def _draw(self, rows, cols):
        rng = np.random.default_rng(self.seed)
        ppm = self.px_per_mm
        tint = np.array([0.90, 0.84, 0.70], np.float32)
        foxing = 0.035 * _value_noise(rng, rows, cols, 25.0 * ppm)
        image = np.clip(tint + foxing[..., None], 0.0, 1.0).astype(np.float32)
        for _ in range(4):  # tea stains: soft brown blobs
            mask = np.zeros((rows, cols), np.uint8)
            centre = np.array([rng.uniform(0.1, 0.9) * self.width,
                               rng.uniform(0.1, 0.9) * self.height])
            cv2.fillPoly(mask, [_to_texel(_blob(rng, centre, rng.uniform(12.0, 30.0)), ppm)],
                         255, cv2.LINE_AA, shift=4)
            alpha = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), 1.5 * ppm) * 0.3
            image += alpha[..., None] * (np.array([0.62, 0.46, 0.26], np.float32) - image)
        canvas = np.round(np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)
        aa = cv2.LINE_AA
        font = cv2.FONT_HERSHEY_SIMPLEX
        lo, hi = self.margin, np.array([self.width, self.height]) - self.margin
        for y in np.arange(lo + 4.0, 0.55 * self.height, 4.0):  # printed text, dense
            x = lo
            while x < hi[0] - 12.0:
                word = _word(rng).lower()
                origin = (round(x * ppm), round(y * ppm))
                cv2.putText(canvas, word, origin, font, 1.8 * ppm / 22.0, (32, 26, 20),
                            max(1, round(0.18 * ppm)), aa)
                x += 1.25 * len(word) + 2.0
        for y in np.arange(0.6 * self.height, hi[1], 7.0):  # ruled lines and handwriting
            cv2.line(canvas, (round(lo * ppm), round(y * ppm)), (round(hi[0] * ppm),
                     round(y * ppm)), (150, 120, 120), max(1, round(0.15 * ppm)), aa)
            start = np.array([lo + rng.uniform(0.0, 20.0), y - 2.0])
            stroke = _meander(rng, start, rng.uniform(60.0, 200.0))
            stroke[:, 1] = y - 2.0 + 1.5 * np.sin(stroke[:, 0] * 2.1)  # a line of script
            stroke = stroke[stroke[:, 0] < hi[0]]
            cv2.polylines(canvas, [_to_texel(stroke, ppm)], False, (26, 38, 90),
                          max(1, round(0.35 * ppm)), aa, shift=4)
        for _ in range(3):  # line art: ruled boxes and circles
            c = np.array([rng.uniform(0.2, 0.8) * self.width, rng.uniform(0.6, 0.85) * self.height])
            cv2.circle(canvas, tuple(int(v) for v in _to_texel(c, ppm)),
                       round(rng.uniform(6.0, 14.0) * ppm * 16), (60, 50, 45),
                       max(1, round(0.2 * ppm)), aa, shift=4)
        return canvas.astype(np.float32) / 255.0


@dataclass(frozen=True)
class PosterArt(TextureContent):
    """A poster that is mostly one dark colour: full-bleed navy, a high-contrast halftone
    photograph (white dots on black on a 1.2 mm screen at 45 degrees) filling the right part,
    and a pale title, drawn from ``seed``."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    seed: int = 31
    px_per_mm: float = 10.0
    photo_from: float = 0.6  # share of the width where the photograph starts
    screen_mm: float = 1.2

    def _draw(self, rows, cols):
        rng = np.random.default_rng(self.seed)
        ppm = self.px_per_mm
        image = np.empty((rows, cols, 3), np.float32)
        image[:] = (0.06, 0.07, 0.15)
        start = round(self.photo_from * cols)
        tone = np.zeros((rows, cols - start), np.float32)
        for cell_mm in (60.0, 25.0, 10.0):
            tone += (cell_mm / 60.0) ** 0.5 * _value_noise(rng, rows, cols - start, cell_mm * ppm)
        tone = 1.0 / (1.0 + np.exp(-2.5 * tone / tone.std()))  # deep blacks, bright whites
        ys, xs = np.mgrid[0:rows, 0:cols - start].astype(np.float32) / ppm
        a = np.float32(np.pi / 4)
        su = (xs * np.cos(a) + ys * np.sin(a)) / self.screen_mm
        sv = (-xs * np.sin(a) + ys * np.cos(a)) / self.screen_mm
        distance = np.hypot(su - np.round(su), sv - np.round(sv))  # to the screen's dots
        dot = np.clip((np.sqrt(tone / np.pi) - distance) * self.screen_mm * ppm + 0.5, 0, 1)
        image[:, start:] = (0.03 + 0.92 * dot)[..., None]
        canvas = np.round(image * 255).astype(np.uint8)
        cv2.putText(canvas, _word(rng), (round(0.05 * cols), round(0.25 * rows)),
                    cv2.FONT_HERSHEY_DUPLEX, 14.0 * ppm / 22.0, (235, 225, 170),
                    max(1, round(1.6 * ppm)), cv2.LINE_AA)
        return canvas.astype(np.float32) / 255.0


@dataclass(frozen=True)
class ColourChartArt(TextureContent):
    """A 24-patch colour chart card (processing.colour_chart): the patches' reference colours,
    sRGB-encoded, on a black card of the page's size."""

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    px_per_mm: float = 4.0

    def _draw(self, rows, cols):
        from processing.colour_chart import (
            CARD_BLACK,
            PATCH_MM,
            patch_centres_mm,
            reference_linear_srgb,
            srgb_encode,
        )

        image = np.full((rows, cols, 3), CARD_BLACK, np.float32)
        colours = srgb_encode(reference_linear_srgb())
        half = PATCH_MM / 2 * self.px_per_mm
        for (x, y), colour in zip(patch_centres_mm() * self.px_per_mm, colours, strict=True):
            image[round(y - half):round(y + half), round(x - half):round(x + half)] = colour
        return image
