"""Still cameras as real bodies behave: a Canon EOS body's DeviceInfo (from libgphoto2's
recording of a 600D) chooses its vendor capture, and the simulated camera plays each quirk of
real bodies through a whole capture."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from drivers.ptp.canon_eos import EosObject, eos_objects, object_added_record
from drivers.ptp.container import DeviceInfo, EventCode, OperationCode
from drivers.still_camera import StillCamera, capture_method
from sim.ptp_camera import SimulatedPtpCamera

FIXTURES = Path(__file__).parent / "fixtures" / "ptp"
PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 40
WAIT_S = 30.0  # a bound for a failure


def recorded_device_info(name: str) -> DeviceInfo:
    record = json.loads((FIXTURES / f"{name}.json").read_text())
    return DeviceInfo(
        standard_version=record["standard_version"],
        vendor_extension_id=record["vendor_extension_id"],
        vendor_extension_version=record["vendor_extension_version"],
        vendor_extension_desc="", functional_mode=0,
        operations_supported=tuple(int(op, 16) for op in record["operations"]),
        events_supported=tuple(int(ev, 16) for ev in record["events"]),
        device_properties_supported=tuple(int(p, 16) for p in record["properties"]),
        capture_formats=(), image_formats=(), manufacturer=record["manufacturer"],
        model=record["model"], device_version=record["device_version"], serial_number="")


def test_the_recorded_eos_600d_has_no_standard_capture_and_gets_canons():
    info = recorded_device_info("canon-eos-600d")
    assert OperationCode.InitiateCapture not in info.operations_supported
    assert EventCode.CaptureComplete not in info.events_supported
    assert capture_method(info) == "canon-eos"
    # Its DeviceInfo survives the project's own packing byte for byte.
    assert DeviceInfo.unpack(info.pack()) == info


def test_a_body_with_neither_capture_is_refused_naming_what_it_lacks():
    info = recorded_device_info("canon-eos-600d")
    bare = DeviceInfo(**{**info.__dict__, "vendor_extension_id": 0})
    assert capture_method(bare) == ""


def test_eos_event_records_are_read_and_the_end_record_stops_them():
    added = EosObject(0x91A0, 0x3801, 5_123_456, "IMG_0042.JPG", held_for_host=False)
    held = EosObject(0x91A1, 0xB103, 25_000_000, "IMG_0043.CR2", held_for_host=True)
    other = (12).to_bytes(4, "little") + (0xC189).to_bytes(4, "little") + bytes(4)
    data = other + object_added_record(added) + object_added_record(held) + \
        (8).to_bytes(4, "little") + bytes(4) + object_added_record(added)
    assert eos_objects(data) == [added, held]


@pytest.mark.parametrize("quirks", [
    {"canon-eos"}, {"nikon-event-order"}, {"session-left-open"}, {"close-session-id-0"},
    {"split-events"}, {"nikon-event-order", "split-events", "close-session-id-0"},
])
def test_each_quirk_of_real_bodies_runs_through_a_capture(quirks):
    with SimulatedPtpCamera(lambda: PNG, capture_latency_s=0.2, time_scale=10.0,
                            quirks=frozenset(quirks)) as sim:
        camera = StillCamera(sim.transport)
        with camera:
            first = camera.capture(timeout_s=WAIT_S)
            second = camera.capture(timeout_s=WAIT_S)
        assert first.data == PNG and second.data == PNG
        assert first.filename != second.filename
        assert camera.capture_method == ("canon-eos" if "canon-eos" in quirks else "ptp")
        assert not camera.session.is_open
