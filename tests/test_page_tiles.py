"""The restored page in Deep Zoom tiles for the web console: levels and tile boxes with known
answers, and a master in another colour space shown in sRGB."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import tifffile

from processing.icc_profile import from_srgb, icc_profile, space_of_profile
from station.console.web.page_tiles import (
    PageTiles,
    dzi_descriptor,
    level_size,
    max_level,
    tile_box,
)


@pytest.mark.parametrize(("size", "level"), [((1, 1), 0), ((2, 1), 1), ((256, 100), 8),
                                             ((257, 100), 9), ((6000, 4000), 13)])
def test_the_deepest_level_holds_the_full_size(size, level) -> None:
    assert max_level(*size) == level
    assert level_size(*size, level) == size
    assert level_size(*size, 0) == (1, 1)


def test_levels_halve_rounding_up_and_tiles_overlap_their_neighbours() -> None:
    assert level_size(6000, 4000, 12) == (3000, 2000)
    assert level_size(6000, 4000, 11) == (1500, 1000)
    assert level_size(1001, 601, 9) == (501, 301)
    assert tile_box(6000, 4000, 13, 0, 0) == (0, 0, 257, 257)
    assert tile_box(6000, 4000, 13, 1, 2) == (255, 511, 513, 769)
    assert tile_box(6000, 4000, 13, 23, 15) == (5887, 3839, 6000, 4000)  # the last, clipped
    assert tile_box(6000, 4000, 13, 24, 0) is None
    assert tile_box(6000, 4000, 14, 0, 0) is None and tile_box(6000, 4000, 13, -1, 0) is None
    assert 'Width="6000" Height="4000"' in dzi_descriptor(6000, 4000)


def test_a_master_in_adobe_rgb_is_shown_in_srgb(tmp_path) -> None:
    srgb = np.array([0.2, 0.6, 0.35], np.float32)
    adobe = from_srgb(srgb[None, None, :], "Adobe RGB (1998)")[0, 0]
    assert np.abs(adobe - srgb).max() > 0.03  # the two encodings differ
    master = tmp_path / "restored.tif"
    pixels = np.broadcast_to(np.round(adobe * 65535).astype(np.uint16), (300, 400, 3))
    tifffile.imwrite(master, np.ascontiguousarray(pixels), photometric="rgb",
                     iccprofile=icc_profile("Adobe RGB (1998)"))
    tiles = PageTiles()
    assert tiles.size(master) == (400, 300)
    jpeg = tiles.tile(master, max_level(400, 300), 0, 0)
    shown = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR),
                         cv2.COLOR_BGR2RGB)
    np.testing.assert_allclose(shown[100, 100] / 255.0, srgb, atol=3 / 255)
    assert space_of_profile(icc_profile("eciRGB v2")) == "eciRGB v2"
    assert space_of_profile(None) == "sRGB" and space_of_profile(b"other") == "sRGB"
