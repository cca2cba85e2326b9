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


def test_normals_in_the_corner_of_a_fold_and_the_page_edge_come_from_their_own_facet() -> None:
    """A fold meeting the surface's edge at 20 degrees: next to it the shadowed facet is a narrow
    corner, all within the sharpening band, and the nearest normal beyond the band lies across
    the fold on the lit facet. Every pixel off the rim keeps its own facet's normal."""
    from processing.shading.creases import RIM_PX, Creases, sharpen_normals
    from processing.shading.normals import SurfaceGeometry

    size, edge_col, a = 60, 50, np.radians(20.0)
    rows, cols = np.mgrid[0:size, 0:size].astype(float)
    across = (cols - 30.0) * np.cos(a) - rows * np.sin(a)  # + on the shadowed facet
    valid = cols < edge_col
    lit, shadowed = np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, np.sqrt(0.75)])
    facet = np.where((across > 0)[..., None], shadowed, lit)
    blurred = np.where((np.abs(across) < 4)[..., None], (lit + shadowed) / 2, facet)
    geometry = SurfaceGeometry(np.zeros((size, size, 3), np.float32),
                               np.where(valid[..., None], blurred, 0).astype(np.float32), valid,
                               0.5, 1.5)
    ridge = (np.abs(across) < 0.5) & (cols < edge_col - RIM_PX)
    creases = Creases(ridge, np.full((size, size), -a, np.float32))
    band_px = 8.0
    sharp, own_facet = sharpen_normals(geometry, creases, band_px)
    to_ridge = np.hypot(*np.broadcast_arrays(rows[..., None] - np.argwhere(ridge)[:, 0],
                                             cols[..., None] - np.argwhere(ridge)[:, 1])).min(-1)
    off_rim = cols < edge_col - RIM_PX  # the rim is one-sided anyway: the model is not read there
    own = valid & off_rim & (np.abs(across) >= 1.0) & (to_ridge <= band_px)
    np.testing.assert_allclose(sharp.normals[own], facet[own], atol=1e-6)
    from scipy import ndimage

    _, (near_r, near_c) = ndimage.distance_transform_edt(~(valid & (to_ridge > band_px)),
                                                         return_indices=True)
    taken_across = own & (across > 0) & (across[near_r, near_c] < 0)
    assert taken_across.sum() >= 5  # the nearest normal beyond the band is the lit one
    assert own_facet[own].all() and not own_facet[ridge].any()


def test_the_nearest_pixel_is_found_on_the_asked_side_of_a_line() -> None:
    """Around a point left of a vertical line through column 10, with only the pixels of rows
    0-4 in the region: on the line's left (-1) at least 2 px from it the nearest is (4, 8); on
    its right, (4, 12); a region with nothing on that side finds nothing."""
    from processing.shading.crease_sides import nearest_on_side

    region = np.zeros((30, 30), bool)
    region[:5] = True
    point = (np.array([12.0, 12.0]), np.array([9.0, 9.0]))
    line = (np.array([12.0, 12.0]), np.array([10.0, 10.0]))
    rows, cols, found = nearest_on_side(region, *point, *line, np.zeros(2), np.array([-1.0, 1.0]),
                                        2.0)
    assert found.all() and rows.tolist() == [4, 4] and cols.tolist() == [8, 12]
    region[:, 8:] = False
    _, _, found = nearest_on_side(region, *point, *line, np.zeros(2), np.array([-1.0, 1.0]), 2.0)
    assert found.tolist() == [True, False]
