"""Scan bundle writer: contract files and ground truth parse, with the right formats."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

import sim.bundle
from sim.bundle import write_bundle
from sim.render import render_still
from sim.scenes import make_scene
from sim.sensor_noise import with_sensor_noise
from station.formats.scan_bundle import load_bundle

SMALL = (384, 256)
FAST = {"still_size": SMALL, "flat_dpi": 50.0, "spacing": 2.0}


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    return write_bundle("checker-folds", tmp_path_factory.mktemp("b") / "scan", seed=3, **FAST)


def _read(path: Path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


def test_contract_files(bundle: Path) -> None:
    scan = json.loads((bundle / "scan.json").read_text())
    assert scan["format"] == "scanstation-scan/1"
    assert isinstance(scan["scan_id"], str) and isinstance(scan["title"], str)
    assert datetime.fromisoformat(scan["created"]).tzinfo is not None
    calibration = json.loads((bundle / "calibration.json").read_text())
    assert calibration["format"] == "scanstation-calibration/1"
    still = calibration["cameras"]["still"]
    scene = make_scene("checker-folds", SMALL)
    np.testing.assert_allclose(still["K"], scene.still.K)
    np.testing.assert_allclose(still["R"], scene.still.R)
    np.testing.assert_allclose(still["t"], scene.still.t)
    assert len(still["dist"]) == 5 and still["size"] == list(SMALL)
    image = _read(bundle / "still.png")
    assert image.dtype == np.uint8 and image.shape == (256, 384, 3)
    expected = np.round(with_sensor_noise(render_still(scene).shaded, seed=3) * 255)
    assert np.abs(image[..., ::-1].astype(float) - expected).max() <= 1.0  # BGR on disk
    loaded = load_bundle(bundle)
    assert loaded.still.shape == (256, 384, 3) and loaded.faces is None


def test_cloud_ply_is_binary_little_endian_float_xyz(bundle: Path) -> None:
    raw = (bundle / "cloud.ply").read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    assert header[3:6] == ["property float x", "property float y", "property float z"]
    count = int(header[2].split()[-1])
    points = np.frombuffer(raw[end:], dtype="<f4").reshape(-1, 3)
    assert len(points) == count == int(280 // 2.0) * int(200 // 2.0)
    np.testing.assert_allclose(np.asarray(trimesh.load(bundle / "cloud.ply").vertices), points)
    truth = json.loads((bundle / "ground_truth" / "truth.json").read_text())
    assert truth["cloud"]["points"] == count
    assert truth["cloud"]["noise_sigma_mm"] == 0.05 and truth["cloud"]["seed"] == 3


def test_ground_truth_folder(bundle: Path) -> None:
    truth = json.loads((bundle / "ground_truth" / "truth.json").read_text())
    assert truth["format"] == "scanstation-sim-truth/1"
    assert truth["scene"] == "checker-folds" and truth["page_size_mm"] == [280.0, 200.0]
    assert truth["developable"] is True and truth["sheet"]["type"] == "FoldedSheet"
    checker = truth["checkerboard"]
    assert checker["square_mm"] == 20.0 and checker["inner_corners"] == [12, 8]
    assert np.asarray(checker["corners_mm"]).shape == (96, 2)
    flat = _read(bundle / truth["flat"]["file"])
    assert truth["flat"]["dpi"] == 50.0 and flat.shape[1::-1] == tuple(truth["flat"]["size"])
    pitch = 25.4 / truth["flat"]["dpi"]
    corners_px = (np.asarray(checker["corners_mm"]) - truth["flat"]["origin_mm"]) / pitch
    np.testing.assert_allclose(checker["corners_flat_px"], corners_px)
    assert _read(bundle / truth["still"]["control"]).shape == (256, 384, 3)
    mask = _read(bundle / truth["still"]["mask"])
    assert mask.shape == (256, 384) and set(np.unique(mask)) == {0, 255}


def test_existing_bundle_is_kept_unless_overwritten(tmp_path: Path) -> None:
    out = write_bundle("checker-curl", tmp_path / "scan", **FAST)
    with pytest.raises(FileExistsError):
        write_bundle("checker-curl", out, **FAST)
    write_bundle("checker-curl", out, overwrite=True, sixteen_bit=True, **FAST)
    assert _read(out / "still.png").dtype == np.uint16
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scan"]


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(path, points):
        raise OSError("disk full")

    monkeypatch.setattr(sim.bundle, "write_ply_points", broken)
    with pytest.raises(OSError, match="disk full"):
        write_bundle("checker-curl", tmp_path / "scan", **FAST)
    assert list(tmp_path.iterdir()) == []
