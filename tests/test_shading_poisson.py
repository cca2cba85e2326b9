"""Poisson reintegration (paper Sec. 5.2, Eq. 5) by the DST-II solver against known answers."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from processing.shading.poisson import (
    backward_divergence,
    forward_gradient,
    neumann_laplacian,
    reintegrate,
)

images = st.tuples(st.integers(1, 24), st.integers(1, 24)).flatmap(
    lambda shape: arrays(np.float32, shape, elements=st.floats(0.0, 1.0, width=32))
)


@settings(max_examples=40, deadline=None)
@given(images, st.sampled_from([0.0, 0.05]))
def test_untouched_gradients_return_the_input(image: np.ndarray, screening: float) -> None:
    gx, gy = forward_gradient(image)
    out = reintegrate(image, gx, gy, screening)
    np.testing.assert_allclose(out, image, atol=2e-6)


@settings(max_examples=20, deadline=None)
@given(images)
def test_divergence_of_gradient_is_the_neumann_laplacian(image: np.ndarray) -> None:
    gx, gy = forward_gradient(image)
    np.testing.assert_allclose(backward_divergence(gx, gy), neumann_laplacian(image), atol=1e-5)


def test_integrable_field_with_the_same_boundary_is_reproduced() -> None:
    rng = np.random.default_rng(1)
    base = rng.random((40, 56)).astype(np.float32)
    target = base.copy()
    target[5:-5, 7:-7] += rng.random((30, 42)).astype(np.float32)
    gx, gy = forward_gradient(target)
    np.testing.assert_allclose(reintegrate(base, gx, gy), target, atol=1e-5)


def _difference_operator(n: int) -> sp.csr_matrix:
    """(n-1) x n forward differences."""
    return sp.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n), format="csr")


def _reference(boundary: np.ndarray, gx: np.ndarray, gy: np.ndarray, mu: float) -> np.ndarray:
    """Direct sparse solve of the energy the DST solver minimises:
    sum over interior edges (grad f - w)^2 + 2 sum over boundary pixel sides (f - f*)^2
    + mu sum (f - f*)^2, the boundary-side term being the Dirichlet value f* imposed half a
    pixel outside the image (f on the ghost pixel = 2 f* - f)."""
    h, w = boundary.shape
    dx = sp.kron(sp.identity(h), _difference_operator(w), format="csr")
    dy = sp.kron(_difference_operator(h), sp.identity(w), format="csr")
    sides = np.zeros((h, w))
    sides[0, :] += 1
    sides[-1, :] += 1
    sides[:, 0] += 1
    sides[:, -1] += 1
    weight = 2.0 * sides.ravel() + mu
    a = dx.T @ dx + dy.T @ dy + sp.diags(weight)
    f0 = boundary.astype(np.float64).ravel()
    b = dx.T @ gx[:, :-1].astype(np.float64).ravel() + dy.T @ gy[:-1, :].astype(np.float64).ravel()
    b += weight * f0
    return spla.spsolve(a.tocsc(), b).reshape(h, w)


def test_matches_a_reference_sparse_solve() -> None:
    rng = np.random.default_rng(2)
    boundary = rng.random((23, 31)).astype(np.float32)
    gx, gy = forward_gradient(boundary)
    gx[:, 10:13] = 0.0
    gy[4:9, :] *= -1.0
    gx += rng.normal(0.0, 0.05, gx.shape).astype(np.float32)
    for mu in (0.0, 0.02):
        expected = _reference(boundary, gx, gy, mu)
        np.testing.assert_allclose(reintegrate(boundary, gx, gy, mu), expected, atol=2e-5)
