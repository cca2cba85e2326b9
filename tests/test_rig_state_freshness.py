"""A simulated camera draws the laser where the unit is at the frame's instant, even when the
rig's state writer is late (a busy machine): the reader waits for a sample as new as the
instant instead of extrapolating a stale one (sim.rig_state).

The writer and the reader run on a fake clock, so the writer is late exactly as long as the
test keeps the clock still, however the machine schedules them."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import pytest

from sim.ptu_emulator import PtuState
from sim.rig_state import RigStateReader, RigStateWriter


def test_an_instant_after_the_latest_sample_waits_for_the_writer(tmp_path, clock) -> None:
    arrival = clock() + 0.1

    def unit(t: float) -> PtuState:  # slewing at 20 deg/s, then arrived at tilt 10 deg
        if t < arrival:
            return PtuState(0.0, 10.0 - 20.0 * (arrival - t), False, True)
        return PtuState(0.0, 10.0, True, False)

    waiting = threading.Event()

    def reader_clock() -> float:  # the reader looks at it only while it waits for a sample
        waiting.set()
        return clock()

    path = tmp_path / "ptu.state"
    with RigStateWriter(path, unit, clock=clock) as writer, \
            RigStateReader(path, sample_wait_s=60.0, clock=reader_clock) as reader, \
            ThreadPoolExecutor(1) as pool:
        first = reader.latest()  # the writer's first sample, taken when it started
        assert first.time < arrival and first.moving and first.tilt_deg == pytest.approx(8.0)
        asked = pool.submit(reader.at, arrival + 0.05)  # after arrival, before any sample says so
        assert waiting.wait(60) and not asked.done()
        clock.advance(0.2)  # the late writer's next sample: the unit has arrived
        state = asked.result(timeout=60)
        assert state.tilt_deg == pytest.approx(10.0) and state.laser_on and not state.moving
        writer.close()
        clock.advance(1.0)  # no sample for a second: the writer has stopped
        stopped = reader.at(clock() + 10.0)  # a stopped writer is not waited for
        assert stopped.tilt_deg == pytest.approx(10.0)
