"""Upright, unmirrored placement of a flat map (beyond the paper, whose pins fix the
orientation arbitrarily, Sec. 4.4).

Every vertex also has its position in the still image, so each triangle gives the 2x2
Jacobian of the map uv -> image pixels. The area-weighted sum of those Jacobians is split
by polar decomposition into the rotation (and, if its determinant is negative, the mirror)
between the map and the image; removing it makes u run along image +x and v along image +y
(down), the convention of the flat output. The map is then translated so that
min(u) = min(v) = 0.
"""

from __future__ import annotations

import numpy as np

from processing.isometric import signed_areas


def uv_to_pixel_jacobians(uv: np.ndarray, pixels: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 2, 2) Jacobians d(pixels)/d(uv) of each triangle's affine map."""
    q, p = uv[faces], pixels[faces]
    dq = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)
    dp = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)
    det = dq[:, 0, 0] * dq[:, 1, 1] - dq[:, 0, 1] * dq[:, 1, 0]
    usable = np.abs(det) > 0
    jac = np.zeros((len(faces), 2, 2))
    jac[usable] = dp[usable] @ np.linalg.inv(dq[usable])
    return jac


def image_alignment(uv: np.ndarray, pixels: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Orthogonal 2x2 Q (rotation, or rotation times mirror) such that ``uv @ Q.T`` is
    aligned with the image: the orthogonal polar factor of the area-weighted mean
    Jacobian uv -> pixels."""
    weights = np.abs(signed_areas(uv, faces))
    mean = np.einsum("m,mab->ab", weights, uv_to_pixel_jacobians(uv, pixels, faces))
    left, _, right = np.linalg.svd(mean)
    return left @ right


def upright(uv: np.ndarray, pixels: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``uv`` rotated (and un-mirrored) to the still image's axes, with min(u) = min(v) = 0:
    u increases along image +x, v along image +y, and uv -> pixels keeps orientation."""
    aligned = uv @ image_alignment(uv, pixels, faces).T
    return aligned - aligned.min(axis=0)
