"""Each station process logs to HOME/logs/NAME.log, started afresh past a size limit."""

from __future__ import annotations

from pathlib import Path

import pytest

from station.daemon import launcher as process_launcher
from station.runtime.home import StationHome

pytestmark = pytest.mark.system  # starts `station keys` processes


def test_a_log_past_its_limit_is_rotated_when_the_process_starts(tmp_path: Path,
                                                                  monkeypatch) -> None:
    home = StationHome(tmp_path / "home")
    log = process_launcher.log_path(home, "keys")
    log.parent.mkdir(parents=True)
    log.write_text("an old line\n" * 10)
    monkeypatch.setattr(process_launcher, "LOG_ROTATE_BYTES", 100)
    process = process_launcher.station_process(home, None, "keys", "bad/name", "-o",
                                               str(tmp_path))
    assert process.wait(timeout=60) == 2
    assert log.with_name("keys.log.1").read_text() == "an old line\n" * 10
    assert "not a plain file name" in log.read_text()
    small = process_launcher.station_process(home, None, "keys", "bad/name", "-o",
                                             str(tmp_path))
    assert small.wait(timeout=60) == 2  # under the limit: appended to
    assert log.read_text().count("not a plain file name") == 2
