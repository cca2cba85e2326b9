"""The exception for a device that cannot be used: it names the device path and the problem."""

from __future__ import annotations

from processing.errors import StationError


class DeviceError(StationError, OSError):
    """A missing, unopenable or silent device, reported as a single line ``PATH: PROBLEM``."""

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
