"""A shading correction checks itself before it is used (processing.shading.self_check) and
falls back to a weaker one, or none, saying why (never worse than the input)."""

from __future__ import annotations

import numpy as np
import pytest
from test_shading_scenes import directional, fold, make_scene, paper, stripes, texture

from processing.shading import ShadingOptions, correct_shading, self_check
from processing.shading.self_check import (
    check_correction,
    check_crease_content,
    clipped_share,
    gain_range,
)


def page(value: float, shape=(40, 50)) -> np.ndarray:
    return np.full((*shape, 3), value, np.float32)


def test_clipping_is_counted_at_either_end_of_the_range() -> None:
    image = page(0.5)
    image[:4, :, 0] = 1.0  # 10 % of the page has a white channel
    image[-2:, :, :] = 0.001  # 5 % black
    mask = np.ones(image.shape[:2], bool)
    assert clipped_share(image, mask, white=True) == pytest.approx(0.1)
    assert clipped_share(image, mask, white=False) == pytest.approx(0.05)
    mask[:4] = False  # only the page counts
    assert clipped_share(image, mask, white=True) == 0.0


def test_a_correction_that_burns_highlights_or_spans_too_much_gain_is_refused() -> None:
    before, mask = page(0.8), np.ones((40, 50), bool)
    after = before.copy()
    after[:10] = 1.0  # a quarter of the page burnt to white
    why = check_correction(before, after, np.ones((40, 50)), mask)
    assert why == "it would clip 25.0 % of the page to white (the input: 0.0 %)"
    gain = np.ones((40, 50))
    gain[:20] = 10.0  # half the page brightened tenfold
    assert gain_range(gain, mask) == pytest.approx(10.0)
    why = check_correction(before, before, gain, mask)
    assert why is not None and "1:10.0" in why
    assert check_correction(before, before * 1.2, np.full((40, 50), 1.2), mask) is None


def test_a_fold_under_directional_light_passes_its_own_check() -> None:
    scene = make_scene(fold, texture, directional)
    result = correct_shading(scene.image, scene.depth, ShadingOptions())
    assert result.applied == "lighting model and edges" and result.review == []


def test_refused_corrections_fall_back_to_the_edges_then_to_none(monkeypatch) -> None:
    scene = make_scene(fold, texture, directional)
    monkeypatch.setattr(self_check, "MAX_GAIN_RANGE", 1.0)  # any change of brightness fails
    result = correct_shading(scene.image, scene.depth, ShadingOptions())
    assert result.applied == "none"
    np.testing.assert_array_equal(result.image, scene.image)
    assert [reason.split(":")[0] for reason in result.review] == [
        "the lighting model was not applied", "the edge correction was not applied"]
    assert not result.illumination_edges.any() and result.shading is None


def halftone(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Paper printed with a 0.6 mm checker of dark dots all over (a halftone), fold included."""
    albedo = paper(x, y)
    albedo[(np.floor(x / 0.6) + np.floor(y / 0.6)) % 2 == 0] = (0.1, 0.1, 0.12)
    return albedo


def test_the_share_of_crease_pixels_that_content_crosses_is_counted() -> None:
    at_creases = np.zeros((10, 10), bool)
    at_creases[:, 5] = True
    crossing = np.zeros((10, 10), bool)
    crossing[:5, 5] = True
    assert check_crease_content(at_creases, crossing) is None  # half: the creases' own win
    crossing[5, 5] = True
    why = check_crease_content(at_creases, crossing)
    assert why is not None and why.startswith("60 % of the edge pixels at its creases")
    assert check_crease_content(np.zeros((4, 4), bool), np.zeros((4, 4), bool)) is None


def test_the_edges_alone_are_not_trusted_where_a_fold_runs_through_a_halftone() -> None:
    """The paper's method alone: a fold through a halftone is left as it is and says why; a
    fold on paper that one printed line crosses is corrected."""
    dense = make_scene(fold, halftone, directional)
    result = correct_shading(dense.image, dense.depth, ShadingOptions(smooth=False))
    assert result.applied == "none"
    np.testing.assert_array_equal(result.image, dense.image)
    assert len(result.review) == 1 and "content crossing them" in result.review[0]
    plain = make_scene(fold, stripes, directional)
    corrected = correct_shading(plain.image, plain.depth, ShadingOptions(smooth=False))
    assert corrected.applied == "edges" and corrected.review == []


@pytest.mark.parametrize("scene", ["cover-oblique-fold", "cover-curl-pointlight",
                                   "ledger-oblique-fold-pointlight", "poster-oblique-fold"])
def test_content_the_lighting_model_can_take_for_shadow_is_never_made_worse(scene, tmp_path):
    """Content the lighting model can take for shadow (whole regions of deep black and burnt
    white): the restoration is at least as close to the unshaded page as its input was."""
    from bench.scene_bundles import make_bundle, read_rgb
    from processing.pipeline import RestoreOptions
    from sim.evaluation import gain_fitted, psnr
    from station.restoration.restore_bundle import restore_bundle

    bundle = make_bundle(scene, tmp_path, size=(768, 512))
    control, mask = bundle.control, bundle.mask
    still = read_rgb(bundle.path / "still.png")
    result = restore_bundle(bundle.path, tmp_path / "out", RestoreOptions(flatten=False))
    after = read_rgb(result.restored)
    before_db = psnr(gain_fitted(still, control, mask), control, mask)
    after_db = psnr(gain_fitted(after, control, mask), control, mask)
    assert after_db >= before_db - 0.1, (before_db, after_db)
