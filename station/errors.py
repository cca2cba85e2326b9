"""Errors of the station's own processes that the command line reports in one line."""

from __future__ import annotations


class SweepError(RuntimeError):
    """A sweep that could not finish; the text says why in one line."""
