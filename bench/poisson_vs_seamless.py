"""Shading-correction Poisson solve at 3072x2048: ours (processing.shading.poisson.reintegrate,
type-II DST, paper Sec. 5.2 Eq. 5) against OpenCV's Poisson image editing, cv2.seamlessClone
(NORMAL_CLONE of the image onto itself with a full mask minus a one-pixel border), which solves
the same Dirichlet problem per colour channel. Ours solves one channel (the luminance, as the
shading correction does); seamlessClone always processes the three channels of an 8-bit image,
so its time per channel is reported too.

Run: ``python -m bench poisson`` or ``python -m bench.poisson_vs_seamless``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np

from bench.table import markdown_table
from processing.shading.poisson import forward_gradient, reintegrate

TITLE = "Poisson reintegration at 3072x2048: DST-II solver vs cv2.seamlessClone"
DESCRIPTION = """\
The Poisson solve of the shading correction (`processing/shading/poisson.py`, a type-II
discrete sine transform; paper Sec. 5.2, Eq. 5) against OpenCV's Poisson image editing,
`cv2.seamlessClone` (NORMAL_CLONE of a 3072x2048 image onto itself with a full mask minus a
one-pixel border), which solves the same Dirichlet problem per colour channel; best of 3 runs
after a warm-up. The station solves one channel (the luminance, as the shading correction
does); seamlessClone always processes the three channels of an 8-bit image, so the seconds per
channel are given too. Target: 0.2 s at 3072x2048."""
SIZE = (3072, 2048)
REPEATS = 3


def sample_image(size: tuple[int, int] = SIZE, seed: int = 0) -> np.ndarray:
    """A deterministic RGB float32 image with smooth shading and sharp content edges."""
    w, h = size
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    shade = 0.6 + 0.3 * np.sin(x / 400.0) * np.cos(y / 300.0)
    squares = ((x // 128 + y // 128) % 2).astype(np.float32)
    albedo = 0.2 + 0.7 * squares[..., None] * rng.uniform(0.6, 1.0, 3).astype(np.float32)
    return np.clip(albedo * shade[..., None], 0.0, 1.0).astype(np.float32)


def _best_time(call: Callable[[], object]) -> float:
    call()
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def run() -> list[dict[str, object]]:
    image = sample_image()
    h, w = image.shape[:2]
    luminance = image @ np.array([0.299, 0.587, 0.114], np.float32)
    gx, gy = forward_gradient(luminance)
    gx[:, w // 2 - 2 : w // 2 + 2] = 0.0  # an illumination edge zeroed (Eq. 6)
    ours = _best_time(lambda: reintegrate(luminance, gx, gy))
    channels = [image[..., c].copy() for c in range(3)]
    fields = [forward_gradient(ch) for ch in channels]
    ours_rgb = _best_time(
        lambda: [reintegrate(ch, fx, fy) for ch, (fx, fy) in zip(channels, fields, strict=True)]
    )

    rgb8 = cv2.convertScaleAbs(image[..., ::-1], alpha=255.0)
    mask = np.zeros((h, w), np.uint8)
    mask[1:-1, 1:-1] = 255
    centre = (w // 2, h // 2)
    clone = _best_time(lambda: cv2.seamlessClone(rgb8, rgb8, mask, centre, cv2.NORMAL_CLONE))
    size = f"{w}x{h}"
    return [
        {"method": "ours: reintegrate (DST-II), float32", "size": size, "channels": 1,
         "seconds": ours, "s per channel": ours, "x slower than ours (per channel)": 1.0},
        {"method": "ours: reintegrate (DST-II), float32, per RGB channel", "size": size,
         "channels": 3, "seconds": ours_rgb, "s per channel": ours_rgb / 3,
         "x slower than ours (per channel)": ours_rgb / 3 / ours},
        {"method": "cv2.seamlessClone NORMAL_CLONE, 8-bit", "size": size, "channels": 3,
         "seconds": clone, "s per channel": clone / 3,
         "x slower than ours (per channel)": clone / 3 / ours},
    ]


def main() -> None:
    """Print the benchmark table."""
    print(f"### {TITLE}\n\n{markdown_table(run())}")


if __name__ == "__main__":
    main()
