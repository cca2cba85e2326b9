"""Checks a shading correction makes of itself before it is used: never worse than the input.

Without the unshaded page to compare with, a correction can still be caught making the page
worse in ways an archive cannot accept (beyond the paper, whose Sec. 5 trusts its edges):

- **Clipping**: it pushes more of the page to pure white or pure black than the input had
  (highlights burnt or shadows crushed: content lost for good). Counted on the page's pixels,
  with any channel at or beyond CLIP_LEVEL from the end of the range.
- **Gain range**: the brightness changes it makes span more than MAX_GAIN_RANGE between the
  1st and 99th percentiles over the page. Real shading on a folded or curled page under the
  station's lamps stays well inside that (about 1:3 in the simulated scenes); a lighting model
  that has taken large dark content for shadow does not.

``check_correction`` returns why the correction fails, or None when it passes.
"""

from __future__ import annotations

import numpy as np

CLIP_LEVEL = 0.004  # a channel this close to 0 or 1 is clipped
MAX_CLIP_RISE = 0.002  # share of the page's pixels newly clipped at either end, at most
MAX_GAIN_RANGE = 6.0  # p99 / p1 of the luminance gain over the page, at most
GAIN_PERCENTILES = (1.0, 99.0)


def clipped_share(image: np.ndarray, mask: np.ndarray, white: bool) -> float:
    """Share of ``mask``'s pixels with any channel within CLIP_LEVEL of white (or black)."""
    pixels = image[mask]
    if not len(pixels):
        return 0.0
    hit = pixels.max(axis=1) >= 1.0 - CLIP_LEVEL if white else pixels.min(axis=1) <= CLIP_LEVEL
    return float(hit.mean())


def gain_range(gain: np.ndarray, mask: np.ndarray) -> float:
    """p99 / p1 (GAIN_PERCENTILES) of the luminance ``gain`` (output / input) on ``mask``."""
    values = gain[mask]
    if not len(values):
        return 1.0
    low, high = np.percentile(values, GAIN_PERCENTILES)
    return float(high / max(low, 1e-6))


def check_correction(before: np.ndarray, after: np.ndarray, gain: np.ndarray,
                     mask: np.ndarray) -> str | None:
    """Why ``after`` (H,W,3 in [0,1]), made from ``before`` with the luminance ``gain`` (H,W),
    is worse than ``before`` on the page's pixels ``mask``; None if it is not."""
    for white, end in ((True, "white"), (False, "black")):
        was, now = clipped_share(before, mask, white), clipped_share(after, mask, white)
        if now - was > MAX_CLIP_RISE:
            return (f"it would clip {100 * now:.1f} % of the page to {end} (the input: "
                    f"{100 * was:.1f} %)")
    spread = gain_range(gain, mask)
    if spread > MAX_GAIN_RANGE:
        return (f"it would change the brightness by up to 1:{spread:.1f} across the page "
                f"(more than 1:{MAX_GAIN_RANGE:g}: content taken for shadow)")
    return None
