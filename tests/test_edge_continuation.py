"""Illumination edges continued along their crease through the gaps Canny leaves: a straight
edge with a gap is filled where it runs on, and nowhere beside it; on a folded page whose fold
crosses dark ink, the fold's step is removed inside the ink as well as outside it."""

import numpy as np
from test_shading_scenes import directional, fold, make_scene, paper

from processing.shading import ShadingOptions, correct_shading
from processing.shading.edge_continuation import continued_edges


def test_a_gap_in_a_straight_edge_is_filled_along_the_crease_only() -> None:
    edges = np.zeros((120, 60), bool)
    edges[:40, 30] = True
    edges[80:, 30] = True  # a gap in rows 40..79
    region = np.ones_like(edges)
    across = np.zeros(edges.shape, np.float32)  # the crease's across-direction is +column
    filled, orientation = continued_edges(edges, region, across, max_gap_px=50.0,
                                          direction_tolerance_deg=2.0)
    assert filled[42:78, 30].all()
    assert not filled[:, :28].any() and not filled[:, 33:].any()
    assert not filled[edges].any()  # the found edge itself is not "continued"
    np.testing.assert_array_equal(orientation, across)


def test_nothing_is_continued_beyond_the_longest_gap_or_outside_the_region() -> None:
    edges = np.zeros((200, 40), bool)
    edges[:20, 20] = True
    region = np.ones_like(edges)
    region[60:, :] = False
    filled, _ = continued_edges(edges, region, np.zeros(edges.shape, np.float32),
                                max_gap_px=30.0, direction_tolerance_deg=2.0)
    assert filled[25:49, 20].all()
    assert not filled[51:, :].any()
    assert not continued_edges(np.zeros_like(edges), region, np.zeros(edges.shape, np.float32),
                               30.0, 2.0)[0].any()


def dark_band(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Paper with a band of near-black ink (4 % albedo) across the whole page, 15 mm high:
    the fold's shading step on it is a few grey levels, below Canny's thresholds."""
    albedo = paper(x, y)
    albedo[(y > -10.0) & (y < 5.0)] = (0.04, 0.04, 0.045)
    return albedo


def test_the_fold_step_is_removed_where_it_crosses_dark_ink() -> None:
    scene = make_scene(fold, dark_band, directional)
    result = correct_shading(scene.image, scene.depth, ShadingOptions())
    assert result.applied == "lighting model and edges"
    col = round(scene.crease_col)
    ink_rows = np.arange(112, 164)  # y from 4 to -9 mm: in the ink, off its edges
    found = result.illumination_edges[ink_rows, col - 3:col + 4].any(axis=1)
    assert found.mean() > 0.9
    ratio = result.image[..., 1] / scene.control[..., 1]
    band = ratio[ink_rows]
    seam = np.abs(band[:, col - 2:col + 3].mean(axis=0) - 0.5 * (
        band[:, col - 8:col - 4].mean() + band[:, col + 5:col + 9].mean()))
    assert seam.max() < 0.02
