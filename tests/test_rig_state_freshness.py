"""A simulated camera draws the laser where the unit is at the frame's instant, even when the
rig's state writer is late (a busy machine): the reader waits for a sample as new as the
instant instead of extrapolating a stale one (sim.rig_state)."""

from __future__ import annotations

import time

import pytest

from sim.ptu_emulator import PtuState
from sim.rig_state import RigStateReader, RigStateWriter


def test_an_instant_after_the_latest_sample_waits_for_the_writer(tmp_path) -> None:
    created = time.monotonic()
    arrival = created + 0.1

    def unit(t: float) -> PtuState:  # slewing at 20 deg/s, then arrived at tilt 10 deg
        if t < arrival:
            return PtuState(0.0, 10.0 - 20.0 * (arrival - t), False, True)
        return PtuState(0.0, 10.0, True, False)

    path = tmp_path / "ptu.state"
    # Samples 0.3 s apart: the first one shows the unit still slewing, well short of 10 deg.
    with RigStateWriter(path, unit, period_s=0.3) as writer, \
            RigStateReader(path, sample_wait_s=60.0) as reader:
        first = reader.latest()
        if first.time >= arrival:
            pytest.skip("the writer's second sample came first (the first was overwritten)")
        assert first.moving and first.tilt_deg < 9.0
        state = reader.at(arrival + 0.05)  # after arrival, before any sample says so
        assert state.tilt_deg == pytest.approx(10.0) and state.laser_on and not state.moving
        writer.close()
        stopped = reader.at(time.monotonic() + 10.0)  # a stopped writer is not waited for
        assert stopped.tilt_deg == pytest.approx(10.0)
