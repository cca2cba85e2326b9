"""Device identities as the devices report them: a V4L2 camera from a sysfs tree laid out as
the kernel's, a PTP camera's DeviceInfo, a PTU's version reply, PTP dates."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from drivers.device_identity import ptu_identity, v4l2_identity
from drivers.ptp.container import iso_date_time
from station.formats.device_record import DeviceIdentity


def kernel_tree(root: Path) -> Path:
    """/dev/v4l/by-id/... -> /dev/video2, and sysfs for video2 on a UVC camera's interface
    1-1.4:1.0 of USB device 1-1.4 (as /sys/class/video4linux links into /sys/devices)."""
    dev = root / "dev"
    (dev / "v4l" / "by-id").mkdir(parents=True)
    (dev / "video2").touch()
    by_id = dev / "v4l" / "by-id" / "usb-046d_HD_Pro_Webcam_C920_A1B2C3D4-video-index0"
    os.symlink(dev / "video2", by_id)
    usb = root / "sys" / "devices" / "pci0000:00" / "usb1" / "1-1" / "1-1.4"
    interface = usb / "1-1.4:1.0"
    node = interface / "video4linux" / "video2"
    node.mkdir(parents=True)
    (node / "name").write_text("HD Pro Webcam C920\n")
    for name, value in {"idVendor": "046d", "idProduct": "082d", "manufacturer": "Logitech",
                        "product": "HD Pro Webcam C920", "serial": "A1B2C3D4",
                        "bcdDevice": "0011"}.items():
        (usb / name).write_text(value + "\n")
    (root / "sys" / "devices" / "pci0000:00" / "usb1" / "idVendor").write_text("1d6b\n")
    classes = root / "sys" / "class" / "video4linux"
    classes.mkdir(parents=True)
    os.symlink(node, classes / "video2")
    os.symlink(interface, node / "device")
    return by_id


def test_a_v4l2_camera_is_named_by_the_usb_device_above_its_node(tmp_path):
    by_id = kernel_tree(tmp_path)
    identity = v4l2_identity(by_id, tmp_path / "sys")
    assert identity == DeviceIdentity("Logitech", "HD Pro Webcam C920", "A1B2C3D4", "0.11")
    assert identity.line() == "Logitech HD Pro Webcam C920, serial A1B2C3D4, firmware 0.11"


def test_a_camera_sysfs_does_not_know_is_unidentified(tmp_path):
    assert v4l2_identity(tmp_path / "video9", tmp_path).as_dict() == {}
    assert DeviceIdentity().line() == "unidentified"


@pytest.mark.parametrize("reply, expected", [
    ("Pan-Tilt Controller v2.14.0, (C)1988-2006 DPerception, Inc., All Rights Reserved",
     DeviceIdentity("Directed Perception", "Pan-Tilt Controller", "", "2.14.0")),
    ("PTU-D48 E Series Version 3.2.1 FLIR", DeviceIdentity("FLIR", "PTU-D48 E Series", "",
                                                           "3.2.1")),
    ("a controller of some kind", DeviceIdentity(model="a controller of some kind")),
])
def test_a_ptu_is_named_by_its_version_reply(reply, expected):
    assert ptu_identity(reply) == expected


@pytest.mark.parametrize("text, iso", [
    ("20260101T120000", "2026-01-01T12:00:00"),
    ("20261217T183005.3", "2026-12-17T18:30:05.3"),
    ("20261217T183005Z", "2026-12-17T18:30:05Z"),
    ("20261217T183005+0100", "2026-12-17T18:30:05+01:00"),
    ("", None), ("yesterday", None),
])
def test_ptp_dates_become_iso_8601(text, iso):
    assert iso_date_time(text) == iso
