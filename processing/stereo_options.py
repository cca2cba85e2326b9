"""Settings of the stripe matching and triangulation (processing.stripe_stereo), kept apart
so command lines can show them without loading OpenCV."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StereoOptions:
    """Matching and outlier settings (pixels, mm). Points outside the stereo pair's working
    volume (processing.stereo_geometry.working_volume_mask, from the calibration) are dropped;
    ``z_range_mm``, when given, further bounds the world z (mm) for a world frame known to
    put the table at z = 0."""

    max_line_gap: int = 2  # right stripe peaks at most this many scan lines apart are joined
    max_position_jump: float = 3.0  # ... and at most this many pixels apart across them
    min_crossing_sine: float = 0.05  # epipolar line and stripe segment: minimum angle (sine)
    max_reprojection_px: float = 0.5
    z_range_mm: tuple[float, float] | None = None


DEFAULT_STEREO = StereoOptions()
