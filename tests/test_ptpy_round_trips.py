"""The project's PTP containers and datasets against ptpy, an independent implementation of
PTP (its construct definitions): ptpy reads what the project writes and the project reads what
ptpy writes, byte for byte where ptpy writes the same bytes."""

from __future__ import annotations

import dataclasses

import construct
import ptpy.ptp
import ptpy.transports.usb
import pytest

from drivers.ptp.container import (
    Container,
    ContainerType,
    ObjectInfo,
    OperationCode,
    iso_date_time,
    unpack_container,
)
from tests.test_camera_bodies import recorded_device_info
from tests.test_ptp_container import OBJECT_INFO


class PtpyUsb(ptpy.transports.usb.USBTransport, ptpy.ptp.PTP):
    """ptpy's USB container definitions and its PTP datasets, without a device."""


@pytest.fixture(scope="module")
def ptpy_defs() -> PtpyUsb:
    defs = object.__new__(PtpyUsb)
    defs._USBTransport__setup_constructors()
    return defs


def test_a_command_container_reads_the_same_both_ways(ptpy_defs):
    ours = Container.with_params(ContainerType.COMMAND, OperationCode.GetObject, 41,
                                 (0x91A0,)).pack()
    parsed = ptpy_defs._USBTransport__CommandTransaction.parse(ours)
    assert (parsed.Length, parsed.Type, parsed.OperationCode, parsed.TransactionID) == (
        16, "Command", "GetObject", 41)
    assert parsed.Payload == (0x91A0).to_bytes(4, "little")
    theirs = ptpy_defs._USBTransport__CommandTransaction.build(construct.Container(
        Type="Command", OperationCode="GetObject", TransactionID=41,
        Payload=(0x91A0).to_bytes(4, "little")))
    assert theirs == ours
    back = unpack_container(theirs)
    assert (back.code, back.transaction_id, back.params) == (OperationCode.GetObject, 41,
                                                             (0x91A0,))


def test_a_response_container_reads_the_same_both_ways(ptpy_defs):
    ours = Container.with_params(ContainerType.RESPONSE, 0x2001, 41, ()).pack()
    parsed = ptpy_defs._USBTransport__ResponseTransaction.parse(ours)
    assert (parsed.Type, parsed.ResponseCode, parsed.TransactionID) == ("Response", "OK", 41)
    theirs = ptpy_defs._USBTransport__ResponseTransaction.build(construct.Container(
        Type="Response", ResponseCode="OK", TransactionID=41, Payload=b""))
    assert theirs == ours


def test_the_recorded_eos_device_info_is_the_same_bytes_in_ptpy(ptpy_defs):
    info = recorded_device_info("canon-eos-600d")
    ours = info.pack()
    parsed = ptpy_defs._DeviceInfo.parse(ours)
    assert (parsed.Manufacturer, parsed.Model, parsed.DeviceVersion) == (
        "Canon Inc.", "Canon EOS 600D", "3-1.0.2")
    assert len(parsed.OperationsSupported) == len(info.operations_supported)
    assert ptpy_defs._DeviceInfo.build(parsed) == ours


def test_object_info_is_the_same_bytes_in_ptpy(ptpy_defs):
    """A Cyrillic file name and dates with tenths of a second, as ptpy writes them."""
    info = dataclasses.replace(OBJECT_INFO, modification_date=OBJECT_INFO.capture_date)
    ours = info.pack()
    parsed = ptpy_defs._ObjectInfo.parse(ours)
    assert (parsed.Filename, parsed.ImagePixWidth, parsed.ObjectCompressedSize) == (
        "Карта_01.TIF", 3072, 123456)
    assert parsed.CaptureDate.isoformat(timespec="milliseconds")[:21] == \
        iso_date_time(info.capture_date)
    assert ptpy_defs._ObjectInfo.build(parsed) == ours
    assert ObjectInfo.unpack(ptpy_defs._ObjectInfo.build(parsed)) == info
