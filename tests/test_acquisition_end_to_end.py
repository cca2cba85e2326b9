"""Simulated sweep -> `station reconstruct` -> cloud -> `station process` -> restored page,
with the restoration's corner-error threshold (paper Secs. 3-4, Fig. 8)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bench.scene_bundles import BenchBundle, restored_checker_accuracy
from sim.bundle import write_bundle
from sim.scenes import make_scene
from sim.sweep import write_sweep
from station.cli import main
from station.formats.scan_bundle import read_rgb_image

SMALL = (768, 512)
STRIPES = 200  # 1.4 mm apart on the page


@pytest.fixture(scope="module")
def scanned(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A bundle of checker-folds whose cloud.ply is replaced by the reconstructed sweep."""
    scene = make_scene("checker-folds", SMALL)
    folder = tmp_path_factory.mktemp("acquisition")
    sweep = write_sweep(scene, folder / "sweep", stripes=STRIPES)
    bundle = write_bundle(scene, folder / "bundle")
    (bundle / "cloud.ply").unlink()
    assert main(["reconstruct", str(sweep), "-o", str(bundle / "cloud.ply"),
                 "--still", str(bundle / "still.png")]) == 0
    return sweep, bundle


def test_reconstructed_cloud_is_coloured_from_the_still_image(scanned) -> None:
    _, bundle = scanned
    cloud = trimesh.load(bundle / "cloud.ply", process=False)
    points = np.asarray(cloud.vertices)
    colours = np.asarray(cloud.visual.vertex_colors)[:, :3].astype(float)
    assert len(points) > STRIPES * 150
    still = read_rgb_image(bundle / "still.png").astype(float)
    scene = make_scene("checker-folds", SMALL)
    pixels = np.round(scene.still.project(points)).astype(int)
    expected = still[pixels[:, 1], pixels[:, 0]]
    # Bilinear against nearest sample: equal but for points on checker edges.
    assert np.median(np.abs(colours - expected).max(axis=1)) <= 2.0
    assert (colours.max(axis=1) > 150).mean() > 0.3 and (colours.max(axis=1) < 60).mean() > 0.2


def test_restored_page_from_the_sweep_meets_the_corner_error_threshold(scanned, tmp_path):
    _, bundle = scanned
    out = tmp_path / "out"
    assert main(["process", str(bundle), "-o", str(out), "--no-shading"]) == 0
    truth = json.loads((bundle / "ground_truth" / "truth.json").read_text())
    checker = restored_checker_accuracy(BenchBundle(bundle, truth), out / "restored.tif")
    assert checker.accuracy is not None
    assert checker.mean_native_px < 0.25
    assert checker.accuracy.scale_error < 0.005
    assert checker.accuracy.orientation_error_deg < 0.5
