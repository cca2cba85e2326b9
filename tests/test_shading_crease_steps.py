"""A crease's typical shading step (processing.shading.crease_steps): without the lighting model,
only the edges whose step is their crease's are taken for shading."""

from __future__ import annotations

import numpy as np
from test_shading_scenes import PITCH_MM, SIZE, _render, directional, fold, make_scene, paper, psnr

from processing.depth_image import DepthImage
from processing.shading import ShadingOptions, correct_shading
from processing.shading.crease_steps import matching_crease_step, typical_crease_steps
from processing.shading.creases import Creases


def test_a_content_edge_beside_a_crease_for_a_short_stretch_is_not_its_step() -> None:
    """A crease down image column 80 whose shading step is -0.3 along its whole length; over
    rows 60-99 a dark block ends right beside it (its step +2 more). Every ridge point's typical
    step is the fold's; only the edge pixels off the block match it."""
    ridge = np.zeros((40, 40), bool)
    ridge[:, 20] = True
    creases = Creases(ridge, np.zeros((40, 40), np.float32))  # across = +columns
    log_y = np.zeros((160, 160), np.float32)
    log_y[:, 80:] = -0.3
    log_y[60:100, :80] = -2.0
    steps = typical_crease_steps(log_y, creases, 4.0, 80.0, 6.0)
    np.testing.assert_allclose(steps.typical, -0.3, atol=1e-6)
    edge = np.zeros((160, 160), bool)
    edge[:, 80] = True
    shading = matching_crease_step(edge, log_y, steps, 2.0, 0.3, 0.03)
    np.testing.assert_array_equal(np.flatnonzero(~shading[:, 80]), np.arange(60, 100))


def _block_beside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    albedo = paper(x, y)
    albedo[(x > -15.0) & (x < -0.3) & (np.abs(y) < 20.0)] = (0.08, 0.08, 0.09)
    return albedo


def test_a_crease_crossing_a_black_block_edge_does_not_wipe_it() -> None:
    """The page is folded along x = 0 beside a black block ending 0.3 mm from the fold; the
    swept crease was measured turned 5.7 degrees, so it crosses the block's edge at a shallow
    angle and runs within the coincidence distance of it over about 8 mm. The paper's method
    alone zeroed that stretch of the block's edge (its whole contrast) and the Poisson solve
    spread it: the page came out 3.5 dB worse. Now the stretch keeps its gradient (its step is
    not its crease's) and the page is never made worse."""
    scene = make_scene(fold, _block_beside, directional)
    slope = np.tan(np.radians(5.7))

    def turned(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return fold(x - slope * y, y)

    centre, px = (SIZE - 1) / 2, np.arange(SIZE)
    _, _, points, page = _render(turned, _block_beside, directional, (px - centre) * PITCH_MM,
                                 (centre - px) * PITCH_MM)
    points[..., 2] += np.random.default_rng(0).normal(0.0, 0.02, page.shape)
    depth = DepthImage(np.where(page[..., None], points, np.nan).astype(np.float32), page)
    result = correct_shading(scene.image, depth, ShadingOptions(smooth=False))
    gain = psnr(result.image, scene.control, page) - psnr(scene.image, scene.control, page)
    assert gain >= -0.1, gain
    assert any("their step is not their crease's" in note for note in result.notes)
