"""Still rendering: exact per-pixel sheet coordinates, shading, antialiasing, corners."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sim.content import Checkerboard
from sim.lighting import DirectionalLight
from sim.render import ViewRendering, locate_pixels, render_still
from sim.scene import Scene
from sim.scenes import FIG8_SCENES, make_scene
from sim.sheets import FoldedSheet
from sim.still_camera import still_camera

SMALL = (384, 256)


@pytest.mark.parametrize("name", FIG8_SCENES)
def test_rendered_uv_reprojects_onto_its_pixel(name: str) -> None:
    scene = make_scene(name, SMALL)
    view = render_still(scene)
    rows, cols = np.nonzero(view.mask)
    uv = view.uv[rows, cols]
    pix = scene.still.project(scene.sheet.points(uv[:, 0], uv[:, 1]))
    assert np.abs(pix - np.column_stack([cols, rows])).max() < 1e-3
    # The whole page is seen, and nothing but the page is masked.
    assert uv[:, 0].min() < 1.0 and uv[:, 0].max() > scene.sheet.width - 1.0
    assert uv[:, 1].min() < 1.0 and uv[:, 1].max() > scene.sheet.height - 1.0
    assert np.isnan(view.uv[~view.mask]).all()
    np.testing.assert_allclose(view.xyz[rows, cols], scene.sheet.points(uv[:, 0], uv[:, 1]),
                               atol=1e-3)


def test_locate_pixels_inverts_projection_across_creases() -> None:
    scene = make_scene("checker-folds", SMALL)
    rng = np.random.default_rng(3)
    uv = rng.uniform([5.0, 5.0], [275.0, 195.0], size=(500, 2))
    uv[:100, 0] = 70.0 + rng.uniform(-0.05, 0.05, 100)  # right next to the first crease
    pix = scene.still.project(scene.sheet.points(uv[:, 0], uv[:, 1]))
    np.testing.assert_allclose(locate_pixels(scene.sheet, scene.still, pix), uv, atol=1e-7)


def _uniform_fold_scene() -> Scene:
    """A white page with one fold along v (inclinations 0 and 30 deg) and a known light."""
    sheet = FoldedSheet(folds=(150.0,), inclinations_deg=(0.0, 30.0))
    white = Checkerboard(paper=(0.9, 0.9, 0.9), ink=(0.9, 0.9, 0.9))
    light = DirectionalLight(direction=(0.5, 0.0, 1.0), direct=0.7, ambient=0.3)
    return Scene("fold", sheet, white, light, still_camera(SMALL))


def test_shading_is_lambertian_per_facet_and_control_is_unshaded() -> None:
    scene = _uniform_fold_scene()
    view = render_still(scene)
    light = np.array([0.5, 0.0, 1.0]) / math.hypot(0.5, 1.0)
    expected = []
    for theta in (0.0, math.radians(30.0)):
        normal = np.array([-math.sin(theta), 0.0, math.cos(theta)])  # facet normal in world
        expected.append(0.3 + 0.7 * max(normal @ light, 0.0))
    interior = cv2.erode(view.mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    values = view.shading[interior]
    near = np.min([np.abs(values - e) for e in expected], axis=0)
    assert near.max() < 1e-6
    np.testing.assert_allclose(view.control[interior], 0.9, atol=1e-6)
    off_crease = interior & (np.abs(view.uv[..., 0] - 150.0) > 2.0)
    ratio = view.shaded[off_crease] / view.control[off_crease]
    np.testing.assert_allclose(ratio, np.repeat(view.shading[off_crease, None], 3, 1), atol=1e-6)


def test_shading_step_at_a_fold_is_antialiased_at_the_true_crease() -> None:
    scene = _uniform_fold_scene()
    view = render_still(scene)
    crease = scene.sheet.points(np.full(50, 150.0), np.linspace(40.0, 160.0, 50))
    crease_pix = scene.still.project(crease)
    flat_value, tilted_value = (np.median(view.shaded[view.mask & (view.uv[..., 0] < 140), 0]),
                                np.median(view.shaded[view.mask & (view.uv[..., 0] > 160), 0]))
    for row in range(80, 180, 20):
        line = view.shaded[row, :, 0].astype(np.float64)
        x_true = np.interp(row, crease_pix[:, 1], crease_pix[:, 0])
        lo, hi = math.floor(x_true) - 4, math.ceil(x_true) + 4
        segment = line[lo:hi + 1]
        transition = (segment - tilted_value) / (flat_value - tilted_value)
        assert ((transition > 1e-3) & (transition < 1 - 1e-3)).sum() <= 2  # a sharp step
        # The flat fraction integrates to the crease position (box-filter coverage).
        x_est = lo - 0.5 + transition.sum()
        assert x_est == pytest.approx(x_true, abs=0.07)


@pytest.fixture(scope="module")
def flat_checker() -> tuple[Scene, ViewRendering]:
    flat = FoldedSheet(folds=(), inclinations_deg=(0.0,))
    scene = Scene("flat", flat, Checkerboard(), DirectionalLight(), still_camera((768, 512)))
    return scene, render_still(scene)


def test_antialiasing_matches_dense_point_sampling_at_a_corner(flat_checker) -> None:
    scene, view = flat_checker
    corner_mm = scene.content.corners_mm()[40]
    corner = scene.still.project(scene.sheet.points(corner_mm[:1], corner_mm[1:]))[0]
    ys, xs = np.mgrid[-3:4, -3:4] + np.round(corner[::-1]).astype(int)[:, None, None]
    n = 48
    offsets = (np.arange(n) + 0.5) / n - 0.5
    ox, oy = np.meshgrid(offsets, offsets)
    pixels = np.column_stack([(xs.ravel()[:, None] + ox.ravel()).ravel(),
                              (ys.ravel()[:, None] + oy.ravel()).ravel()])
    uv = locate_pixels(scene.sheet, scene.still, pixels)
    dense = scene.content.albedo(uv[:, 0], uv[:, 1]).reshape(xs.size, n * n, 3).mean(axis=1)
    rendered = view.control[ys.ravel(), xs.ravel()]
    assert np.abs(rendered - dense).max() < 0.01  # the dense reference itself errs ~1/n
    assert np.abs(rendered - dense).mean() < 1e-3


def test_checkerboard_corners_in_the_still_are_found_where_they_project(flat_checker) -> None:
    scene, view = flat_checker
    board = scene.content
    grey = cv2.cvtColor(view.shaded, cv2.COLOR_RGB2GRAY)
    found, corners = cv2.findChessboardCorners(np.round(grey * 255).astype(np.uint8),
                                               board.inner_corners)
    assert found
    # A light blur removes cornerSubPix's pixel locking on sharp, exactly box-filtered edges.
    corners = cv2.cornerSubPix(cv2.GaussianBlur(grey, (0, 0), 2.0), corners, (7, 7), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6))
    truth_mm = board.corners_mm()
    truth = scene.still.project(scene.sheet.points(truth_mm[:, 0], truth_mm[:, 1]))
    detected = corners.reshape(-1, 2)
    nearest = np.linalg.norm(detected[:, None] - truth[None], axis=2).min(axis=1)
    assert len(detected) == 96
    assert nearest.mean() < 0.03 and nearest.max() < 0.06
