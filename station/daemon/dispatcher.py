"""The job dispatcher of a station: workers take, renew and acknowledge jobs from the durable
queue (station.daemon.job_queue) through it, and workers on other machines also fetch bundles,
report their stages and send restorations back for delivery here.

It is served by the supervisor's control endpoint (``handlers``) and, when ``[dispatcher]`` is
configured, by a tcp endpoint of its own with CURVE keys (``remote_server``), which offers the
workers' operations only.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import zmq

from station.daemon.job_queue import Job, JobQueue, Scan
from station.formats.folder_transfer import pack_folder, unpack_folder
from station.runtime.config import StationConfig
from station.runtime.home import StationHome
from station.runtime.sockets import ControlServer, CurveKeys, Handler, StatusPublisher


class Dispatcher:
    """Jobs for workers, from the queue at ``home.queue``; remote workers' progress goes out
    on ``publisher``."""

    def __init__(self, home: StationHome, config: StationConfig, publisher: StatusPublisher):
        self.home = home
        self.config = config
        self.publisher = publisher
        self.queue = JobQueue(home.queue, lease_s=config.job_lease_s)
        self.sessions: dict[str, str] = {}  # worker session: the scan last handed to it
        self.stopping = False  # set while the station stops: no new jobs are handed out

    def handlers(self) -> dict[str, Handler]:
        """The operations of the station's own workers."""
        return {"take": self.take, "renew": self.renew, "done": self.done,
                "failed": self.failed}

    def remote_server(self, context: zmq.Context, source: str) -> ControlServer | None:
        """The endpoint for workers on other machines, if configured: the workers' operations
        and the transfers, CURVE-authenticated beyond the loopback interface."""
        remote = self.config.dispatcher
        if remote is None:
            return None
        curve = None if remote.curve_secret_file is None else CurveKeys(
            remote.curve_secret_file, clients_dir=remote.curve_clients_dir)
        return ControlServer(context, remote.bind, source, {
            **self.handlers(), "fetch": self.fetch, "deliver": self.deliver,
            "progress": self.progress}, curve=curve)

    def take(self, worker: str, session: str | None = None) -> dict[str, Any]:
        """The next job for ``worker``. A job already handed to this same worker process
        (``session``), whose reply it never received, is handed to it again rather than
        left to its lease; a job held under an earlier session (a worker that restarted)
        waits for its lease to expire, so it counts as a new attempt."""
        if self.stopping:
            return {}
        held = self.sessions.get(session) if session else None
        scan = self.queue.get(held) if held else None
        if scan is None or scan.state != "processing" or scan.worker != worker \
                or not self.queue.renew(scan.scan_id, worker):
            scan = self.queue.take(worker)
        if scan is None:
            return {}
        if session:
            self.sessions[session] = scan.scan_id
        return Job.of(scan).as_message()

    def _held(self, scan_id: str, worker: str) -> Scan:
        scan = self.queue.get(scan_id)
        if scan is None or scan.state != "processing" or scan.worker != worker:
            raise RuntimeError(f"scan {scan_id} is not being processed by {worker}")
        return scan

    def fetch(self, scan_id: str, worker: str) -> tuple[dict[str, Any], bytes]:
        """A remote worker's job's bundle, as one payload."""
        return {"scan_id": scan_id}, pack_folder(Path(self._held(scan_id, worker).bundle))

    def progress(self, scan_id: str, worker: str, stage: str, fraction: float
                 ) -> dict[str, Any]:
        """A remote worker's stage, published on the supervisor's status for the operator."""
        self._held(scan_id, worker)
        self.publisher.event("progress", scan_id=scan_id, worker=worker, stage=stage,
                             fraction=float(fraction))
        return {}

    def deliver(self, scan_id: str, worker: str, payload: memoryview) -> dict[str, Any]:
        """Bag a remote worker's restoration (station process's OUTDIR, as one payload) into
        the watch folder here, as a local worker would."""
        from station.daemon.delivery import deliver_to_watch_folder, failure_reason

        scan = self._held(scan_id, worker)
        work = self.home.root / "work" / f"{scan_id}.{worker}"
        shutil.rmtree(work, ignore_errors=True)
        try:
            restored = unpack_folder(payload, work, f"{worker}'s restoration of {scan_id}")
            bag = deliver_to_watch_folder(Job.of(scan), restored, self.home, self.config)
        except OSError as exc:  # the worker reports it as the job's reason
            raise RuntimeError(failure_reason(exc)) from None
        finally:
            shutil.rmtree(work, ignore_errors=True)
        self.queue.delivered(scan_id, bag)
        return {"bag": str(bag)}

    def renew(self, scan_id: str, worker: str) -> dict[str, Any]:
        return {"renewed": self.queue.renew(scan_id, worker)}

    def done(self, scan_id: str, worker: str, bag: str) -> dict[str, Any]:
        self.queue.delivered(scan_id, Path(bag))
        self._forget(scan_id)
        return {"state": "delivered"}

    def failed(self, scan_id: str, worker: str, reason: str) -> dict[str, Any]:
        self._forget(scan_id)
        return {"state": self.queue.attempt_failed(scan_id, worker, reason)}

    def _forget(self, scan_id: str) -> None:
        """The sessions that were handed ``scan_id``, now that its attempt has ended."""
        for session in [s for s, held in self.sessions.items() if held == scan_id]:
            del self.sessions[session]
