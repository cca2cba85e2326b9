"""The busy-machine check: run a command while every CPU is kept busy.

    python -m tests.cpu_hog [--workers N] -- COMMAND...

e.g. ``python -m tests.cpu_hog -- .venv/bin/python -m pytest -q -p no:cacheprovider``.

A test that passes on an idle machine but fails while other work keeps the cores busy depends
on how fast the machine is: a simulated device on the wall clock, a deadline too close to the
work, a sleep hoping that a thread has got somewhere. This starts N busy-loop processes
(``while True: pass``; N defaults to the CPUs this process may run on), runs COMMAND among
them, stops them, and exits with COMMAND's status (128 + N if a signal N ended it), so that
such tests fail here first.

The busy loops never outlive the check: they are stopped on every way out (COMMAND's end, an
error, Ctrl-C, SIGTERM or SIGHUP), and on Linux the kernel kills them should this process
itself be killed. Ctrl-C at the terminal reaches COMMAND directly (it is in the terminal's
foreground process group), and the check waits for COMMAND to finish; SIGTERM and SIGHUP sent
to this process are passed on to COMMAND (a SIGINT sent to this process alone is not: stop the
check from outside with SIGTERM). The busy loops run in their own sessions, so the terminal's
signals do not reach them.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable

BUSY_LOOP = "while True: pass"
PR_SET_PDEATHSIG = 1  # linux/prctl.h
FORWARDED = (signal.SIGTERM, signal.SIGHUP)


class StopRequestedError(Exception):
    """A signal to stop arrived while COMMAND was not running."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _dies_with(parent: int) -> Callable[[], None] | None:
    """For a child of ``parent``: ask the kernel to kill it when ``parent`` dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return None

    def setup() -> None:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the request was in place
            os._exit(1)
    return setup


def start_hog() -> subprocess.Popen:
    """One busy-loop process, in its own session, killed if this process dies."""
    return subprocess.Popen([sys.executable, "-c", BUSY_LOOP], stdin=subprocess.DEVNULL,
                            start_new_session=True, preexec_fn=_dies_with(os.getpid()))


def stop_hogs(hogs: list[subprocess.Popen]) -> None:
    """Kill the busy loops and reap them (they hold nothing to clean up)."""
    for hog in hogs:
        if hog.poll() is None:
            hog.kill()
    for hog in hogs:
        hog.wait()


def run(command: list[str], workers: int) -> int:
    """COMMAND's exit status, run among ``workers`` busy loops that are always stopped."""
    hogs: list[subprocess.Popen] = []
    child: subprocess.Popen | None = None

    def on_signal(signum: int, _frame: object) -> None:
        if child is None:
            raise StopRequestedError(signum)
        if signum != signal.SIGINT:  # Ctrl-C at the terminal has reached COMMAND itself
            child.send_signal(signum)
        # Never raise while COMMAND runs: an exception in Popen.wait could lose its status.

    handled = {signal.SIGINT, *FORWARDED}
    previous = {signum: signal.signal(signum, on_signal) for signum in handled}
    started = time.monotonic()
    try:
        for _ in range(workers):
            hogs.append(start_hog())
        print(f"cpu_hog: {workers} busy loop(s) running; running {' '.join(command)}",
              file=sys.stderr, flush=True)
        # Held while COMMAND starts, so that no signal leaves it started but unknown to us.
        signal.pthread_sigmask(signal.SIG_BLOCK, handled)
        try:
            child = subprocess.Popen(
                command, preexec_fn=lambda: signal.pthread_sigmask(signal.SIG_UNBLOCK, handled))
        except OSError as error:
            print(f"cpu_hog: cannot run {command[0]}: {error.strerror}", file=sys.stderr)
            return 127
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, handled)
        status = child.wait()
        print(f"cpu_hog: the command exited with {status} after "
              f"{time.monotonic() - started:.1f} s", file=sys.stderr, flush=True)
        return status if status >= 0 else 128 - status
    except StopRequestedError as stop:
        return 128 + stop.signum
    finally:
        # No signal may cut the clean-up short; the process exits right after it.
        signal.pthread_sigmask(signal.SIG_BLOCK, handled)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        stop_hogs(hogs)
        if child is not None and child.poll() is None:  # only after an error of our own
            child.kill()
            child.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m tests.cpu_hog",
        description="Run COMMAND while busy loops keep every CPU busy (the busy-machine check).")
    parser.add_argument("--workers", type=int, default=cpus(),
                        help="busy-loop processes to start (default: the CPUs, %(default)s)")
    parser.add_argument("command", nargs=argparse.REMAINDER,
                        help="the command to run, after --")
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("no command given (python -m tests.cpu_hog -- COMMAND...)")
    if args.workers < 0:
        parser.error("--workers must not be negative")
    return run(command, args.workers)


if __name__ == "__main__":
    sys.exit(main())
