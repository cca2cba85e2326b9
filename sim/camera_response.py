"""A simulated still camera whose colour differs from sRGB, as every real sensor's does: its
colour filters overlap, so each channel sees some of the others (a 3x3 mixing in linear light,
rows summing to 1 so that grey stays grey), and its tone curve is not quite sRGB's (a slight
extra gamma). The station's colour calibration must find and undo both from a chart."""

from __future__ import annotations

import numpy as np

from processing.colour_chart import srgb_decode, srgb_encode

CAMERA_MIXING = np.array([[0.82, 0.22, -0.04],
                          [0.10, 0.80, 0.10],
                          [0.02, 0.18, 0.80]])
CAMERA_TONE_GAMMA = 1.08  # applied to linear light before the sRGB encoding


def camera_colour(encoded: np.ndarray) -> np.ndarray:
    """What the camera records of an sRGB-encoded rendering (H, W, 3) in [0, 1]."""
    linear = srgb_decode(encoded) @ CAMERA_MIXING.T
    return srgb_encode(np.clip(linear, 0.0, 1.0) ** CAMERA_TONE_GAMMA).astype(np.float32)
