"""Simulated bundles for the benchmarks, written once per run into a temporary folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tifffile

from sim.bundle import write_bundle
from sim.evaluation import (
    MM_PER_INCH,
    CornerAccuracy,
    corner_accuracy,
    find_checkerboard_corners,
    page_rotation_in_image,
)
from sim.scenes import make_scene

FULL_SIZE = (3072, 2048)


@dataclass(frozen=True)
class BenchBundle:
    """A bundle path with its ground truth loaded."""

    path: Path
    truth: dict

    @property
    def control(self) -> np.ndarray:
        return read_rgb(self.path / "ground_truth" / "control.png")

    @property
    def mask(self) -> np.ndarray:
        return cv2.imread(str(self.path / "ground_truth" / "mask.png"), cv2.IMREAD_GRAYSCALE) > 127

    @property
    def still_size(self) -> tuple[int, int]:
        width, height = self.truth["still"]["size"]
        return int(width), int(height)

    @property
    def native_mm_per_px(self) -> float:
        """Mean size of a still-camera pixel on the page, from page area over page pixels."""
        width, height = self.truth["page_size_mm"]
        return float(np.sqrt(width * height / self.mask.sum()))


def read_rgb(path: Path) -> np.ndarray:
    """An 8/16-bit PNG or TIFF as float RGB in [0, 1] (alpha dropped)."""
    if path.suffix in (".tif", ".tiff"):
        image = tifffile.imread(path)
    else:
        image = cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
    top = 65535.0 if image.dtype == np.uint16 else 255.0
    return image[:, :, :3].astype(np.float64) / top


def page_mask(restored: Path) -> np.ndarray:
    """The restored page's pixels: ``mask.png`` beside ``restored.tif`` (the station's output
    and bags), else the TIFF's alpha channel (another tool's RGBA master)."""
    mask = restored.with_name("mask.png")
    if mask.is_file():
        return cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE) > 127
    image = tifffile.imread(restored)
    if image.ndim != 3 or image.shape[2] != 4:
        raise ValueError(f"{restored}: no mask.png beside it and no alpha channel")
    return image[..., 3] > (np.iinfo(image.dtype).max // 2)


def tiff_dpi(path: Path) -> float:
    """XResolution of a TIFF in pixels per inch."""
    with tifffile.TiffFile(path) as tif:
        num, den = tif.pages[0].tags["XResolution"].value
        unit = int(tif.pages[0].tags["ResolutionUnit"].value)
    dpi = num / den
    return dpi * 2.54 if unit == 3 else dpi


def make_bundle(scene: str, folder: Path, size: tuple[int, int] = FULL_SIZE,
                **cloud_options: float) -> BenchBundle:
    """Render the scene's bundle into folder/scene."""
    path = write_bundle(scene, folder / scene, still_size=size, **cloud_options)
    truth = json.loads((path / "ground_truth" / "truth.json").read_text())
    return BenchBundle(path, truth)


@dataclass(frozen=True)
class CheckerResult:
    """Corners of a restored checkerboard bundle against the truth (paper Fig. 8)."""

    corners_found: int
    accuracy: CornerAccuracy | None  # None when the corners were not all found
    dpi: float
    native_px: float  # output pixels per native still-camera pixel

    @property
    def mean_native_px(self) -> float:
        return self.accuracy.mean_px / self.native_px if self.accuracy else float("nan")


def _expected_rotation(bundle: BenchBundle, restored: Path) -> float:
    """The rotation (radians) of a correct output against the page's axes: none for a page the
    restoration deskewed (its report's ``deskew_deg``), else the page's in the still image."""
    report = json.loads((restored.parent / "report.json").read_text(encoding="utf-8"))
    if report.get("deskew_deg", 0.0) != 0.0:
        return 0.0
    return page_rotation_in_image(make_scene(bundle.truth["scene"], bundle.still_size))


def restored_checker_accuracy(bundle: BenchBundle, restored: Path) -> CheckerResult:
    """Find the checkerboard corners in ``restored`` (restored.tif of ``bundle``) and measure
    them against the bundle's ground truth."""
    dpi = tiff_dpi(restored)
    gray = cv2.cvtColor((read_rgb(restored) * 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    checker = bundle.truth["checkerboard"]
    pattern = tuple(checker["inner_corners"])
    corners = find_checkerboard_corners(gray, pattern, checker["square_mm"] * dpi / MM_PER_INCH)
    native = bundle.native_mm_per_px * dpi / MM_PER_INCH
    if corners is None:
        return CheckerResult(0, None, dpi, native)
    true_mm = np.asarray(checker["corners_mm"])
    accuracy = corner_accuracy(corners, dpi, true_mm, true_mm * dpi / MM_PER_INCH,
                               _expected_rotation(bundle, restored))
    return CheckerResult(len(corners), accuracy, dpi, native)
