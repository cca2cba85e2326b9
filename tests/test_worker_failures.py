"""Whatever a bundle makes the restoration raise, the job fails with its reason and the worker
goes on (no crash loop); its traceback is in the worker's log."""

from __future__ import annotations

import logging

import pytest

from processing.errors import InputError
from station.daemon.job_queue import Job
from station.daemon.worker import Worker
from station.runtime.config import simulated_config
from station.runtime.home import StationHome

JOB = Job(scan_id="20261217T000000-0000abcd", title="Map", operator=None, notes=None,
          created="2026-12-17T00:00:00Z", bundle="/nonexistent/bundle", attempts=1)


@pytest.mark.parametrize(("error", "reason"), [
    (RecursionError("maximum recursion depth exceeded"),
     "internal error: RecursionError: maximum recursion depth exceeded (traceback in the log "
     "of worker-1)"),
    (InputError("scan.json", "title must be a string"), "scan.json: title must be a string"),
    (MemoryError(), "internal error: MemoryError (traceback in the log of worker-1)"),
])
def test_any_error_of_a_job_is_its_failure_with_a_reason(error: BaseException, reason: str,
                                                         tmp_path, monkeypatch, caplog) -> None:
    home = StationHome(tmp_path)
    home.run.mkdir(parents=True)
    worker = Worker("worker-1", home, simulated_config())
    reports: list[tuple[str, dict]] = []

    def process(job: Job) -> None:
        raise error
    monkeypatch.setattr(worker, "process", process)
    monkeypatch.setattr(worker, "_renew", lambda scan_id, done: done.wait())
    monkeypatch.setattr(worker, "_report", lambda op, **args: reports.append((op, args)))
    try:
        with caplog.at_level(logging.ERROR, logger="station.daemon.worker"):
            worker._work(JOB)
    finally:
        worker.client.close()
        worker.publisher.close()
    assert reports == [("failed", {"scan_id": JOB.scan_id, "worker": "worker-1",
                                   "reason": reason})]
    unexpected = not isinstance(error, InputError)
    assert any(r.exc_info for r in caplog.records) is unexpected


def test_a_sweep_failure_is_recorded_even_if_the_queue_refuses_at_first(monkeypatch) -> None:
    from station.daemon import orchestrator

    class FlakyQueue:
        def __init__(self) -> None:
            self.calls = 0
            self.failed: list[tuple[str, str]] = []

        def fail(self, scan_id: str, reason: str) -> None:
            self.calls += 1
            if self.calls < 3:
                raise OSError(28, "No space left on device")
            self.failed.append((scan_id, reason))
    queue = FlakyQueue()
    orchestrator.record_failure(queue, "scan-1", "sweep failed: x", wait_s=0.0)
    assert queue.failed == [("scan-1", "sweep failed: x")] and queue.calls == 3
    always = FlakyQueue()
    always.calls = -10
    with pytest.raises(OSError, match="No space"):
        orchestrator.record_failure(always, "scan-2", "r", attempts=2, wait_s=0.0)

