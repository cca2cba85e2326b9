"""Errors of the station's own processes that the command line reports in one line."""

from __future__ import annotations

from processing.errors import StationError


class SweepError(StationError, RuntimeError):
    """A sweep that could not finish; the text says why in one line."""
