"""Sheet geometry against analytic facts: isometry, tangents, normals, creases, curl, cone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.scenes import SCENE_NAMES, make_scene
from sim.sheets import BumpySheet, ConeSheet, CurlSheet, FoldedSheet, Sheet

H = 1e-4  # finite-difference step, mm


def _grid(sheet: Sheet, n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.linspace(0.0, sheet.width, n + 8), np.linspace(0.0, sheet.height, n))
    return u.ravel(), v.ravel()


def _fd_tangents(sheet: Sheet, u: np.ndarray, v: np.ndarray):
    """Central differences of X and a mask of points whose stencil stays on one smooth piece."""
    pieces = [sheet.evaluate(u + du, v + dv).piece
              for du, dv in ((H, 0), (-H, 0), (0, H), (0, -H))]
    smooth = np.all([p == pieces[0] for p in pieces], axis=0)
    xu = (sheet.points(u + H, v) - sheet.points(u - H, v)) / (2 * H)
    xv = (sheet.points(u, v + H) - sheet.points(u, v - H)) / (2 * H)
    return xu, xv, smooth


def _assert_isometric(sheet: Sheet) -> None:
    u, v = _grid(sheet)
    xu, xv, smooth = _fd_tangents(sheet, u, v)
    assert smooth.mean() > 0.9
    E = np.einsum("ij,ij->i", xu, xu)[smooth]
    F = np.einsum("ij,ij->i", xu, xv)[smooth]
    G = np.einsum("ij,ij->i", xv, xv)[smooth]
    np.testing.assert_allclose(E, 1.0, atol=1e-6)
    np.testing.assert_allclose(F, 0.0, atol=1e-6)
    np.testing.assert_allclose(G, 1.0, atol=1e-6)


CATALOGUE_SHEETS = {name: make_scene(name, (96, 64)).sheet for name in SCENE_NAMES}


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_catalogue_sheet_tangents_normals_and_height(name: str) -> None:
    sheet = CATALOGUE_SHEETS[name]
    u, v = _grid(sheet)
    sample = sheet.evaluate(u, v)
    xu, xv, smooth = _fd_tangents(sheet, u, v)
    np.testing.assert_allclose(sample.Xu.T[smooth], xu[smooth], atol=1e-6)
    np.testing.assert_allclose(sample.Xv.T[smooth], xv[smooth], atol=1e-6)
    n = sheet.normals(u, v)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("ij,ij->i", n, sample.Xu.T)).max() < 1e-12
    assert (n[:, 2] > 0.3).all()
    z = sheet.points(u, v)[:, 2]
    assert z.min() > -1e-9 and z.min() < 0.5 and z.max() < 60.0  # on the table, modest
    if sheet.developable:
        _assert_isometric(sheet)


def test_bumpy_sheet_is_not_isometric() -> None:
    sheet = BumpySheet()
    assert not sheet.developable
    u, v = _grid(sheet)
    xu, _, _ = _fd_tangents(sheet, u, v)
    assert np.einsum("ij,ij->i", xu, xu).max() > 1.05


@settings(max_examples=25, deadline=None)
@given(radius=st.floats(80.0, 200.0), start=st.floats(120.0, 240.0))
def test_curl_is_isometric_and_lies_on_its_cylinder(radius: float, start: float) -> None:
    sheet = CurlSheet(radius=radius, start=start)
    _assert_isometric(sheet)
    u, v = _grid(sheet)
    X = sheet.points(u, v)
    axis_x = sheet.points(np.array([start]), np.array([0.0]))[0, 0]
    curled = u > start
    np.testing.assert_allclose(np.hypot(X[curled, 0] - axis_x, X[curled, 2] - radius), radius,
                               atol=1e-9)
    np.testing.assert_allclose(X[~curled, 2], 0.0, atol=1e-12)
    edge = sheet.points(np.array([sheet.width]), np.array([0.0]))[0, 2]
    assert edge == pytest.approx(radius * (1 - math.cos((sheet.width - start) / radius)))


@settings(max_examples=25, deadline=None)
@given(
    gaps=st.lists(st.floats(40.0, 80.0), min_size=1, max_size=3),
    angles=st.lists(st.floats(-25.0, 25.0), min_size=4, max_size=4),
    direction=st.floats(-40.0, 40.0),
)
def test_folds_are_isometric_with_the_stated_dihedral_angles(gaps, angles, direction) -> None:
    folds = tuple(np.cumsum(gaps) + 20.0)
    inclinations = tuple(angles[: len(folds) + 1])
    sheet = FoldedSheet(folds=folds, inclinations_deg=inclinations, direction_deg=direction)
    _assert_isometric(sheet)
    d = np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
    e = np.array([-d[1], d[0]])
    for k, s in enumerate(folds):
        p = s * d + 30.0 * e  # a point on crease k
        below, above = p - 1e-3 * d, p + 1e-3 * d
        pts = sheet.points(np.array([below[0], above[0]]), np.array([below[1], above[1]]))
        fold = math.radians(abs(inclinations[k + 1] - inclinations[k]))
        # Continuous across the crease: the chord of the two 1e-3 mm legs.
        assert np.linalg.norm(pts[0] - pts[1]) == pytest.approx(2e-3 * math.cos(fold / 2),
                                                                abs=1e-12)
        n = sheet.normals(np.array([below[0], above[0]]), np.array([below[1], above[1]]))
        assert np.linalg.norm(np.cross(n[0], n[1])) == pytest.approx(math.sin(fold), abs=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    apex_u=st.floats(120.0, 200.0),
    generator=st.floats(80.0, 95.0),
    half_angle=st.floats(10.0, 40.0),
)
def test_cone_is_isometric_and_ruled_through_its_apex(apex_u, generator, half_angle) -> None:
    sheet = ConeSheet(apex=(apex_u, -420.0), generator_deg=generator, half_angle_deg=half_angle)
    _assert_isometric(sheet)
    # Points along one in-plane ray from the apex map to equally spaced collinear points.
    direction = math.radians(generator - 10.0)
    rho = np.array([440.0, 500.0, 560.0])
    u = apex_u + rho * math.cos(direction)
    v = -420.0 + rho * math.sin(direction)
    X = sheet.points(u, v)
    np.testing.assert_allclose(X[2] - X[1], X[1] - X[0], atol=1e-9)
    assert np.linalg.norm(X[1] - X[0]) == pytest.approx(60.0, abs=1e-9)
