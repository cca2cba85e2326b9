"""Poisson reintegration of a modified gradient field, paper Sec. 5.2, Eq. 5.

Discretisation: forward differences for the gradient (the last column of ``gx`` and the last row
of ``gy`` are zero), backward differences for the divergence, so ``divergence(gradient(f))`` is
the 5-point Laplacian with Neumann ends. The Dirichlet condition of Eq. 5 is imposed on the ring
half a pixel outside the image: there the solution equals the input image ``f*``. The correction
``d = f - f*`` then solves ``laplacian(d) = div(w) - div(grad f*)`` with ``d = 0`` on that ring,
which the type-II discrete sine transform diagonalises exactly. Untouched gradients give ``d = 0``
and return the input to float precision.
"""

from __future__ import annotations

import numpy as np
import scipy.fft


def forward_gradient(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences ``(gx, gy)`` of a 2D array, zero on the last column / row."""
    gx = np.zeros_like(f)
    gy = np.zeros_like(f)
    gx[:, :-1] = f[:, 1:] - f[:, :-1]
    gy[:-1, :] = f[1:, :] - f[:-1, :]
    return gx, gy


def backward_divergence(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Backward-difference divergence, the negative adjoint of :func:`forward_gradient`."""
    div = gx.copy()
    div[:, 1:] -= gx[:, :-1]
    div += gy
    div[1:, :] -= gy[:-1, :]
    return div


def _dirichlet_laplacian_eigenvalues(n: int, dtype: np.dtype) -> np.ndarray:
    """Eigenvalues of the 1D 3-point Laplacian with zero value half a pixel outside both ends."""
    k = np.arange(1, n + 1, dtype=np.float64)
    return (-4.0 * np.sin(np.pi * k / (2.0 * n)) ** 2).astype(dtype)


def solve_dirichlet_poisson(
    rhs: np.ndarray, screening: float = 0.0, workers: int = -1
) -> np.ndarray:
    """Solve ``laplacian(d) - screening * d = rhs`` with ``d = 0`` half a pixel outside the image
    (DST-II)."""
    h, w = rhs.shape
    spectrum = scipy.fft.dstn(rhs, type=2, workers=workers)
    eig_rows = _dirichlet_laplacian_eigenvalues(h, rhs.dtype)
    eig_cols = _dirichlet_laplacian_eigenvalues(w, rhs.dtype)
    eig = eig_rows[:, None] + eig_cols[None, :] - np.asarray(screening, rhs.dtype)
    spectrum /= eig
    return scipy.fft.idstn(spectrum, type=2, workers=workers)


def reintegrate(
    boundary_image: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    screening: float = 0.0,
    workers: int = -1,
) -> np.ndarray:
    """Eq. 5: the image whose gradient best matches ``(gx, gy)``, equal to ``boundary_image``
    on the image boundary (the ring half a pixel outside it). The last column of ``gx`` and the
    last row of ``gy`` are ignored (they would leave the image)."""
    f0 = np.asarray(boundary_image)
    g0x, g0y = forward_gradient(f0)
    dx = gx - g0x
    dy = gy - g0y
    dx[:, -1] = 0.0
    dy[-1, :] = 0.0
    rhs = backward_divergence(dx, dy)
    return f0 + solve_dirichlet_poisson(rhs, screening, workers)
