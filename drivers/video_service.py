"""The video camera driver process's device: frames streamed on request (paper Sec. 3).

``start`` makes the process push every frame its source delivers to the frames endpoint
(PUSH, so a slow receiver makes it wait rather than lose frames); ``stop`` ends the stream.
Each frame carries the driver's monotonic timestamp, the device's frame index, and how many
frames the device dropped before it. A frame that cannot be sent within ``SEND_TIMEOUT_MS``
(no receiver) is counted as dropped and its sequence number is skipped, so the receiver sees
the gap: nothing is lost silently.
"""

from __future__ import annotations

import logging
from typing import Any

import zmq

from drivers.video import DropCounter, FrameSource
from station.runtime.messages import FrameHeader, Sequencer
from station.runtime.sockets import Handler, close_socket, open_socket, push_frame

log = logging.getLogger(__name__)
SEND_TIMEOUT_MS = 1000
SEND_QUEUE_FRAMES = 300  # ten seconds of 30 fps frames may wait for the receiver


class VideoDevice:
    """Wraps a FrameSource for DriverService as camera ``camera`` of process ``name``."""

    def __init__(self, name: str, camera: str, source: FrameSource, frames_endpoint: str,
                 context: zmq.Context):
        self.name = name
        self.camera = camera
        self.source = source
        self.streaming = False
        self.sent = 0
        self.dropped_device = 0
        self.dropped_unsent = 0
        self._sequence = Sequencer()
        self._drops = DropCounter(source.fps, numbered=source.numbered)
        self.socket = open_socket(context, zmq.PUSH, frames_endpoint, bind=True)
        self.socket.sndhwm = SEND_QUEUE_FRAMES
        self.socket.sndtimeo = SEND_TIMEOUT_MS

    def handlers(self) -> dict[str, Handler]:
        return {"start": self.start, "stop": self.stop, "info": self.info,
                "identity": self.source.identity.as_dict}

    def start(self) -> dict[str, Any]:
        """Stream from the next frame on; frames the device queued while stopped are dropped
        (they were exposed before the request), and are not counted as drops."""
        self.source.drain()
        self.streaming = True
        self._drops = DropCounter(self.source.fps, numbered=self.source.numbered)
        return self.info()

    def stop(self) -> dict[str, Any]:
        self.streaming = False
        return self.info()

    def info(self) -> dict[str, Any]:
        return {"camera": self.camera, "width": self.source.width, "height": self.source.height,
                "fps": self.source.fps, "streaming": self.streaming}

    def idle_timeout(self) -> float:
        return 0.0 if self.streaming else 0.05

    def lost(self) -> str | None:
        return None  # a camera that stops delivering is seen by the sweep (no frames)

    def idle(self) -> None:
        if not self.streaming:
            return
        captured = self.source.read()
        dropped = self._drops.count(captured)
        self.dropped_device += dropped
        frame = captured.frame
        header = FrameHeader(source=self.name, seq=self._sequence(), camera=self.camera,
                             index=captured.index, timestamp=captured.timestamp,
                             height=frame.shape[0], width=frame.shape[1], dropped=dropped)
        try:
            push_frame(self.socket, header, frame)
            self.sent += 1
        except zmq.Again:
            self.dropped_unsent += 1
            log.warning("%s: frame %d not taken within %d ms: dropped", self.name,
                        captured.index, SEND_TIMEOUT_MS)

    def detail(self) -> dict[str, Any]:
        return {"device": self.source.name, "streaming": self.streaming, "sent": self.sent,
                "dropped_device": self.dropped_device, "dropped_unsent": self.dropped_unsent}

    def close(self) -> None:
        try:
            self.source.close()
        finally:
            close_socket(self.socket)
