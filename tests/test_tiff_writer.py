"""Archival TIFF: resolution, provenance tags and a well-formed embedded sRGB profile."""

import struct
from datetime import datetime

import numpy as np
import pytest
import tifffile

from processing.colour_chart import srgb_decode
from processing.icc_profile import icc_profile
from processing.tiff_writer import TiffProvenance, quantize, write_archival_tiff


def test_tags_and_pixels_survive(tmp_path):
    image = (np.arange(4 * 5 * 4).reshape(4, 5, 4) * 1000).astype(np.uint16)
    path = tmp_path / "out.tif"
    when = datetime(2026, 1, 2, 3, 4, 5)
    write_archival_tiff(path, image, 400.0, TiffProvenance("what was done", "sw 1", when, "Ann"))
    with tifffile.TiffFile(path) as tif:
        page = tif.pages[0]
        np.testing.assert_array_equal(page.asarray(), image)
        tags = {tag.name: tag.value for tag in page.tags.values()}
    assert tags["XResolution"] == (400, 1) and tags["YResolution"] == (400, 1)
    assert int(tags["ResolutionUnit"]) == 2  # inch
    assert tags["ImageDescription"] == "what was done"
    assert tags["Software"] == "sw 1"
    assert tags["DateTime"] == "2026:01:02 03:04:05"
    assert tags["Artist"] == "Ann"
    assert tags["InterColorProfile"] == icc_profile("sRGB")


@pytest.mark.parametrize("text", ["Carte de l\u2019\u00cele d\u2019Ol\u00e9ron",
                                  "\u6771\u4eac\u90fd\u306e\u5730\u56f3",
                                  "\u062e\u0631\u064a\u0637\u0629 \u200f\u0645\u0635\u0631",
                                  "Zo\u00eb Ba\u0301rtfai \U0001f5fa"])
def test_any_unicode_title_and_artist_come_through_the_ascii_tags_faithfully(tmp_path, text):
    """The ASCII tags hold 7-bit ASCII that decodes back to the text exactly (a French title
    once failed every scan here); a lone surrogate, which UTF-8 cannot hold, too."""
    path = tmp_path / "out.tif"
    for title in (text, text + "\ud800"):
        write_archival_tiff(path, np.zeros((2, 2, 3), np.uint8), None,
                            TiffProvenance(f"Title: {title} \\ C:\\x", "sw",
                                           datetime(2026, 1, 1), title))
        with tifffile.TiffFile(path) as tif:
            tags = tif.pages[0].tags
            description, artist = tags["ImageDescription"].value, tags["Artist"].value
        assert description.isascii() and artist.isascii()
        assert description.encode().decode("unicode_escape") == f"Title: {title} \\ C:\\x"
        assert artist.encode().decode("unicode_escape") == title


def test_fractional_dpi_is_kept(tmp_path):
    path = tmp_path / "out.tif"
    write_archival_tiff(path, np.zeros((2, 2, 3), np.uint8), 333.5,
                        TiffProvenance("d", "s", datetime(2026, 1, 1)))
    with tifffile.TiffFile(path) as tif:
        num, den = tif.pages[0].tags["XResolution"].value
    assert num / den == pytest.approx(333.5)


def test_icc_profile_structure():
    profile = icc_profile("sRGB")
    assert struct.unpack(">I", profile[:4])[0] == len(profile)
    assert profile[12:24] == b"mntrRGB XYZ " and profile[36:40] == b"acsp"
    count = struct.unpack(">I", profile[128:132])[0]
    tags = {}
    for i in range(count):
        sig, offset, size = struct.unpack(">4sII", profile[132 + 12 * i: 144 + 12 * i])
        assert offset % 4 == 0 and offset + size <= len(profile)
        tags[sig] = profile[offset: offset + size]
    assert set(tags) >= {b"desc", b"wtpt", b"rXYZ", b"gXYZ", b"bXYZ", b"rTRC", b"gTRC", b"bTRC"}
    # the three primaries add up to the D50 white point, as an sRGB profile must
    xyz = np.array([[struct.unpack(">i", tags[k][8 + 4 * j: 12 + 4 * j])[0] / 65536
                     for j in range(3)] for k in (b"rXYZ", b"gXYZ", b"bXYZ")])
    np.testing.assert_allclose(xyz.sum(axis=0), [0.9642, 1.0, 0.8249], atol=2e-3)
    curve = np.frombuffer(tags[b"rTRC"][12:], ">u2") / 65535
    np.testing.assert_allclose(curve, srgb_decode(np.linspace(0, 1, len(curve))), atol=1e-4)
    # IEC 61966-2-1's colorants adapted to D50 (as published with the sRGB profile)
    np.testing.assert_allclose(xyz, [[0.4361, 0.2225, 0.0139], [0.3851, 0.7169, 0.0971],
                                     [0.1431, 0.0606, 0.7141]], atol=1.5e-3)


def test_quantize_rounds_and_clips():
    np.testing.assert_array_equal(quantize(np.array([-1.0, 0.5, 2.0]), 8), [0, 128, 255])
    assert quantize(np.array([1.0]), 16)[0] == 65535


def test_xmp_provenance_is_embedded_and_parses(tmp_path):
    import xml.etree.ElementTree as ET

    from processing.xmp_packet import XMP_TAG, xmp_packet

    when = datetime(2026, 12, 14, 12, 0, 0).astimezone()
    packet = xmp_packet(title="Map <1832> & more", identifier="scan-1", description="flattened",
                        software="scanstation 0.1.0", created=when, creator="J. Smith")
    path = tmp_path / "out.tif"
    write_archival_tiff(path, np.zeros((4, 4, 3), np.uint8), 300.0,
                        TiffProvenance("d", "s", when, "J. Smith", xmp=packet))
    with tifffile.TiffFile(path) as tif:
        stored = bytes(tif.pages[0].tags[XMP_TAG].value)
    assert stored == packet
    root = ET.fromstring(stored.decode("utf-8").split("?>", 1)[1].rsplit("<?xpacket", 1)[0])
    ns = {"dc": "http://purl.org/dc/elements/1.1/",
          "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
          "xmp": "http://ns.adobe.com/xap/1.0/"}
    description = root.find(".//rdf:Description", ns)
    assert description.find("dc:title/rdf:Alt/rdf:li", ns).text == "Map <1832> & more"
    assert description.find("dc:creator/rdf:Seq/rdf:li", ns).text == "J. Smith"
    assert description.find("xmp:CreatorTool", ns).text == "scanstation 0.1.0"


@pytest.mark.parametrize("compression", ["none", "lzw", "deflate"])
def test_masters_are_in_strips_of_a_few_hundred_kilobytes_and_read_back_exactly(tmp_path,
                                                                                compression):
    image = np.random.default_rng(1).integers(0, 65536, (1500, 2000, 3), dtype=np.uint16)
    image[:, :1000] = 40000  # something Deflate can shrink
    path = tmp_path / "master.tif"
    write_archival_tiff(path, image, 300.0, TiffProvenance("d", "s", datetime(2026, 12, 17)),
                        compression)
    with tifffile.TiffFile(path) as tif:
        page = tif.pages[0]
        assert np.array_equal(page.asarray(), image)
        assert page.rowsperstrip == 21  # 2000 px x 6 bytes a row: 21 rows in 256 KiB
        assert len(page.dataoffsets) == 72
        assert int(page.compression) == {"none": 1, "lzw": 5, "deflate": 8}[compression]
        if compression != "none":
            assert int(page.predictor) == 2
            assert sum(page.databytecounts) < 0.8 * image.nbytes
        else:
            assert max(page.databytecounts) <= 256 * 1024


def test_an_unknown_compression_is_refused(tmp_path):
    with pytest.raises(ValueError, match="compression must be one of none, lzw, deflate"):
        write_archival_tiff(tmp_path / "x.tif", np.zeros((4, 4, 3), np.uint8), None,
                            TiffProvenance("d", "s", datetime(2026, 12, 17)), "jpeg")
