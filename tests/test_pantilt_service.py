"""The pan/tilt driver process's device against the emulated unit: the laser's lease."""

from __future__ import annotations

import time

import pytest

from drivers.pantilt import PanTiltUnit
from drivers.pantilt_service import PanTiltDevice
from sim.ptu_emulator import PtuEmulator


@pytest.fixture
def device():
    with PtuEmulator(time_scale=20.0) as emulator:
        unit = PanTiltUnit(emulator.port)
        device = PanTiltDevice(unit, default_lease_s=0.3)
        yield device, emulator
        device.close()


def test_the_laser_goes_off_when_its_lease_runs_out(device) -> None:
    device, emulator = device
    assert device.laser(True)["laser"] == "on" and emulator.state().laser_on
    device.idle()
    assert emulator.state().laser_on  # within the lease
    time.sleep(0.35)
    device.idle()
    assert not emulator.state().laser_on and device.detail()["laser"] == "off"


def test_renewing_the_lease_keeps_the_laser_on(device) -> None:
    device, emulator = device
    for _ in range(4):
        device.laser(True, lease_s=0.2)
        time.sleep(0.1)
        device.idle()
    assert emulator.state().laser_on
    with pytest.raises(ValueError, match="lease_s"):
        device.laser(True, lease_s=0)


def test_moves_do_not_block_and_closing_switches_the_laser_off(device) -> None:
    device, emulator = device
    device.move(0.0, 5.0)
    assert device.position()["moving"]
    deadline = time.monotonic() + 10
    while device.position()["moving"] and time.monotonic() < deadline:
        time.sleep(0.02)
    assert device.position()["tilt_deg"] == pytest.approx(5.0, abs=0.06)
    device.laser(True)
    device.close()
    assert not emulator.state().laser_on
