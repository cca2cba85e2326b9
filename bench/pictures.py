"""`python -m bench.pictures`: the before/after pictures of one simulated scene in docs/
(shown in docs/algorithm.md)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from bench.scene_bundles import make_bundle, read_rgb
from processing.pipeline import RestoreOptions
from station.restoration.restore_bundle import restore_bundle

SCENE = "map-folds"
DOCS = Path(__file__).resolve().parent.parent / "docs"
WIDTH = 640


def _save(name: str, rgb: np.ndarray) -> None:
    scale = WIDTH / rgb.shape[1]
    small = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    bgr = cv2.cvtColor((np.clip(small, 0, 1) * 255).round().astype(np.uint8), cv2.COLOR_RGB2BGR)
    cv2.imwrite(str(DOCS / f"{name}.png"), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main() -> None:
    DOCS.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        bundle = make_bundle(SCENE, Path(tmp))
        _save("input", read_rgb(bundle.path / "still.png"))
        _save("flat-truth", read_rgb(bundle.path / "ground_truth" / "flat.png"))
        out = Path(tmp) / "out"
        restore_bundle(bundle.path, out, RestoreOptions(), save_intermediates=True)
        _save("restored", read_rgb(out / "restored.tif"))
        edges = cv2.imread(str(out / "intermediates" / "illumination_edges.png"), 0) > 0
        edges = cv2.dilate(edges.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        overlay = read_rgb(bundle.path / "still.png") * 0.5
        overlay[edges] = (1.0, 0.1, 0.1)
        _save("illumination-edges", overlay)
        geometric = Path(tmp) / "geometric"
        restore_bundle(bundle.path, geometric, RestoreOptions(shading=False))
        _save("geometry-only", read_rgb(geometric / "restored.tif"))


if __name__ == "__main__":
    main()
