"""Settings of the stripe matching and triangulation (processing.stripe_stereo), kept apart
so command lines can show them without loading OpenCV."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StereoOptions:
    """Matching and outlier settings (pixels, mm, world z)."""

    max_line_gap: int = 2  # right stripe peaks at most this many scan lines apart are joined
    max_position_jump: float = 3.0  # ... and at most this many pixels apart across them
    min_crossing_sine: float = 0.05  # epipolar line and stripe segment: minimum angle (sine)
    max_reprojection_px: float = 0.5
    z_range_mm: tuple[float, float] = (-5.0, 200.0)


DEFAULT_STEREO = StereoOptions()
