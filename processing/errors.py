"""The project's one error base, and the error for bad input.

Every error the station reports to a person derives from ``StationError`` (as ophyd's errors
derive from one base mixed with the built-in type they are): bad input (``InputError``), a
device that cannot be used (drivers.errors.DeviceError), a protocol answer that makes no sense
(drivers.ptp, drivers.ptu_protocol), a peer that went silent or failed (station.runtime.sockets)
and a sweep that could not finish (station.sweep.errors). The command line reports any of them
in one line; anything else is a fault of the station itself. It lives in ``processing``, the
package every other one may import.
"""

from __future__ import annotations


class StationError(Exception):
    """An error the operator is told in one line; ``str(error)`` is that line."""


class InputError(StationError, ValueError):
    """Bad input, reported to the user as a single line ``SOURCE: PROBLEM``."""

    def __init__(self, source: object, problem: str) -> None:
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")
