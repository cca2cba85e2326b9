"""Creases, illumination edges (paper Sec. 5.1) and bleed correction (Sec. 5.3)."""

from __future__ import annotations

import numpy as np
import pytest
from test_shading_scenes import (
    PITCH_MM,
    SIZE,
    directional,
    flat,
    fold,
    make_scene,
    paper,
    psnr,
    stripes,
)

from processing.shading import ShadingOptions, correct_shading
from processing.shading.bleed import bleed_pixels, orientation_difference
from processing.shading.creases import detect_creases
from processing.shading.normals import surface_geometry

CENTRE = (SIZE - 1) / 2


def cylinder(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A sheet bent smoothly onto a 40 mm cylinder (axis along y): curvature, no crease."""
    return 45.0 - np.sqrt(40.0**2 - x**2) + 0.0 * y


def _ridge_columns(height) -> np.ndarray:
    scene = make_scene(height, paper, directional, noise_mm=0.03)
    geometry = surface_geometry(scene.depth.xyz, scene.depth.mask, 1.5)
    creases = detect_creases(geometry, 5.0)
    c = np.nonzero(creases.ridge)[1]
    scale = SIZE / creases.ridge.shape[1]
    return (c + 0.5) * scale - 0.5


def test_fold_is_a_crease_along_its_whole_length() -> None:
    cols = _ridge_columns(fold)
    assert len(cols) > 0.8 * (2 * 28.0 / PITCH_MM) / (SIZE / 129)
    assert np.all(np.abs(cols - CENTRE) * PITCH_MM < 0.5)


@pytest.mark.parametrize("height", [flat, cylinder])
def test_flat_and_smoothly_bent_sheets_have_no_crease(height) -> None:
    assert len(_ridge_columns(height)) == 0


def test_illumination_edge_on_the_fold_found_and_printed_edges_kept() -> None:
    scene = make_scene(fold, stripes, directional)
    result = correct_shading(scene.image, scene.depth, ShadingOptions())
    rows, cols = np.nonzero(result.illumination_edges)
    assert np.all(np.abs(cols - CENTRE) <= 3)
    assert len(np.unique(rows)) > 0.8 * (2 * 28.0 / PITCH_MM)
    # the printed band (-20 < x < -14 mm) on the flat part is a reflectance edge, kept exactly
    band_cols = slice(round(CENTRE - 21.0 / PITCH_MM), round(CENTRE - 13.0 / PITCH_MM))
    assert not result.illumination_edges[:, band_cols].any()
    gain = np.median(result.image[140:200, 20:60] / scene.image[140:200, 20:60])
    np.testing.assert_allclose(
        result.image[140:200, band_cols], gain * scene.image[140:200, band_cols], rtol=0.01
    )


def test_paper_method_zeroes_the_fold_and_keeps_the_printed_band() -> None:
    scene = make_scene(fold, stripes, directional)
    result = correct_shading(scene.image, scene.depth, ShadingOptions(smooth=False))
    mask = scene.depth.mask
    on_fold = result.illumination_edges[:, round(CENTRE) - 2 : round(CENTRE) + 3]
    assert on_fold.any(axis=1).sum() > 180
    assert psnr(result.image, scene.control, mask) > psnr(scene.image, scene.control, mask)


def _step_image(angle_deg: float) -> np.ndarray:
    """A dark/light edge through the centre of a 64x64 image, its normal at ``angle_deg`` from
    +column towards +row."""
    r, c = np.mgrid[:64, :64] - 31.5
    t = np.radians(angle_deg)
    ramp = np.clip(0.5 + (c * np.cos(t) + r * np.sin(t)) / 2.0, 0.0, 1.0)  # 2-px soft edge
    return np.repeat((0.2 + 0.6 * ramp)[..., None], 3, axis=2).astype(np.float32)


@pytest.mark.parametrize(("angle", "restored"), [(0.0, False), (20.0, False), (40.0, True),
                                                   (90.0, True)])
def test_bleed_restores_where_directions_differ_by_more_than_30_degrees(angle, restored) -> None:
    image = _step_image(angle)
    candidates = np.zeros((64, 64), bool)
    candidates[24:40, 24:40] = True
    crease_across = np.zeros((64, 64), np.float32)  # the crease runs along the rows' normal, +col
    out = bleed_pixels(image, candidates, crease_across, 30.0, 0.1)
    grad_r, grad_c = np.gradient(image[..., 0])
    on_edge = candidates & (np.hypot(grad_r, grad_c) > 0.1)
    assert on_edge.sum() > 30
    assert out[on_edge].all() if restored else not out[on_edge].any()
    assert not out[~candidates].any()


def test_orientation_difference_is_undirected() -> None:
    same = orientation_difference(np.array([0.1]), np.array([np.pi + 0.1]))
    np.testing.assert_allclose(same, 0.0, atol=1e-12)
    square = orientation_difference(np.array([0.0]), np.array([np.pi / 2]))
    np.testing.assert_allclose(square, np.pi / 2)


def test_bleed_correction_keeps_a_printed_line_crossing_the_fold() -> None:
    scene = make_scene(fold, stripes, directional)
    mask = scene.depth.mask
    line = np.zeros_like(mask)
    line[round(CENTRE - 9.0 / PITCH_MM) : round(CENTRE - 5.0 / PITCH_MM),
         round(CENTRE) - 8 : round(CENTRE) + 9] = True
    errors = {}
    for bleed in (True, False):
        result = correct_shading(scene.image, scene.depth, ShadingOptions(bleed=bleed))
        assert result.bleed_restored.any() == bleed
        errors[bleed] = psnr(result.image, scene.control, line & mask)
    assert errors[True] > errors[False] + 3.0
