"""Simulated bundles for the benchmarks, written once per run into a temporary folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tifffile

from sim.bundle import write_bundle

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
