"""Calibration of the simulated rig against its true cameras: stereo pair, still registration,
validation report and outlier rejection."""

import dataclasses

import numpy as np
import pytest

from calibration.boards import parse_board
from calibration.detection import detect_board, view_problem
from calibration.mono import calibrate_mono
from calibration.outliers import worst_outlier
from calibration.report import format_report, image_coverage, stereo_report, still_report
from calibration.stereo import calibrate_stereo
from calibration.still import register_still
from calibration.views import View
from sim.calibration_set import calibration_errors, render_calibration_set
from sim.rig_cameras import VIDEO_SIZE, video_cameras
from sim.still_camera import still_camera

STILL_SIZE = (720, 480)
SIZES = (VIDEO_SIZE, VIDEO_SIZE)


def _views(calibration_set):
    board = calibration_set.board
    views = {}
    for name, images in calibration_set.images.items():
        views[name] = []
        for i, image in enumerate(images):
            detection = detect_board(image, board)
            views[name].append(View(f"{name}/{i:03d}.png", detection,
                                    view_problem(detection, board)))
    return views


@pytest.fixture(scope="module")
def rig():
    left, right = video_cameras()
    cameras = {"left": left, "right": right, "still": still_camera(STILL_SIZE)}
    calibration_set = render_calibration_set(parse_board("chessboard:9x6:20"), cameras, 8,
                                             seed=21, table_first=True)
    return calibration_set, _views(calibration_set)


@pytest.fixture(scope="module")
def table_stereo(rig):
    calibration_set, views = rig
    return calibrate_stereo(views["left"], views["right"], calibration_set.board, SIZES,
                            table_view=0)


def _assert_close(errors, focal_percent, centre_mm, angle_deg):
    assert abs(errors["fx_error_percent"]) < focal_percent
    assert abs(errors["fy_error_percent"]) < focal_percent
    assert errors["centre_error_mm"] < centre_mm
    assert errors["angle_error_deg"] < angle_deg


def test_stereo_recovers_focal_lengths_baseline_and_table_frame(rig, table_stereo):
    calibration_set, _ = rig
    estimated = {"left": table_stereo.left, "right": table_stereo.right}
    errors = calibration_errors(estimated, calibration_set.cameras_in("table"))
    for name in ("left", "right"):
        _assert_close(errors[name], focal_percent=0.2, centre_mm=1.0, angle_deg=0.05)
    assert abs(errors["stereo"]["baseline_error_percent"]) < 0.2
    assert table_stereo.rms < 0.05
    assert table_stereo.world.startswith("table frame")


def test_default_world_frame_is_the_left_camera(rig):
    calibration_set, views = rig
    stereo = calibrate_stereo(views["left"], views["right"], calibration_set.board, SIZES)
    np.testing.assert_array_equal(stereo.left.R, np.eye(3))
    np.testing.assert_array_equal(stereo.left.t, np.zeros(3))
    errors = calibration_errors({"right": stereo.right}, calibration_set.cameras_in("left"))
    _assert_close(errors["right"], focal_percent=0.2, centre_mm=0.5, angle_deg=0.05)


def test_still_camera_is_registered_into_the_world_frame(rig, table_stereo):
    calibration_set, views = rig
    board = calibration_set.board
    mono = calibrate_mono(views["still"], board, STILL_SIZE, "--still")
    registration = register_still(mono, views["still"], views["left"], views["right"], board,
                                  table_stereo.left, table_stereo.right)
    errors = calibration_errors({"still": registration.camera},
                                calibration_set.cameras_in("table"))
    _assert_close(errors["still"], focal_percent=0.2, centre_mm=0.5, angle_deg=0.05)
    # What the registration is for: world points land where the true still camera sees them,
    # wherever the calibration views covered the still image.
    corners = np.vstack([v.detection.pixels for v in views["still"]])
    low, high = corners.min(axis=0), corners.max(axis=0)
    x, y = np.meshgrid(np.linspace(low[0], high[0], 9), np.linspace(low[1], high[1], 7))
    pixels = np.column_stack([x.ravel(), y.ravel()])
    true_still = calibration_set.cameras_in("table")["still"]
    for depth in (450.0, 560.0):
        points = true_still.center + depth * true_still.pixel_rays(pixels)
        assert np.abs(registration.camera.project(points) - pixels).max() < 0.1
    assert registration.rms < 0.05
    assert registration.centre_deviation_mm < 0.5
    report = still_report(registration, board, views["still"])
    assert report["still"]["views_used"] == 8
    assert "still registration: RMS" in format_report(report)


def test_report_measures_epipolar_rectified_and_board_geometry(rig, table_stereo):
    calibration_set, views = rig
    report = stereo_report(table_stereo, calibration_set.board, views["left"],
                           views["right"])
    stereo = report["stereo"]
    assert stereo["epipolar_rms_px"] < 0.05
    assert stereo["vertical_disparity_rms_px"] < 0.05
    assert abs(stereo["square_error_percent"]) < 0.05
    assert stereo["square_std_mm"] < 0.05
    assert stereo["planarity_rms_mm"] < 0.05
    assert 10 < report["cameras"]["left"]["coverage_percent"] < 100
    quarter = np.array([[0, 0], [320, 0], [320, 240], [0, 240], [100, 100]])
    assert image_coverage(quarter, (640, 480)) == pytest.approx(0.25)
    assert len(report["views"]) == 8 and report["rejected"] == [] and report["warnings"] == []
    text = format_report(report)
    for phrase in ("epipolar error", "vertical disparity after rectification",
                   "triangulated board: square", "rejected views: 0"):
        assert phrase in text


def test_bad_views_are_rejected_with_reasons(rig):
    calibration_set, views = rig
    board = calibration_set.board
    left = list(views["left"])
    rng = np.random.default_rng(1)
    detection = left[4].detection
    left[4] = dataclasses.replace(left[4], detection=dataclasses.replace(
        detection, pixels=detection.pixels + rng.normal(0.0, 2.0, detection.pixels.shape)))
    left[6] = View(left[6].name, None, "no chessboard 9x6 found")
    stereo = calibrate_stereo(left, views["right"], board, SIZES)
    reasons = {r.view: r.reason for r in stereo.left_mono.rejected + stereo.rejected}
    assert "outlier" in reasons["left/004.png"]
    assert reasons["left/006.png"] == "no chessboard 9x6 found"
    assert "left image left out by its mono calibration" in reasons[
        "left/004.png + right/004.png"]
    assert len(stereo.pairs) == 6
    report = stereo_report(stereo, board, left, views["right"])
    assert len(report["rejected"]) == 4


def test_charuco_stereo_calibration():
    left, right = video_cameras()
    calibration_set = render_calibration_set(parse_board("charuco:8x6:24:18"),
                                             {"left": left, "right": right}, 8, seed=5)
    views = _views(calibration_set)
    stereo = calibrate_stereo(views["left"], views["right"], calibration_set.board, SIZES)
    errors = calibration_errors({"left": stereo.left, "right": stereo.right},
                                calibration_set.cameras_in("left"))
    assert abs(errors["stereo"]["baseline_error_percent"]) < 0.2
    # ChArUco corners are refined in smaller windows (clear of the markers), so 8 views pin
    # the principal points, and with them the relative orientation, less tightly.
    for name in ("left", "right"):
        _assert_close(errors[name], focal_percent=0.2, centre_mm=1.0, angle_deg=0.15)


def test_outlier_rule():
    assert worst_outlier([0.2] * 6 + [2.0], keep_at_least=4) == (6, pytest.approx(0.6))
    assert worst_outlier([0.1] * 6 + [0.45], keep_at_least=4) is None  # below the floor
    assert worst_outlier([0.2] * 4 + [2.0], keep_at_least=5) is None  # too few to drop one
