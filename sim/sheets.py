"""Parametric document sheets: flat-page coordinates (u, v) in mm -> world points X(u, v) in mm.

A sheet is a page of ``width`` x ``height`` mm. The flat page has u along its width and v along
its height (v grows downwards when the page is read upright). Each sheet first builds its shape
in a page frame (a, b, h): (a, b) in the table plane with a along u and b along v, h the height
above the table. The page frame is placed in the world (table z = 0, z up) so that u runs along
world +x, v along world -y (so that a camera looking down with image +x = world +x sees v along
image +y), and the sheet's footprint on the table is centred on the world origin.

Developable sheets (curl, folds, cone) are exact isometries of the plane, so (u, v) is the exact
flattened position of X(u, v), the ground truth for flattening (paper Sec. 4, Sec. 6.1). The
bumpy sheet is not developable: its (u, v) is a parameter, not a flattening.

Every sheet evaluates X and its analytic tangents X_u, X_v; sheets with creases are split into
smooth pieces and report the piece of each (u, v) so that tangents are one-sided at a crease.
Sheets extend smoothly beyond the page edges (same formulas), which the renderer uses to
antialias the page border.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np

PAGE_WIDTH_MM = 280.0
PAGE_HEIGHT_MM = 200.0


@dataclass(frozen=True)
class SheetSample:
    """Sheet points and tangents, component-first: ``X``, ``Xu``, ``Xv`` have shape (3, *S)."""

    X: np.ndarray
    Xu: np.ndarray
    Xv: np.ndarray
    piece: np.ndarray  # (*S,) int: smooth piece containing each (u, v)

    @property
    def normal(self) -> np.ndarray:
        """Unit normals (3, *S) pointing away from the table: normalised X_v x X_u."""
        n = np.cross(self.Xv, self.Xu, axis=0)
        return n / np.linalg.norm(n, axis=0)


class Sheet(ABC):
    """A page of ``width`` x ``height`` mm shaped in space (see the module docstring)."""

    width: float
    height: float
    developable: bool

    @abstractmethod
    def _page_frame(
        self, u: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Point P, tangents P_u, P_v (each (3, *S), components a, b, h) and the piece index."""

    @cached_property
    def _footprint_centre(self) -> tuple[float, float]:
        u, v = np.meshgrid(np.linspace(0.0, self.width, 57), np.linspace(0.0, self.height, 41))
        p = self._page_frame(u, v)[0]
        a0, a1 = float(p[0].min()), float(p[0].max())
        b0, b1 = float(p[1].min()), float(p[1].max())
        return 0.5 * (a0 + a1), 0.5 * (b0 + b1)

    def evaluate(self, u: np.ndarray, v: np.ndarray) -> SheetSample:
        """World points and tangents at flat-page coordinates (u, v) (any equal shapes)."""
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        p, pu, pv, piece = self._page_frame(u, v)
        ca, cb = self._footprint_centre
        X = np.stack([p[0] - ca, cb - p[1], p[2]])
        Xu = np.stack([pu[0], -pu[1], pu[2]])
        Xv = np.stack([pv[0], -pv[1], pv[2]])
        return SheetSample(X, Xu, Xv, np.broadcast_to(piece, u.shape))

    def points(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """World points (*S, 3) in mm."""
        return np.moveaxis(self.evaluate(u, v).X, 0, -1)

    def normals(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Unit surface normals (*S, 3), pointing up (away from the table)."""
        return np.moveaxis(self.evaluate(u, v).normal, 0, -1)

    def contains(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """True where (u, v) lies on the page, [0, width] x [0, height]."""
        return (u >= 0.0) & (u <= self.width) & (v >= 0.0) & (v <= self.height)


def _stack(a: np.ndarray | float, b: np.ndarray | float, h: np.ndarray | float,
           shape: tuple[int, ...]) -> np.ndarray:
    out = np.empty((3, *shape))
    out[0], out[1], out[2] = a, b, h
    return out


@dataclass(frozen=True)
class CurlSheet(Sheet):
    """Page lying on the table up to u = ``start``, then rolled up onto a cylinder of ``radius``.

    The cylinder axis runs along v; the flat and curled parts join tangentially (C1), so the
    edge u = width is lifted to height radius * (1 - cos((width - start) / radius)).
    """

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    radius: float = 130.0
    start: float = 170.0
    developable = True

    def _page_frame(self, u, v):
        s = np.maximum(u - self.start, 0.0)
        theta = s / self.radius
        curled = u > self.start
        a = np.where(curled, self.start + self.radius * np.sin(theta), u)
        h = self.radius * (1.0 - np.cos(theta))
        shape = u.shape
        p = _stack(a, v, h, shape)
        pu = _stack(np.cos(theta), 0.0, np.sin(theta), shape)
        pv = _stack(0.0, 1.0, 0.0, shape)
        return p, pu, pv, curled.astype(np.int64)


@dataclass(frozen=True)
class FoldedSheet(Sheet):
    """Page with sharp parallel folds: flat facets joined along straight crease lines.

    Across-fold coordinate s = u cos(phi) + v sin(phi), phi = ``direction_deg`` (from the u axis
    towards v). Creases lie at s = ``folds`` (increasing). Facet k (between creases k-1 and k)
    is inclined by ``inclinations_deg[k]`` about the crease direction; the fold angle at crease k
    (the deviation from flat) is the difference of the neighbouring inclinations. The sheet is
    lifted so that its lowest point touches the table. With no folds and inclination 0 it is a
    flat page.
    """

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    folds: tuple[float, ...] = (70.0, 140.0, 210.0)
    inclinations_deg: tuple[float, ...] = (18.0, -14.0, 20.0, -12.0)
    direction_deg: float = 0.0
    developable = True

    def __post_init__(self) -> None:
        if len(self.inclinations_deg) != len(self.folds) + 1:
            raise ValueError("FoldedSheet needs one inclination per facet (len(folds) + 1)")
        if any(b <= a for a, b in zip(self.folds, self.folds[1:], strict=False)):
            raise ValueError("FoldedSheet folds must be increasing")

    @cached_property
    def _profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per facet: start s, start q (horizontal), start h, cos and sin of the inclination."""
        theta = np.radians(np.asarray(self.inclinations_deg, dtype=np.float64))
        c, sn = np.cos(theta), np.sin(theta)
        folds = np.asarray(self.folds, dtype=np.float64)
        s0 = np.concatenate([[folds[0] if len(folds) else 0.0], folds])
        q0 = np.empty(len(theta))
        h0 = np.empty(len(theta))
        q0[0], h0[0] = s0[0], 0.0
        for k in range(1, len(theta)):
            q0[k] = q0[k - 1] + (s0[k] - s0[k - 1]) * c[k - 1]
            h0[k] = h0[k - 1] + (s0[k] - s0[k - 1]) * sn[k - 1]
        phi = math.radians(self.direction_deg)
        corners_s = [0.0, self.width * math.cos(phi), self.height * math.sin(phi),
                     self.width * math.cos(phi) + self.height * math.sin(phi)]
        s_extremes = np.concatenate([corners_s, folds])
        s_extremes = s_extremes[(s_extremes >= min(corners_s)) & (s_extremes <= max(corners_s))]
        k = np.searchsorted(folds, s_extremes)
        h_low = (h0[k] + (s_extremes - s0[k]) * sn[k]).min()
        return s0, q0, h0 - h_low, c, sn

    def _page_frame(self, u, v):
        phi = math.radians(self.direction_deg)
        d = np.array([math.cos(phi), math.sin(phi)])
        e = np.array([-d[1], d[0]])
        s = u * d[0] + v * d[1]
        t = u * e[0] + v * e[1]
        s0, q0, h0, c, sn = self._profile
        k = np.searchsorted(np.asarray(self.folds, dtype=np.float64), s, side="right")
        q = q0[k] + (s - s0[k]) * c[k]
        h = h0[k] + (s - s0[k]) * sn[k]
        shape = u.shape
        p = _stack(q * d[0] + t * e[0], q * d[1] + t * e[1], h, shape)
        ck, sk = c[k], sn[k]
        # P_s = (c d, s), P_t = (e, 0); P_u = P_s d_u + P_t e_u with d_u = d[0], e_u = e[0].
        pu = _stack(ck * d[0] * d[0] + e[0] * e[0], ck * d[1] * d[0] + e[1] * e[0],
                    sk * d[0], shape)
        pv = _stack(ck * d[0] * d[1] + e[0] * e[1], ck * d[1] * d[1] + e[1] * e[1],
                    sk * d[1], shape)
        return p, pu, pv, k


@dataclass(frozen=True)
class ConeSheet(Sheet):
    """Page partly rolled onto a cone lying on the table (a fan-shaped curl).

    The cone's apex lies in the page plane at ``apex`` (u, v), outside the page; it touches the
    table along the generator g leaving the apex at ``generator_deg`` (from the u axis towards
    v). Page points on one side of g stay flat; those on the side of n = (g_v, -g_u) (the +u side
    for a generator running down the page) are wrapped onto the cone of half-angle
    ``half_angle_deg`` by the cone's development: the in-plane angle psi from g maps to the
    azimuth psi / sin(half angle) about the cone's axis. Flat and cone parts join tangentially;
    the local radius of curvature grows linearly with the distance from the apex.
    """

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    apex: tuple[float, float] = (165.0, -420.0)
    generator_deg: float = 88.0
    half_angle_deg: float = 13.0
    developable = True

    def _page_frame(self, u, v):
        g = np.array([math.cos(math.radians(self.generator_deg)),
                      math.sin(math.radians(self.generator_deg))])
        n = np.array([g[1], -g[0]])
        du, dv = u - self.apex[0], v - self.apex[1]
        xg = du * g[0] + dv * g[1]
        xn = du * n[0] + dv * n[1]
        rho = np.hypot(xg, xn)
        psi = np.arctan2(xn, xg)
        # Gradients of rho and psi with respect to (u, v).
        rho_u = (xg * g[0] + xn * n[0]) / rho
        rho_v = (xg * g[1] + xn * n[1]) / rho
        psi_u = (xg * n[0] - xn * g[0]) / rho**2
        psi_v = (xg * n[1] - xn * g[1]) / rho**2
        beta = math.radians(self.half_angle_deg)
        sb, cb = math.sin(beta), math.cos(beta)
        wrapped = psi > 0.0
        phi = np.where(wrapped, psi / sb, 0.0)
        cphi, sphi = np.cos(phi), np.sin(phi)
        cpsi, spsi = np.cos(psi), np.sin(psi)
        # Unit direction from the apex (coefficients on g, n and up) and its psi derivative.
        dir_g = np.where(wrapped, 1.0 - sb * sb * (1.0 - cphi), cpsi)
        dir_n = np.where(wrapped, sb * sphi, spsi)
        dir_z = np.where(wrapped, sb * cb * (1.0 - cphi), 0.0)
        ddir_g = np.where(wrapped, -sb * sphi, -spsi)
        ddir_n = np.where(wrapped, cphi, cpsi)
        ddir_z = np.where(wrapped, cb * sphi, 0.0)

        def frame(cg, cn, cz):
            return cg * g[0] + cn * n[0], cg * g[1] + cn * n[1], cz

        pa, pb, ph = frame(rho * dir_g, rho * dir_n, rho * dir_z)
        shape = u.shape
        p = _stack(self.apex[0] + pa, self.apex[1] + pb, ph, shape)
        # P_rho = direction, P_psi = rho * d(direction)/dpsi; chain rule to (u, v).
        ra, rb, rz = frame(dir_g, dir_n, dir_z)
        sa, sbb, sz = frame(rho * ddir_g, rho * ddir_n, rho * ddir_z)
        pu = _stack(ra * rho_u + sa * psi_u, rb * rho_u + sbb * psi_u, rz * rho_u + sz * psi_u,
                    shape)
        pv = _stack(ra * rho_v + sa * psi_v, rb * rho_v + sbb * psi_v, rz * rho_v + sz * psi_v,
                    shape)
        return p, pu, pv, wrapped.astype(np.int64)


@dataclass(frozen=True)
class BumpySheet(Sheet):
    """Non-developable sheet: the page on the table raised by smooth gaussian bumps,
    h = sum A exp(-r^2 / 2 sigma^2).

    ``bumps`` holds (u, v, amplitude > 0, sigma) in mm. X(u, v) = (u, v, h(u, v)) in the page
    frame; (u, v) is the parameter of the ground truth, not an isometric flattening.
    """

    width: float = PAGE_WIDTH_MM
    height: float = PAGE_HEIGHT_MM
    bumps: tuple[tuple[float, float, float, float], ...] = (
        (80.0, 70.0, 14.0, 32.0),
        (190.0, 120.0, 18.0, 40.0),
        (140.0, 150.0, 7.0, 22.0),
        (230.0, 40.0, 8.0, 22.0),
    )
    developable = False

    def _heights(self, u, v):
        h = np.zeros_like(u)
        hu = np.zeros_like(u)
        hv = np.zeros_like(u)
        for bu, bv, amp, sigma in self.bumps:
            du, dv = u - bu, v - bv
            g = amp * np.exp(-(du * du + dv * dv) / (2.0 * sigma * sigma))
            h += g
            hu -= g * du / (sigma * sigma)
            hv -= g * dv / (sigma * sigma)
        return h, hu, hv

    def _page_frame(self, u, v):
        h, hu, hv = self._heights(u, v)
        shape = u.shape
        p = _stack(u, v, h, shape)
        pu = _stack(1.0, 0.0, hu, shape)
        pv = _stack(0.0, 1.0, hv, shape)
        return p, pu, pv, np.zeros(shape, dtype=np.int64)
