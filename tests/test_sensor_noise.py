"""The simulated still camera's sensor noise: shot noise grows with the signal, read noise
floors it."""

from __future__ import annotations

import numpy as np
import pytest

from sim.sensor_noise import FULL_WELL_ELECTRONS, READ_NOISE_ELECTRONS, with_sensor_noise


@pytest.mark.parametrize("level", [0.04, 0.25, 0.8])
def test_noise_has_the_photon_transfer_variance_and_no_bias(level: float) -> None:
    image = np.full((400, 400, 3), level, np.float32)
    noisy = with_sensor_noise(image, seed=3)
    expected = np.sqrt(level * FULL_WELL_ELECTRONS + READ_NOISE_ELECTRONS**2) / FULL_WELL_ELECTRONS
    assert abs(noisy.std() / expected - 1.0) < 0.02
    assert abs(noisy.mean() - level) < 0.05 * expected


def test_noise_is_reproducible_from_its_seed_and_stays_in_range() -> None:
    image = np.linspace(0.0, 1.0, 300 * 3, dtype=np.float32).reshape(10, 30, 3)
    first, again = with_sensor_noise(image, seed=1), with_sensor_noise(image, seed=1)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, with_sensor_noise(image, seed=2))
    assert first.min() >= 0.0 and first.max() <= 1.0
