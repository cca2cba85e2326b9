"""A scan request sent again because its reply was lost (a busy machine, a flood of messages)
gets the first request's answer: it starts no second scan and does not fail."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from station.daemon.orchestrator import Orchestrator
from station.runtime.config import config_or_default
from station.runtime.home import StationHome


def test_a_scan_request_sent_again_gets_the_first_answer(tmp_path: Path, monkeypatch) -> None:
    home = StationHome(tmp_path / "home")
    home.run.mkdir(parents=True)
    release = threading.Event()
    monkeypatch.setattr(Orchestrator, "_sweep", lambda self, *args: release.wait(30))
    orchestrator = Orchestrator(home, config_or_default(None))
    try:
        first = orchestrator.scan("Atlas, vol. 2", request="a1")
        assert orchestrator.scan("Atlas, vol. 2", request="a1") == first  # the lost reply
        assert [scan.scan_id for scan in orchestrator.queue.scans()] == [first["scan_id"]]
        with pytest.raises(RuntimeError, match="still sweeping"):  # a new request is refused
            orchestrator.scan("Another", request="b2")
    finally:
        release.set()
        orchestrator._thread.join(30)
        orchestrator.server.close()
        orchestrator.publisher.close()
        orchestrator.queue.close()
