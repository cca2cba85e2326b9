"""Crash recovery of the whole station: SIGKILL of everything during processing, and of the
orchestrator between scans; every scan is still delivered exactly once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from station.daemon.job_queue import JobQueue
from station.daemon.launcher import run_station, start_station, wait_until
from station.runtime.config import simulated_rig_toml
from station.runtime.home import StationHome

CONFIG = simulated_rig_toml("checker-curl", stripes=120, time_scale=2.0, still_latency_s=0.2,
                            top_level="workers = 1\njob_lease_s = 3.0")

LONG_SWEEP = simulated_rig_toml("checker-curl", stripes=600, still_latency_s=0.2)


def up(home: Path, config: Path) -> subprocess.Popen:
    return start_station(StationHome(home), config, 90)


def pids(home: Path) -> dict[str, int]:
    processes = json.loads(run_station(home, "status", "--json").stdout)["processes"]
    return {name: p["pid"] for name, p in processes.items()}


def bags(home: Path) -> list[str]:
    return sorted(p.name for p in (home / "watch").iterdir() if not p.name.startswith("."))


@pytest.fixture
def home_and_config(tmp_path: Path) -> tuple[Path, Path]:
    config = tmp_path / "station.toml"
    config.write_text(CONFIG)
    return tmp_path / "home", config


def test_killing_the_whole_station_during_processing_loses_no_scan(home_and_config) -> None:
    home, config = home_and_config
    first = up(home, config)
    everyone = pids(home)
    scan_id = json.loads(run_station(home, "scan", "--title", "Power cut", "--json")
                         .stdout.strip().splitlines()[-1])["scan_id"]
    queue = JobQueue(home / "queue.sqlite")
    try:
        wait_until(lambda: queue.get(scan_id).state == "processing", 120, "processing")
        for pid in everyone.values():
            os.kill(pid, signal.SIGKILL)  # as a power cut would
        first.wait(timeout=10)
        second = up(home, config)
        wait_until(lambda: queue.get(scan_id).state == "delivered", 180, "delivery")
        assert bags(home) == [scan_id] and queue.get(scan_id).attempts == 2

        # The orchestrator killed between scans is restarted, and the next scan goes through.
        killed = pids(home)["orchestrator"]
        os.kill(killed, signal.SIGKILL)

        def restarted() -> bool:
            orchestrator = json.loads(run_station(home, "status", "--json").stdout)["processes"][
                "orchestrator"]
            return orchestrator["pid"] != killed and orchestrator["state"] == "running"
        wait_until(restarted, 60, "the orchestrator's restart")
        result = run_station(home, "scan", "--title", "After", "--wait", "--json")
        after = json.loads(result.stdout.strip().splitlines()[-1])
        assert after["state"] == "delivered", after
        assert bags(home) == sorted([scan_id, after["scan_id"]])
    finally:
        queue.close()
        run_station(home, "down")
    assert second.wait(timeout=60) == 0


def test_station_down_during_a_sweep_aborts_it_with_the_laser_off(home_and_config) -> None:
    from sim.rig_state import RigStateReader

    home, config = home_and_config
    config.write_text(LONG_SWEEP)  # long enough that `down` comes before it ends
    station_process = up(home, config)
    scan_id = json.loads(run_station(home, "scan", "--title", "Interrupted", "--json")
                         .stdout.strip().splitlines()[-1])["scan_id"]
    state = RigStateReader(home / "run" / "sim" / "ptu.state")
    try:
        wait_until(lambda: state.at(time.monotonic()).laser_on, 60, "the laser to go on")
    finally:
        assert run_station(home, "down").returncode == 0
    assert station_process.wait(timeout=60) == 0
    assert not state.at(time.monotonic()).laser_on
    queue = JobQueue(home / "queue.sqlite")
    try:
        scan = queue.get(scan_id)
    finally:
        queue.close()
    assert scan.state == "failed" and "aborted" in scan.reason
