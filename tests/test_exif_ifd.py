"""The Exif IFD appended to a master: bytes as TIFF 6 lays them out, read back by tifffile."""

from __future__ import annotations

import struct
from datetime import UTC, datetime, timedelta, timezone

import numpy as np
import tifffile

from processing.exif_ifd import ASCII, SHORT, UNDEFINED, exif_entries, ifd_bytes
from processing.tiff_writer import TiffProvenance, write_archival_tiff
from processing.xmp_packet import CameraRecord


def test_an_ifd_lays_out_inline_and_offset_values_in_either_byte_order() -> None:
    entries = [(0x9000, UNDEFINED, b"0232"), (0x9003, ASCII, b"2026:12:17 18:00:05\0"),
               (0xA001, SHORT, 1)]
    for order in ("<", ">"):
        data = ifd_bytes(entries, 100, order)
        assert struct.unpack(order + "H", data[:2]) == (3,)
        tag, kind, count = struct.unpack(order + "HHI", data[2:10])
        assert (tag, kind, count, data[10:14]) == (0x9000, UNDEFINED, 4, b"0232")
        tag, kind, count, at = struct.unpack(order + "HHII", data[14:26])
        assert (tag, kind, count) == (0x9003, ASCII, 20)
        assert at == 100 + 2 + 3 * 12 + 4  # right after the next-IFD offset
        assert data[at - 100:at - 100 + 20] == b"2026:12:17 18:00:05\0"
        tag, kind, count, value = struct.unpack(order + "HHIH", data[26:36])
        assert (tag, kind, count, value) == (0xA001, SHORT, 1, 1)
        assert struct.unpack(order + "I", data[38:42]) == (0,)  # no next IFD


def test_the_capture_time_keeps_its_zone_and_a_naive_one_has_none() -> None:
    zoned = dict((tag, value) for tag, _, value in exif_entries(
        "2026-12-17T18:00:05+05:30", "", datetime(2026, 12, 17, 20, tzinfo=UTC)))
    assert zoned[0x9003] == b"2026:12:17 18:00:05\0"
    assert zoned[0x9011] == b"+05:30\0" and zoned[0x9010] == b"+00:00\0"
    naive = dict((tag, value) for tag, _, value in exif_entries(
        "2026-12-17T18:00:05", "", datetime(2026, 12, 17, 20)))
    assert 0x9011 not in naive and 0x9010 not in naive and 0x9003 in naive


def test_a_master_carries_the_cameras_exif(tmp_path) -> None:
    camera = CameraRecord(make="Nikon Corporation", model="Nikon D850", serial="3012345",
                          captured="2026-12-17T18:00:05-03:00")
    when = datetime(2026, 12, 17, 22, 1, tzinfo=timezone(timedelta(hours=1)))
    path = tmp_path / "master.tif"
    image = np.arange(60 * 40 * 3, dtype=np.uint16).reshape(40, 60, 3)
    write_archival_tiff(path, image, 300.0, TiffProvenance("d", "s", when, camera=camera),
                        "deflate")
    with tifffile.TiffFile(path) as tif:
        page = tif.pages[0]
        assert np.array_equal(page.asarray(), image)
        exif = page.tags["ExifTag"].value
        assert page.tags["Make"].value == "Nikon Corporation"
    assert exif["DateTimeOriginal"] == "2026:12:17 18:00:05"
    assert exif["OffsetTimeOriginal"] == "-03:00" and exif["OffsetTime"] == "+01:00"
    assert exif["BodySerialNumber"] == "3012345" and exif["ColorSpace"] == 1
    assert exif["ExifVersion"] == "0232" and exif["FlashpixVersion"] == "0100"
