"""From a simulated bundle through `station process` to restored.tif, against ground truth."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import tifffile

from bench.scene_bundles import (
    BenchBundle,
    page_mask,
    read_rgb,
    restored_checker_accuracy,
    tiff_dpi,
)
from sim.bundle import write_bundle
from sim.evaluation import (
    gain_fitted,
    psnr,
)
from station.cli import main

SMALL = (768, 512)


def _bundle(tmp_path_factory, scene):
    folder = tmp_path_factory.mktemp(scene)
    path = write_bundle(scene, folder / "bundle", still_size=SMALL)
    return BenchBundle(path, json.loads((path / "ground_truth" / "truth.json").read_text()))


@pytest.fixture(scope="module")
def checker_folds(tmp_path_factory):
    return _bundle(tmp_path_factory, "checker-folds")


@pytest.fixture(scope="module")
def map_folds(tmp_path_factory):
    return _bundle(tmp_path_factory, "map-folds")


def test_flattened_checkerboard_is_accurate_true_to_scale_and_upright(checker_folds, tmp_path):
    out = tmp_path / "out"
    assert main(["process", str(checker_folds.path), "-o", str(out), "--no-shading",
                 "--dpi", "400"]) == 0
    restored = out / "restored.tif"
    dpi = tiff_dpi(restored)
    assert dpi == pytest.approx(400.0)
    image = tifffile.imread(restored)
    assert image.shape[2] == 3 and image.dtype == np.uint8  # RGB: the page's pixels in mask.png
    page = page_mask(restored)
    assert page.shape == image.shape[:2] and 0.5 < page.mean() < 1.0
    assert (image[~page] == 255).all()  # no surface: white
    checker = restored_checker_accuracy(checker_folds, restored)
    assert checker.accuracy is not None
    assert checker.mean_native_px < 0.25
    assert checker.accuracy.scale_error < 0.005
    assert checker.accuracy.orientation_error_deg < 0.5
    # the native sampling, against the ground truth's own (the size of a still pixel on the
    # page): a 768x512 still gives about 55 ppi, and the 400 ppi TIFF says it is interpolated
    report = json.loads((out / "report.json").read_text())
    assert report["native_ppi"]["median"] == pytest.approx(400.0 / checker.native_px, rel=0.1)
    assert report["native_ppi"]["min"] <= report["native_ppi"]["median"] <= report[
        "native_ppi"]["max"]
    with tifffile.TiffFile(restored) as tif:
        description = tif.pages[0].tags["ImageDescription"].value
    assert f"Interpolated: written at 400 ppi from a native {report['native_ppi']['median']:g}" \
        in description


def test_by_default_the_page_is_written_at_the_stills_native_sampling(checker_folds, tmp_path):
    out = tmp_path / "out"
    assert main(["process", str(checker_folds.path), "-o", str(out), "--no-shading"]) == 0
    report = json.loads((out / "report.json").read_text())
    native = report["native_ppi"]["median"]
    assert report["output_ppi"] == round(native)
    assert tiff_dpi(out / "restored.tif") == pytest.approx(round(native))
    assert abs(report["interpolation_factor"] - 1.0) < 0.02
    with tifffile.TiffFile(out / "restored.tif") as tif:
        description = tif.pages[0].tags["ImageDescription"].value
    assert "Interpolated" not in description
    assert "texture-mapped at the still's native sampling" in description


def test_shading_correction_gains_psnr_on_a_folded_map(map_folds, tmp_path):
    out = tmp_path / "out"
    assert main(["process", str(map_folds.path), "-o", str(out), "--no-flatten",
                 "--save-intermediates"]) == 0
    control, mask = map_folds.control, map_folds.mask
    before = read_rgb(map_folds.path / "still.png")
    after = read_rgb(out / "restored.tif")
    assert after.shape == before.shape
    outside = cv2.dilate(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) == 0  # off the page
    np.testing.assert_allclose(after[outside], before[outside], atol=1 / 255)
    gain = (psnr(gain_fitted(after, control, mask), control, mask)
            - psnr(gain_fitted(before, control, mask), control, mask))
    assert gain > 3.0
    edges = cv2.imread(str(out / "intermediates" / "illumination_edges.png"), 0)
    assert edges is not None and (edges > 0).any()


def test_bad_input_is_one_line_and_leaves_no_output(checker_folds, tmp_path, capsys):
    broken = tmp_path / "broken"
    subprocess.run(["cp", "-r", str(checker_folds.path), str(broken)], check=True)
    (broken / "scan.json").write_text('{"format": "scanstation-scan/0"}')
    out = tmp_path / "out"
    assert main(["process", str(broken), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "scan.json" in err and "format" in err
    assert not out.exists()


@pytest.mark.system
def test_installed_entry_point_reports_errors_without_traceback(tmp_path):
    missing = tmp_path / "nothing-here"
    result = subprocess.run([sys.executable, "-m", "station.cli", "process", str(missing),
                             "-o", str(tmp_path / "out")], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip() == f"station: {missing}: not a directory"
