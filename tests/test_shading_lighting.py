"""The smooth lighting model (beyond paper Sec. 5): removes smooth shading, harmless without it."""

from __future__ import annotations

import numpy as np
from test_shading_scenes import (
    directional,
    even,
    flat,
    fold,
    make_scene,
    near_light,
    psnr,
    stripes,
    texture,
)

from processing.shading import ShadingOptions, correct_shading
from processing.shading.illumination_edges import edges_at_pitch, rgb_edges
from processing.shading.lighting_model import _pair_changes


def photo(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Photo-like content: smooth colour variations at 5-15 mm with soft blobs, no sharp edges.
    (Reflectance varying at the scale of the whole page is indistinguishable from shading.)"""
    rng = np.random.default_rng(3)
    out = np.full((*x.shape, 3), 0.55)
    for _ in range(4):
        k = 2 * np.pi / rng.uniform(5.0, 15.0)
        t = rng.uniform(0, np.pi)
        wave = np.sin(k * (x * np.cos(t) + y * np.sin(t)) + rng.uniform(0, 6.3))
        out += 0.06 * wave[..., None] * rng.uniform(0.5, 1.5, 3)
    for cx, cy, col in [(-10.0, 8.0, (0.3, 0.2, 0.6)), (12.0, -9.0, (0.8, 0.6, 0.2))]:
        w = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 30.0)[..., None]
        out = out * (1 - w) + w * np.array(col)
    return out


def test_near_light_falloff_on_a_flat_textured_sheet_is_removed() -> None:
    scene = make_scene(flat, texture, near_light)
    mask = scene.depth.mask
    result = correct_shading(scene.image, scene.depth, ShadingOptions())
    before = psnr(scene.image, scene.control, mask)
    assert psnr(result.image, scene.control, mask) > before + 20.0
    assert result.shading is not None
    assert result.shading[mask].max() <= 1.05
    assert not result.illumination_edges.any()  # nothing sharp to remove on a flat sheet


def test_shading_estimate_follows_the_true_falloff() -> None:
    scene = make_scene(flat, texture, near_light)
    mask = scene.depth.mask
    shading = correct_shading(scene.image, scene.depth, ShadingOptions()).shading
    true = scene.image[mask].sum(-1) / scene.control[mask].sum(-1)
    ratio = shading[mask] / true
    assert ratio.std() / ratio.mean() < 0.01


def test_evenly_lit_sheets_are_left_as_they_are() -> None:
    rng = np.random.default_rng(4)
    for height, albedo in [(flat, texture), (flat, photo), (fold, photo), (fold, stripes)]:
        scene = make_scene(height, albedo, even)
        noisy = np.clip(scene.image + rng.normal(0, 0.005, scene.image.shape), 0, 1)
        noisy = noisy.astype(np.float32)
        mask = scene.depth.mask
        out = correct_shading(noisy, scene.depth, ShadingOptions()).image
        assert psnr(out, scene.control, mask) > psnr(noisy, scene.control, mask) - 0.1


def test_smooth_model_alone_removes_most_of_a_fold_step() -> None:
    scene = make_scene(fold, texture, directional)
    mask = scene.depth.mask
    out = correct_shading(scene.image, scene.depth, ShadingOptions(edges=False)).image
    assert psnr(out, scene.control, mask) > psnr(scene.image, scene.control, mask) + 12.0


def test_modelled_step_is_moved_onto_the_illumination_edge() -> None:
    from processing.shading.step_alignment import align_steps_to_edges

    working = np.zeros((20, 40), np.float32)
    working[:, 21:] = -0.3
    working[:, 20] = -0.15  # a step blurred over one working pixel, around image column 82
    edge = np.zeros((80, 160), bool)
    edge[:, 77] = True  # Canny marks the image's own step at column 77
    across = np.zeros((80, 160), np.float32)  # crease normal along +column
    full = align_steps_to_edges(working, edge, across, reach_px=12.0)
    np.testing.assert_allclose(full[:, 40:77], 0.0, atol=1e-6)
    np.testing.assert_allclose(full[:, 78:120], -0.3, atol=1e-6)


def test_an_edge_far_from_the_modelled_step_moves_it_over_its_own_reach() -> None:
    from processing.shading.step_alignment import align_steps_to_edges

    working = np.zeros((20, 40), np.float32)
    working[:, 26:] = -0.3  # the swept crease: image column 104
    edge = np.zeros((80, 160), bool)
    edge[:, 77] = True  # the image's step, 27 px from the model's
    across = np.zeros((80, 160), np.float32)
    short = align_steps_to_edges(working, edge, across, reach_px=12.0)
    assert (short[:, 90:100] == 0.0).all()  # beyond the reach the model's own step stays
    reach = np.where(edge, 40.0, 12.0)  # this edge's own reach spans the crease's error
    full = align_steps_to_edges(working, edge, across, reach_px=reach)
    np.testing.assert_allclose(full[:, 40:77], 0.0, atol=1e-6)
    np.testing.assert_allclose(full[:, 78:117], -0.3, atol=1e-6)


def test_dark_pairs_count_with_their_noise_and_chromatic_changes_are_left_out() -> None:
    """A pair on dark navy whose channels differ by one 8-bit step is shading-like (its log
    noise is large) and weighs less than a pair on light paper; a yellow-to-grey change is
    reflectance whatever the noise."""
    navy, navy_step = np.array([0.036, 0.042, 0.09]), np.array([0.036 + 1 / 255, 0.042, 0.09])
    paper, paper_lit = np.array([0.8, 0.78, 0.7]), np.array([0.72, 0.702, 0.63])
    yellow, grey = np.array([0.9, 0.8, 0.3]), np.array([0.6, 0.6, 0.6])
    flat_log = np.log(np.array([navy, navy_step, paper, paper_lit, yellow, grey]))
    change, noise_var, achromatic = _pair_changes(flat_log, np.exp(flat_log), np.array([0, 2, 4]),
                                                  np.array([1, 3, 5]))
    assert achromatic.tolist() == [True, True, False]
    assert abs(change[1] - np.log(0.9)) < 1e-9  # a pure 10 % darkening on paper
    assert noise_var[0] > 20 * noise_var[1]


def test_soft_content_edge_is_found_at_a_fixed_page_scale_whatever_the_resolution() -> None:
    """A printed tone ramp 1 mm wide (35 % to 65 %) sampled every 0.05 mm rises by 1.5 % per
    pixel, under Canny's thresholds; at 0.25 mm per pixel it is an edge, found where it is."""
    pitch_mm = 0.05
    x_mm = (np.arange(1200) - 600 + 0.5) * pitch_mm
    tone = 0.5 + 0.15 * np.clip(x_mm / 0.5, -1.0, 1.0)
    image = np.repeat(np.repeat(tone[None, :, None], 200, axis=0), 3, axis=2).astype(np.float32)
    assert not rgb_edges(image, 0.02, 0.06).any()
    found = edges_at_pitch(image, pitch_mm, 0.25, 0.02, 0.06)
    cols = np.flatnonzero(found[100])
    assert len(cols) and np.all(np.abs(x_mm[cols]) <= 0.5)


def test_a_step_sample_off_the_trusted_model_is_taken_along_the_crease() -> None:
    """Where a fold meets the page's edge the model's last rows are wrong (here: lit on the
    shadowed side); a sample there is slid along the crease onto the trusted model and reads the
    shadowed facet's value."""
    from processing.shading.step_alignment import align_steps_to_edges

    working = np.zeros((20, 40), np.float32)
    working[:, 20:] = -0.3  # the model's step: image column 80
    working[17:, 20:] = 0.0  # the rim, smoothed from the lit side
    trusted = np.zeros((20, 40), bool)
    trusted[:17] = True
    edge = np.zeros((80, 160), bool)
    edge[:, 80] = True
    across = np.zeros((80, 160), np.float32)
    slid = align_steps_to_edges(working, edge, across, 12.0, trusted)
    np.testing.assert_allclose(slid[60:, 81:92], -0.3, atol=1e-6)
    np.testing.assert_allclose(slid[:, 69:80], 0.0, atol=1e-6)
    read_there = align_steps_to_edges(working, edge, across, 12.0)
    assert (read_there[72:, 81:92] > -0.1).all()
