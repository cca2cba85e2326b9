"""The fold-seam measure against the flat truth: content is not a seam, a line of pixels
brighter along a fold is, at any fold direction."""

import cv2
import numpy as np
import pytest

from sim.fold_seams import fold_seam, placed_truth, shading_against_truth

SIZE = (300, 400)  # rows, columns


def checkerboard(square: int = 25, dark: float = 0.08) -> np.ndarray:
    rows, cols = np.indices(SIZE)
    light = ((rows // square + cols // square) % 2) == 0
    grey = np.where(light, 0.85, dark)
    return np.repeat(grey[..., None], 3, axis=2) * np.array([1.0, 0.95, 0.8])


def output_of(truth: np.ndarray, seam: float, direction_deg: float, at_px: float,
              noise: float = 0.004, seed: int = 3) -> np.ndarray:
    """The truth lit by a smooth gradient, a line one pixel wide along a fold made ``seam``
    times brighter, and sensor noise."""
    rows, cols = np.indices(SIZE)
    phi = np.radians(direction_deg)
    s = cols * np.cos(phi) + rows * np.sin(phi)
    shading = 0.7 + 0.2 * cols / SIZE[1]
    shading = shading * np.where(np.abs(s - at_px) < 0.5, seam, 1.0)
    noisy = truth * shading[..., None] + np.random.default_rng(seed).normal(0, noise, truth.shape)
    return noisy


@pytest.mark.parametrize("direction_deg", [0.0, 30.0])
def test_content_alone_is_no_seam_and_a_bright_line_along_the_fold_is(direction_deg):
    truth = checkerboard()
    page = np.ones(SIZE, bool)
    fold = 212.0  # inside a column of squares
    for seam, expect_seam in ((1.0, False), (1.04, True)):
        shading, usable = shading_against_truth(output_of(truth, seam, direction_deg, fold),
                                                truth, page)
        value = fold_seam(shading, usable, [fold], direction_deg, reach_px=3.0)
        assert (value.sigmas > 6.0) is expect_seam, (seam, value)
        if not expect_seam:
            assert value.sigmas < 4.5
        else:  # a 4 % brighter line, diluted along an oblique fold by the one-pixel bins
            assert value.percent == pytest.approx(4.0 if direction_deg == 0 else 2.0, rel=0.5)


def test_shading_varying_along_a_fold_is_no_seam_where_content_edges_hide_part_of_it():
    """Next to the fold a content edge runs along it over most of the page's height, so only
    the rows above and below it can be measured right at the fold; the shading changes down
    the page. Comparing each pixel with its own row's neighbours sees no seam there, where
    means over different rows would."""
    rows, cols = np.indices(SIZE)
    fold = 200.0
    grey = np.where((cols >= fold + 2) & (rows >= 40) & (rows < 260), 0.3, 0.85)
    truth = np.repeat(grey[..., None], 3, axis=2)
    shading = 0.8 + 0.15 * (rows / SIZE[0]) ** 2
    output = truth * shading[..., None]
    output += np.random.default_rng(5).normal(0, 0.004, output.shape)
    measured, usable = shading_against_truth(output, truth, np.ones(SIZE, bool))
    assert not usable[100, int(fold) - 1:int(fold) + 5].any()  # the content edge is left out
    assert fold_seam(measured, usable, [fold], 0.0, reach_px=3.0).sigmas < 4.5


def test_the_truth_is_placed_on_the_output_to_a_tenth_of_a_pixel():
    truth = checkerboard(square=20)[:200, :300].astype(np.float32)
    at = (41.3, 27.6)
    move = np.float64([[1, 0, at[0]], [0, 1, at[1]]])
    output = cv2.warpAffine(truth, move, SIZE[::-1], flags=cv2.INTER_LINEAR,
                            borderValue=(1.0, 1.0, 1.0))  # the truth at its true place
    alpha = np.zeros(SIZE)
    alpha[30:220, 45:335] = 1.0
    grey = output.mean(axis=2)
    found, corner = placed_truth(truth, grey, alpha, (at[0] + 1.4, at[1] - 0.8))
    inside = alpha > 0
    assert np.abs(found - output)[inside].mean() < 0.01
    assert corner == pytest.approx(at, abs=0.1)
