"""RGB <-> YUV conversion used by the shading correction (paper Sec. 5)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from processing.shading.color import rgb_to_yuv, yuv_to_rgb


@settings(max_examples=30, deadline=None)
@given(
    st.tuples(st.integers(1, 12), st.integers(1, 12)).flatmap(
        lambda s: arrays(np.float32, (*s, 3), elements=st.floats(0.0, 1.0, width=32))
    )
)
def test_round_trip(rgb: np.ndarray) -> None:
    np.testing.assert_allclose(yuv_to_rgb(rgb_to_yuv(rgb)), rgb, atol=1e-5)


def test_grey_has_no_chrominance_and_its_value_as_luminance() -> None:
    grey = np.full((2, 3, 3), 0.4, np.float32)
    yuv = rgb_to_yuv(grey)
    np.testing.assert_allclose(yuv[..., 0], 0.4, atol=1e-6)
    np.testing.assert_allclose(yuv[..., 1:], 0.0, atol=1e-6)


def test_luminance_weights_are_bt601() -> None:
    primaries = np.eye(3, dtype=np.float32)[None]
    np.testing.assert_allclose(rgb_to_yuv(primaries)[0, :, 0], [0.299, 0.587, 0.114], atol=1e-6)
