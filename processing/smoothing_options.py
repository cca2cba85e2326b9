"""Settings of the crease-preserving cloud smoothing (processing.cloud_smoothing), kept apart
so command lines can show them without loading the smoothing itself."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SmoothingOptions:
    """Neighbourhood and robustness settings (mm)."""

    radius_mm: float = 2.0
    neighbours: int = 64  # nearest neighbours considered within the radius
    # Where the fit within radius_mm is noisier than this (standard error, mm; dark ink), a fit
    # over wider_factor times the radius is tried and taken if it lies within wider_agreement
    # standard errors of the narrow one (it does not where the wider one reaches a crease)
    wider_above_mm: float = 0.01
    wider_factor: float = 2.0
    wider_agreement: float = 2.5
    min_neighbours: int = 8  # points with fewer are left where they are
    min_breadth: float = 0.05  # ... and so are points whose neighbours lie along one stripe
    iterations: int = 3  # Tukey reweighting steps
    scale_floor_mm: float = 0.05  # smallest robust offset scale
    block: int = 20_000  # points processed at a time


DEFAULT_SMOOTHING = SmoothingOptions()
