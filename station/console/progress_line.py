"""The operator's live progress line while `station scan --wait` follows a scan."""

from __future__ import annotations

import time
from typing import Any, TextIO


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
