"""`station orchestrator`: the sweep orchestrator as a long-running station process.

It answers ``scan`` requests (from `station scan`) at once with the new scan's id, records the
scan in the job queue as ``scanning``, and runs the sweep in a thread while it goes on serving
requests and heartbeats. A finished sweep's bundle goes to ``HOME/bundles/<scan_id>`` and the
scan is queued for the workers; a failed sweep marks the scan failed with its reason. Scans
left ``scanning`` by an orchestrator that died are marked failed when it starts again; on a
stop, a sweep in progress is aborted (laser off) and its scan marked failed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from typing import Any

import zmq

from station.daemon.job_queue import JobQueue
from station.runtime.config import StationConfig
from station.runtime.home import SUPERVISOR, StationHome
from station.runtime.lifecycle import running
from station.runtime.sockets import ControlServer, StatusPublisher
from station.sweep.scan import scan_to_bundle

log = logging.getLogger(__name__)
NAME = "orchestrator"
LOOP_STALL_S = 2.0  # a main loop that has not turned for this long sends no heartbeats
ANSWERS_KEPT = 100  # scan requests remembered, so that one sent again starts no second scan


def record_failure(queue: JobQueue, scan_id: str, reason: str, attempts: int = 5,
                   wait_s: float = 1.0) -> None:
    """Mark the scan failed with ``reason``, trying again ``attempts`` times ``wait_s`` apart
    while the queue cannot be written (a full disk, a locked database); then the error."""
    for attempt in range(attempts):
        try:
            queue.fail(scan_id, reason)
            return
        except Exception as exc:
            if attempt == attempts - 1:
                raise
            log.warning("scan %s: cannot record its failure yet (%s); trying again", scan_id,
                        exc)
            time.sleep(wait_s)


class Orchestrator:
    """Scan requests in, bundles into the queue."""

    def __init__(self, home: StationHome, config: StationConfig):
        self.home = home
        self.config = config
        self.queue = JobQueue(home.queue)
        self.stopping = threading.Event()
        self.current: str | None = None
        self.answered: OrderedDict[str, dict[str, Any]] = OrderedDict()  # request id: answer
        self._thread: threading.Thread | None = None
        self._last_turn = time.monotonic()  # of the main loop, whose turns the heartbeats follow
        context = zmq.Context.instance()
        self.publisher = StatusPublisher(context, home.endpoint(NAME, "status"), NAME)
        self.server = ControlServer(context, home.endpoint(NAME, "control"), NAME,
                                    {"scan": self.scan, "state": self.state,
                                     "shutdown": self.shutdown})
        for scan in self.queue.scans():
            if scan.state == "scanning":
                self.queue.fail(scan.scan_id, "the orchestrator stopped during the sweep")

    def scan(self, title: str, operator: str | None = None, notes: str | None = None,
             request: str | None = None) -> dict[str, Any]:
        """Start a scan. ``request`` is the caller's id for this request: a request sent again
        (its reply was lost) gets the first one's answer instead of a second scan."""
        if request is not None and request in self.answered:
            return self.answered[request]
        if self.current is not None:
            raise RuntimeError(f"scan {self.current} is still sweeping; try again when it ends")
        scan_id = self.queue.new_scan(title, operator, notes)
        self.current = scan_id
        self._thread = threading.Thread(target=self._sweep, args=(scan_id, title, operator,
                                                                  notes), daemon=True)
        self._thread.start()
        answer = {"scan_id": scan_id, "state": "scanning"}
        if request is not None:
            self.answered[request] = answer
            while len(self.answered) > ANSWERS_KEPT:
                self.answered.popitem(last=False)
        return answer

    def _sweep(self, scan_id: str, title: str, operator: str | None, notes: str | None) -> None:
        bundle = self.home.root / "bundles" / scan_id
        try:
            with JobQueue(self.home.queue) as queue:  # this thread's own connection
                try:
                    log.info("scan %s: sweeping", scan_id)
                    swept = scan_to_bundle(self.config, self.home, self.publisher,
                                           scan_id=scan_id, title=title, output=bundle,
                                           abort=self.stopping, operator=operator, notes=notes,
                                           also_watched=(SUPERVISOR,))
                    queue.enqueue(scan_id, bundle)
                    log.info("scan %s: queued; %s", scan_id, ", ".join(
                        f"{key} {value}" for key, value in swept.items() if key != "bundle"))
                except Exception as exc:  # any sweep failure is the scan's reason
                    log.error("scan %s failed: %s", scan_id, exc)
                    record_failure(queue, scan_id, f"sweep failed: {exc}")
        except Exception:  # the queue cannot be opened or written: the next start marks the
            log.exception("scan %s: its end could not be recorded", scan_id)  # scan failed
        finally:
            self.current = None

    def state(self) -> dict[str, Any]:
        return {"scanning": self.current}

    def shutdown(self) -> dict[str, Any]:
        self.stopping.set()
        return {"stopping": True}

    def run(self) -> None:
        try:
            with running(self.publisher, self.stopping.set,
                         alive=lambda: time.monotonic() - self._last_turn < LOOP_STALL_S
                         ) as watchdog:
                while not self.stopping.is_set():
                    self._last_turn = time.monotonic()
                    watchdog.ping()
                    self.publisher.detail = {"scanning": self.current}
                    self.server.serve_one(0.1)
                if self._thread is not None:
                    self._thread.join()  # a sweep in progress is aborted (laser off) first
        finally:
            self.server.close()
            self.queue.close()
