"""The operator's commands of a running station (interfaces.md, "Running station"):
`up`, `down`, `status`, `scan`, `jobs`, `retry`, `cancel`, `config check`, and the
`orchestrator` and `worker` processes that `up` starts."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from typing import Any, TextIO

import zmq

from processing.errors import InputError
from station.config import config_or_default, load_config
from station.home import StationHome
from station.job_queue import JobQueue
from station.messaging.sockets import PeerTimeoutError, RequestClient, StatusMonitor
from station.supervisor import Supervisor, pid_file

FINAL_STATES = ("delivered", "failed", "cancelled")


def _supervisor(home: StationHome, timeout_s: float = 3.0) -> RequestClient:
    if not pid_file(home).exists():
        raise InputError(home.root, "no station is running here (start one with `station up`)")
    return RequestClient(zmq.Context.instance(), home.endpoint("supervisor", "control"),
                         "console", timeout_s=timeout_s, retries=1)


def run_up(args: argparse.Namespace, home: StationHome) -> dict[str, Any]:
    if pid_file(home).exists():
        pid = int(pid_file(home).read_text().split()[0])
        try:
            os.kill(pid, 0)
            raise InputError(home.root, f"a station is already running here (pid {pid})")
        except ProcessLookupError:
            pid_file(home).unlink()
    config = config_or_default(args.config)
    if config.remote is not None:
        raise InputError(args.config, "has [remote]: this machine only processes; start its "
                                      "workers with `station worker --name NAME --config FILE`")
    Supervisor(home, config, args.config).run()
    return {"stopped": True}


def run_down(home: StationHome) -> dict[str, Any]:
    pid = int(pid_file(home).read_text().split()[0]) if pid_file(home).exists() else None
    client = _supervisor(home)
    try:
        client.call("down")
    finally:
        client.close()
    deadline = time.monotonic() + 120.0
    while pid_file(home).exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    if pid_file(home).exists() and pid is not None:
        os.kill(pid, signal.SIGTERM)
    return {"stopped": True}


def run_status(home: StationHome) -> dict[str, Any]:
    client = _supervisor(home)
    try:
        return client.call("status")[0].result
    finally:
        client.close()


def print_status(status: dict[str, Any]) -> None:
    for name, process in status["processes"].items():
        age = process["heartbeat_age_s"]
        heard = "never heard" if age is None else f"heard {age:.1f} s ago"
        device = process.get("detail", {}).get("device")
        print(f"{name:<16} {process['state']:<11} pid {process['pid']:<8} {heard}"
              + (f"  {device}" if device else ""))
    queue = status["queue"]
    print(f"laser {status['laser']}; queue: {queue['queued']} queued, {queue['running']} "
          f"processing, {queue['done']} delivered, {queue['failed']} failed")


def run_scan(args: argparse.Namespace, home: StationHome) -> dict[str, Any]:
    if not pid_file(home).exists():
        raise InputError(home.root, "no station is running here (start one with `station up`)")
    client = RequestClient(zmq.Context.instance(), home.endpoint("orchestrator", "control"),
                           "console", timeout_s=5.0, retries=1)
    try:
        scan_id = client.call("scan", title=args.title, operator=args.operator,
                              notes=args.notes)[0].result["scan_id"]
    finally:
        client.close()
    queue = JobQueue(home.queue)
    workers = sorted(path.stem for path in home.run.glob("worker-*.status"))
    monitor = StatusMonitor(zmq.Context.instance(), [home.endpoint(name, "status")
                                                     for name in ("orchestrator", "supervisor",
                                                                  *workers)])
    progress = ProgressLine(sys.stderr, enabled=args.wait and not args.json)
    try:
        scan = queue.get(scan_id)
        deadline = time.monotonic() + args.timeout
        while args.wait and scan.state not in FINAL_STATES:
            if time.monotonic() > deadline:
                raise PeerTimeoutError(f"scan {scan_id} is still {scan.state} after "
                                       f"{args.timeout:g} s (see `station jobs`)")
            monitor.poll(0.2)
            events = [e.data for e in monitor.events
                      if e.name == "progress" and e.data.get("scan_id") == scan_id]
            monitor.events.clear()
            progress.show(scan.state, events[-1] if events else None)
            scan = queue.get(scan_id)
        progress.done(scan.state)
    finally:
        monitor.close()
        queue.close()
    return {"scan_id": scan_id, "state": scan.state, "bag": scan.bag, "reason": scan.reason}


class ProgressLine:
    """The operator's live line: a bar for the sweep (points, stripes found, time left), then
    one for processing (the stage and its time)."""

    WIDTH = 30

    def __init__(self, stream: TextIO, enabled: bool):
        self.stream = stream
        self.enabled = enabled and stream.isatty()
        self.started = time.monotonic()
        self.state = ""
        self.latest: dict[str, Any] = {}

    def show(self, state: str, progress: dict[str, Any] | None) -> None:
        """Redraw for ``state`` with the scan's latest progress event (sweep or worker)."""
        if not self.enabled:
            return
        if state != self.state:
            self.state, self.started, self.latest = state, time.monotonic(), {}
        self.latest = progress or self.latest
        self.stream.write(f"\r{self.text(state, self.latest, time.monotonic() - self.started):<78}")
        self.stream.flush()

    @classmethod
    def bar(cls, fraction: float) -> str:
        filled = "#" * round(min(max(fraction, 0.0), 1.0) * cls.WIDTH)
        return f"[{filled:<{cls.WIDTH}}] {min(fraction, 1.0):4.0%}"

    @classmethod
    def text(cls, state: str, latest: dict[str, Any], elapsed_s: float) -> str:
        """The line for ``state`` given the latest progress event's data."""
        if state == "scanning":
            eta = latest.get("eta_s")
            coverage = latest.get("coverage")
            return (f"sweep      {cls.bar(float(latest.get('fraction') or 0.0))}  "
                    f"{int(latest.get('points', 0)):>7} points"
                    + (f", stripes {coverage:.0%}" if coverage is not None else "")
                    + (f", {eta:.0f} s left" if eta is not None else ""))
        if state == "processing" and "stage" in latest:
            return (f"processing {cls.bar(float(latest.get('fraction') or 0.0))} "
                    f"{latest['stage']}, {elapsed_s:.1f} s")
        spinner = "|/-\\"[int(time.monotonic() * 4) % 4]
        return f"{state:<10} {spinner} {elapsed_s:5.1f} s"

    def done(self, state: str) -> None:
        if self.enabled:
            self.stream.write(f"\r{state:<78}\n")
            self.stream.flush()


def run_jobs(home: StationHome) -> list[dict[str, Any]]:
    queue = JobQueue(home.queue)
    try:
        return [scan.as_json() for scan in queue.scans()]
    finally:
        queue.close()


def run_retry_or_cancel(action: str, scan_id: str, home: StationHome) -> dict[str, Any]:
    queue = JobQueue(home.queue)
    try:
        (queue.retry if action == "retry" else queue.cancel)(scan_id)
        scan = queue.get(scan_id)
    except KeyError:
        raise InputError(scan_id, "no such scan (see `station jobs`)") from None
    except ValueError as exc:
        raise InputError(scan_id, str(exc)) from None
    finally:
        queue.close()
    return {"scan_id": scan_id, "state": scan.state}


def run_daemon_command(args: argparse.Namespace, home: StationHome) -> int:
    """Dispatch one of this module's commands; returns the exit status."""
    if args.command == "up":
        run_up(args, home)
    elif args.command == "down":
        print(json.dumps(run_down(home)))
    elif args.command == "status":
        status = run_status(home)
        print(json.dumps(status)) if args.json else print_status(status)
    elif args.command == "scan":
        result = run_scan(args, home)
        print(json.dumps(result) if args.json else f"{result['scan_id']}: {result['state']}"
              + (f" -> {result['bag']}" if result["bag"] else "")
              + (f" ({result['reason']})" if result["reason"] else ""))
        return 0 if result["state"] != "failed" else 1
    elif args.command == "jobs":
        jobs = run_jobs(home)
        if args.json:
            print(json.dumps(jobs))
        for job in [] if args.json else jobs:
            print(f"{job['scan_id']}  {job['state']:<10} {job['title']}"
                  + (f"  ({job['reason']})" if job["reason"] else ""))
    elif args.command in ("retry", "cancel"):
        print(json.dumps(run_retry_or_cancel(args.command, args.scan_id, home)))
    elif args.command == "console":
        from station.cli import main
        from station.console import Console

        Console(home, main, run_status).cmdloop()
    elif args.command == "reprocess":
        from station.reprocess_command import run_reprocess

        print(json.dumps(run_reprocess(args.bags)))
    elif args.command == "config":
        config = load_config(args.file)
        print(json.dumps({"file": str(args.file), "valid": True,
                          "simulated": config.sim is not None}))
    elif args.command == "dispatcher":
        Supervisor(home, config_or_default(args.config), args.config, children=False).run()
    elif args.command == "orchestrator":
        from station.orchestrator_service import Orchestrator

        Orchestrator(home, config_or_default(args.config)).run()
    elif args.command == "worker":
        from station.worker import Worker

        Worker(args.name, home, config_or_default(args.config)).run()
    return 0

