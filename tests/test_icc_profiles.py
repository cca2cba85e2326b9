"""Masters in sRGB, Adobe RGB (1998) or eciRGB v2: the profiles carry the published colorants,
and littlecms (Pillow's ImageCms) converts a master back to sRGB with its embedded profile."""

from __future__ import annotations

import io
from datetime import datetime

import numpy as np
import pytest
import tifffile

from processing.icc_profile import SPACES, d50_colorants, from_srgb
from processing.tiff_writer import TiffProvenance, write_archival_tiff

ImageCms = pytest.importorskip("PIL.ImageCms", reason="Pillow (a dev dependency) checks profiles")
from PIL import Image  # noqa: E402

# sRGB colours well inside each space's gamut: greys, skin, sky, foliage, a saturated red
COLOURS = np.array([[0.5, 0.5, 0.5], [0.9, 0.9, 0.9], [0.1, 0.1, 0.1], [0.76, 0.59, 0.51],
                    [0.38, 0.48, 0.61], [0.34, 0.42, 0.26], [0.85, 0.15, 0.1]])


def test_adobe_rgb_colorants_are_the_published_ones() -> None:
    """Adobe RGB (1998) Color Image Encoding, Annex: the colorants adapted to D50."""
    np.testing.assert_allclose(d50_colorants("Adobe RGB (1998)"),
                               [[0.6097, 0.3111, 0.0195], [0.2053, 0.6257, 0.0609],
                                [0.1492, 0.0632, 0.7446]], atol=1.5e-3)


@pytest.mark.parametrize("space", list(SPACES))
def test_littlecms_takes_a_master_back_to_srgb_with_its_own_profile(tmp_path, space) -> None:
    pixels = np.repeat(COLOURS[None], 8, axis=0)  # (8, 7, 3) sRGB-encoded
    master = np.round(from_srgb(pixels, space) * 65535).astype(np.uint16)
    path = tmp_path / "master.tif"
    write_archival_tiff(path, master, 300.0, TiffProvenance("d", "s", datetime(2026, 12, 17)),
                        colour_space=space)
    with tifffile.TiffFile(path) as tif:
        profile = bytes(tif.pages[0].tags["InterColorProfile"].value)
    embedded = ImageCms.ImageCmsProfile(io.BytesIO(profile))
    assert space.split(" ")[0] in ImageCms.getProfileDescription(embedded)
    eight_bit = Image.fromarray(np.round(master / 257.0).astype(np.uint8), "RGB")
    back = ImageCms.profileToProfile(eight_bit, embedded, ImageCms.createProfile("sRGB"),
                                     renderingIntent=ImageCms.Intent.RELATIVE_COLORIMETRIC)
    restored = np.asarray(back, dtype=np.float64) / 255.0
    assert np.abs(restored - pixels).max() < 3.5 / 255
    if space != "sRGB":
        assert np.abs(master / 65535.0 - pixels).max() > 0.02  # really another encoding
