"""The pan/tilt laser driver process's device: moves, speeds, position and a leased laser.

Moves do not block the process: ``move`` sends the targets and returns, and ``position``
reports where the unit is and whether it still moves. The laser is switched on only for a
lease (``lease_s``) that the orchestrator renews; when it runs out, or the process ends in any
way, the laser goes off. An orchestrator that dies with the laser on therefore cannot leave it
on for longer than one lease.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from drivers.pantilt import PanTiltUnit
from station.runtime.sockets import Handler

log = logging.getLogger(__name__)


class PanTiltDevice:
    """Wraps a connected PanTiltUnit for DriverService."""

    def __init__(self, unit: PanTiltUnit, default_lease_s: float = 5.0):
        self.unit = unit
        self.default_lease_s = default_lease_s
        self.laser_on = False
        self.lease_until = 0.0
        self.target: tuple[int, int] | None = None  # positions

    def handlers(self) -> dict[str, Handler]:
        return {"move": self.move, "speed": self.speed, "position": self.position,
                "laser": self.laser, "limits": self.limits}

    def move(self, pan_deg: float, tilt_deg: float) -> dict[str, Any]:
        self.unit.move_to(float(pan_deg), float(tilt_deg), wait=False)
        self.target = (self.unit.pan.target(float(pan_deg)), self.unit.tilt.target(float(tilt_deg)))
        return {"target_deg": [self.unit.pan.degrees(self.target[0]),
                               self.unit.tilt.degrees(self.target[1])]}

    def speed(self, pan_deg_s: float, tilt_deg_s: float) -> dict[str, Any]:
        self.unit.set_speed(float(pan_deg_s), float(tilt_deg_s))
        return {}

    def position(self) -> dict[str, Any]:
        pan, tilt = self.unit.position()
        moving = self.target is not None and (
            abs(pan - self.unit.pan.degrees(self.target[0])) > self.unit.pan.degrees(0.5)
            or abs(tilt - self.unit.tilt.degrees(self.target[1])) > self.unit.tilt.degrees(0.5))
        return {"pan_deg": pan, "tilt_deg": tilt, "moving": moving,
                "time": time.monotonic()}

    def limits(self) -> dict[str, Any]:
        return {"pan_deg": list(self.unit.pan.limits_deg),
                "tilt_deg": list(self.unit.tilt.limits_deg)}

    def laser(self, on: bool, lease_s: float | None = None) -> dict[str, Any]:
        """Switch the laser; on lasts ``lease_s`` unless renewed by another ``laser`` on."""
        if on:
            lease = self.default_lease_s if lease_s is None else float(lease_s)
            if not lease > 0:
                raise ValueError("lease_s must be positive")
            self.unit.laser(True)
            self.laser_on = True
            self.lease_until = time.monotonic() + lease
        else:
            self._off()
        return {"laser": "on" if self.laser_on else "off", "time": time.monotonic()}

    def _off(self) -> None:
        self.laser_on = False
        self.unit.laser(False)

    def idle_timeout(self) -> float:
        return 0.05

    def idle(self) -> None:
        if self.laser_on and time.monotonic() > self.lease_until:
            log.warning("laser lease expired: switching the laser off")
            self._off()

    def detail(self) -> dict[str, Any]:
        return {"device": self.unit.path, "laser": "on" if self.laser_on else "off"}

    def close(self) -> None:
        """Laser off and port closed (PanTiltUnit.close switches the laser off first)."""
        self.laser_on = False
        self.unit.close()
