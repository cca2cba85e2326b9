"""Scene catalogue and still camera: the camera sees the whole page, once, as specified."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.cloud import visible_from
from sim.content import Checkerboard
from sim.lighting import DirectionalLight, PointLight
from sim.scenes import (
    COLOUR_SCENES,
    FIG8_SCENES,
    FIG9_SCENES,
    SCENE_NAMES,
    SHARP_FOLD_SCENES,
    SMOOTH_SHADING_SCENES,
    make_scene,
)
from sim.sheets import FoldedSheet
from sim.still_camera import NOMINAL_STILL_SIZE, scaled_intrinsics, still_camera

SMALL = (384, 256)


def test_catalogue_groups() -> None:
    assert len(SCENE_NAMES) == len(set(SCENE_NAMES)) == 20
    assert set(FIG8_SCENES) | set(FIG9_SCENES) | set(COLOUR_SCENES) == set(SCENE_NAMES)
    assert len(FIG8_SCENES) == 6 and len(FIG9_SCENES) == 13
    for name in FIG8_SCENES:
        scene = make_scene(name, SMALL)
        assert isinstance(scene.content, Checkerboard)
        assert isinstance(scene.lighting, DirectionalLight)
    assert len(SHARP_FOLD_SCENES) >= 3
    for name in SHARP_FOLD_SCENES:
        scene = make_scene(name, SMALL)
        assert isinstance(scene.sheet, FoldedSheet) and isinstance(scene.lighting,
                                                                   DirectionalLight)
    for name in SMOOTH_SHADING_SCENES:
        assert isinstance(make_scene(name, SMALL).lighting, PointLight)
    with pytest.raises(KeyError):
        make_scene("no-such-scene")


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_still_camera_sees_the_whole_page_without_self_occlusion(name: str) -> None:
    scene = make_scene(name, SMALL)
    sheet, camera = scene.sheet, scene.still
    u, v = np.meshgrid(np.linspace(0, sheet.width, 57), np.linspace(0, sheet.height, 41))
    sample = sheet.evaluate(u.ravel(), v.ravel())
    assert visible_from(camera, sample.X.T, sample.normal.T).all()
    pix = camera.project(sample.X.T)
    margin = 0.02 * camera.width
    assert pix[:, 0].min() > margin and pix[:, 0].max() < camera.width - margin
    assert pix[:, 1].min() > margin and pix[:, 1].max() < camera.height - margin
    height_fill = np.ptp(pix[:, 1]) / camera.height
    assert 0.8 < height_fill < 0.95  # the page fills about 85 % of the frame
    # Injective projection: the pixel Jacobian keeps one orientation over every facet.
    h = 1e-3
    du = (camera.project(sheet.points(u.ravel() + h, v.ravel())) - pix) / h
    dv = (camera.project(sheet.points(u.ravel(), v.ravel() + h)) - pix) / h
    det = du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0]
    assert (det > 0).all()
    # Page u runs along image +x and page v along image +y (down).
    assert (du[:, 0] > 0).all() and (dv[:, 1] > 0).all()


def test_still_camera_is_slightly_tilted_and_distorted() -> None:
    camera = still_camera()
    assert camera.size == NOMINAL_STILL_SIZE
    down = np.diag([1.0, -1.0, -1.0])
    angle = math.degrees(math.acos((np.trace(camera.R @ down.T) - 1) / 2))
    assert 1.0 < angle < 6.0
    assert 500.0 < camera.center[2] < 600.0
    assert -0.05 <= camera.dist[0] <= 0.05 and camera.dist[0] != 0.0


def test_small_still_is_the_same_camera_resampled() -> None:
    big, small = still_camera(), still_camera((768, 512))
    points = np.array([[0.0, 0.0, 0.0], [120.0, -80.0, 20.0], [-130.0, 90.0, 40.0]])
    np.testing.assert_allclose(small.project(points), (big.project(points) + 0.5) / 4 - 0.5,
                               atol=1e-9)
    np.testing.assert_allclose(scaled_intrinsics(big.K, big.size, small.size), small.K)
    scene = make_scene("checker-curl", (768, 512))
    np.testing.assert_allclose(scene.with_still_size(SMALL).still.K,
                               make_scene("checker-curl", SMALL).still.K)
