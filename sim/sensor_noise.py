"""Sensor noise of the simulated still camera: photon shot noise and read noise.

A real still camera's picture is never the noiseless rendering: each pixel counts photo-
electrons (Poisson, so the noise grows as the square root of the signal) and the readout adds
noise of its own (EMVA 1288's linear camera model). Dark content therefore comes back far
noisier, relative to its level, than light paper: in the log domain, where the shading
correction works, a pixel at 4 % of full scale is about five times noisier than one at 100 %.
The defaults are those of an APS-C sensor at base sensitivity (a full well of about 12 000
electrons, read noise of about 8 electrons); the image is then quantised by the writer.
"""

from __future__ import annotations

import numpy as np

FULL_WELL_ELECTRONS = 12_000.0
READ_NOISE_ELECTRONS = 8.0


def with_sensor_noise(image: np.ndarray, seed: int,
                      full_well_electrons: float = FULL_WELL_ELECTRONS,
                      read_noise_electrons: float = READ_NOISE_ELECTRONS) -> np.ndarray:
    """``image`` (H,W,3, linear, 1 = full well) with shot noise (Gaussian approximation of the
    Poisson count, variance = signal in electrons) and read noise added, clipped to [0, 1]."""
    rng = np.random.default_rng(seed)
    electrons = np.clip(np.asarray(image, np.float32), 0.0, 1.0) * np.float32(full_well_electrons)
    sigma = np.sqrt(electrons + np.float32(read_noise_electrons**2))
    noisy = electrons + sigma * rng.standard_normal(electrons.shape, dtype=np.float32)
    return np.clip(noisy / np.float32(full_well_electrons), 0.0, 1.0)
