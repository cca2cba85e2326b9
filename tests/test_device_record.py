"""The devices that made a scan, as they reported themselves, in the bag's bag-info.txt and in
the restored TIFF (baseline Make and Model tags, XMP)."""

from __future__ import annotations

from datetime import datetime

import numpy as np
import tifffile

from processing.tiff_writer import TiffProvenance, write_archival_tiff
from processing.xmp_packet import xmp_packet
from station.formats.bag import bag_info
from station.restoration.restore_bundle import still_camera_record

SCAN = {"scan_id": "scan-1", "title": "Carte de l'Île", "created": "2026-12-17T18:00:00+00:00",
        "devices": {"still": {"make": "Canon Inc.", "model": "Canon EOS 600D",
                              "serial": "0123456789", "firmware": "3-1.0.2"},
                    "left": {"make": "Logitech", "model": "HD Pro Webcam C920",
                             "serial": "A1B2C3D4", "firmware": "0.11"},
                    "right": {},
                    "pantilt": {"make": "Directed Perception", "model": "Pan-Tilt Controller",
                                "firmware": "2.14.0"}},
        "still_captured": "2026-12-17T18:00:05"}


def test_bag_info_names_every_device_and_the_cameras_capture_time():
    info = bag_info(SCAN)
    assert info["Still-Camera"] == "Canon Inc. Canon EOS 600D, serial 0123456789, firmware 3-1.0.2"
    assert info["Video-Camera-Left"] == ("Logitech HD Pro Webcam C920, serial A1B2C3D4, "
                                         "firmware 0.11")
    assert info["Video-Camera-Right"] == "unidentified"
    assert info["Pan-Tilt-Unit"] == "Directed Perception Pan-Tilt Controller, firmware 2.14.0"
    assert info["Still-Captured"] == "2026-12-17T18:00:05"
    bare = bag_info({"scan_id": "s", "title": "t"})
    assert not {"Still-Camera", "Pan-Tilt-Unit", "Still-Captured"} & set(bare)


def test_the_tiff_says_which_camera_captured_the_page_and_when(tmp_path):
    camera = still_camera_record(SCAN)
    assert camera is not None and camera.model == "Canon EOS 600D"
    when = datetime(2026, 12, 17, 18, 1)
    packet = xmp_packet(title=SCAN["title"], identifier="scan-1", description="d",
                        software="s", created=when, camera=camera)
    path = tmp_path / "restored.tif"
    write_archival_tiff(path, np.zeros((4, 4, 3), np.uint8), 300.0,
                        TiffProvenance("d", "s", when, xmp=packet, camera=camera))
    with tifffile.TiffFile(path) as tiff:
        tags = tiff.pages[0].tags
        assert tags["Make"].value == "Canon Inc." and tags["Model"].value == "Canon EOS 600D"
        xmp = tags["XMP"].value.decode()
    assert "<tiff:Model>Canon EOS 600D</tiff:Model>" in xmp
    assert "<exifEX:BodySerialNumber>0123456789</exifEX:BodySerialNumber>" in xmp
    assert "<exif:DateTimeOriginal>2026-12-17T18:00:05</exif:DateTimeOriginal>" in xmp
    assert still_camera_record({"scan_id": "s", "title": "t"}) is None
