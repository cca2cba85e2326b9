"""The sweep executor with fake drivers: laser off on every way out, pause and resume."""

from __future__ import annotations

import threading
import time
import uuid
from types import SimpleNamespace

import numpy as np
import pytest
import zmq

from sim.rig_cameras import video_cameras
from station.errors import SweepError
from station.messaging.messages import FrameHeader
from station.messaging.sockets import RemoteError, push_frame
from station.sweep_plan import (
    CaptureStill,
    Checkpoint,
    GrabBackground,
    Laser,
    Move,
    Settle,
    StreamStripes,
)
from station.sweep_run import RigClients, SweepRun


class FakeDriver:
    """Records requests; ``fail`` maps an operation to the error it raises."""

    def __init__(self, fail: dict[str, Exception] | None = None, payload: bytes | None = None):
        self.calls: list[tuple[str, dict]] = []
        self.fail = fail or {}
        self.payload = payload

    def call(self, op: str, timeout_s: float | None = None, **args):
        self.calls.append((op, args))
        if op in self.fail:
            raise self.fail[op]
        result = {"time": time.monotonic(), "moving": False, "filename": "still.png"}
        return SimpleNamespace(result=result), self.payload

    def close(self) -> None:
        pass


class FakeMonitor:
    def __init__(self) -> None:
        self.silent_sources: list[str] = []

    def poll(self, timeout_s: float = 0.0) -> None:
        pass

    def silent(self, sources, after_s=2.0, since=None):
        return list(self.silent_sources)


@pytest.fixture
def rig():
    context = zmq.Context.instance()
    frames = context.socket(zmq.PULL)
    frames.bind(f"inproc://frames-{uuid.uuid4().hex}")
    pantilt = FakeDriver()
    rig = RigClients(pantilt=pantilt, cameras={"left": FakeDriver(), "right": FakeDriver()},
                     still=FakeDriver(payload=b"\x89PNG..."), frames=frames,
                     monitor=FakeMonitor(), drivers=["driver-left"])
    yield rig
    frames.close()


def lasers(driver: FakeDriver) -> list[bool]:
    return [args["on"] for op, args in driver.calls if op == "laser"]


def test_a_failing_step_still_switches_the_laser_off(rig) -> None:
    rig.pantilt.fail["move"] = RemoteError("driver-pantilt: move failed: limit")
    run = SweepRun(rig, video_cameras(), 30.0)
    with pytest.raises(RemoteError, match="limit"):
        run.execute([Laser(True), Move(0.0, 5.0), CaptureStill()])
    assert lasers(rig.pantilt) == [True, False]
    assert [op for op, _ in rig.cameras["left"].calls] == ["start", "stop"]


def test_an_abort_or_a_silent_driver_ends_the_sweep_with_the_laser_off(rig) -> None:
    run = SweepRun(rig, video_cameras(), 30.0)
    run.abort.set()
    with pytest.raises(SweepError, match="aborted"):
        run.execute([Laser(True), Settle(0.01), CaptureStill()])
    rig.monitor.silent_sources = ["driver-left"]
    run = SweepRun(rig, video_cameras(), 30.0)
    with pytest.raises(SweepError, match="driver-left went silent"):
        run.execute([Laser(True), Settle(0.01), CaptureStill()])
    assert lasers(rig.pantilt)[-1] is False
    # A silent camera is not asked to stop.
    assert [op for op, _ in rig.cameras["left"].calls][-1] == "start"


def test_a_run_pauses_at_a_checkpoint_until_resumed(rig) -> None:
    seen = []
    run = SweepRun(rig, video_cameras(), 30.0, progress=seen.append)
    run.resume.clear()
    thread = threading.Thread(target=lambda: seen.append(run.execute(
        [Checkpoint("half way"), Laser(True), CaptureStill()])))
    thread.start()
    time.sleep(0.3)
    assert lasers(rig.pantilt) == [] and seen[0]["checkpoint"] == "half way"
    run.resume.set()
    thread.join(5)
    assert lasers(rig.pantilt) == [True, False]
    assert seen[-1].still == b"\x89PNG..."


def test_a_plan_without_a_still_is_an_error(rig) -> None:
    with pytest.raises(SweepError, match="without capturing the still"):
        SweepRun(rig, video_cameras(), 30.0).execute([Laser(False)])


class QueueingPantilt(FakeDriver):
    """A unit whose frames are all still queued when it reports that it has stopped: on each
    laser switch it pushes ``pairs`` stereo pairs exposed just after the switch, and after
    the stripes one pair exposed long after the unit stopped."""

    def __init__(self, endpoint: str, pairs: int, fps: float):
        super().__init__()
        self.push = zmq.Context.instance().socket(zmq.PUSH)
        self.push.connect(endpoint)
        self.pairs, self.fps, self.index = pairs, fps, 0

    def _push_pairs(self, start: float, count: int) -> None:
        for i in range(count):
            for side in ("left", "right"):
                header = FrameHeader(source=f"driver-{side}", seq=self.index, camera=side,
                                     index=self.index, timestamp=start + (i + 2) / self.fps,
                                     height=480, width=640)
                push_frame(self.push, header, np.zeros((480, 640), np.uint8))
            self.index += 1

    def call(self, op: str, timeout_s: float | None = None, **args):
        reply, payload = super().call(op, timeout_s, **args)
        if op == "laser":  # the pairs are exposed while the switch is confirmed
            self._push_pairs(reply.result["time"], self.pairs)
            time.sleep((self.pairs + 3) / self.fps)
        if op == "position":
            time.sleep((self.pairs + 5) / self.fps)  # every pair so far was exposed moving
            self._push_pairs(time.monotonic() + 10.0, 1)
        return reply, payload


def test_pairs_still_queued_when_the_unit_stops_are_all_processed(rig) -> None:
    fps = 1000.0
    rig.pantilt = QueueingPantilt(rig.frames.getsockopt_string(zmq.LAST_ENDPOINT), 12, fps)
    try:
        result = SweepRun(rig, video_cameras(), fps).execute(
            [Laser(False), GrabBackground(4), Laser(True), StreamStripes(12), CaptureStill()])
    finally:
        rig.pantilt.push.close()
    assert result.stats.pairs == 12
