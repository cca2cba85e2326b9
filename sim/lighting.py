"""Lambertian lighting: shading(X, n) multiplies the albedo, I = L * R (paper Sec. 5, Eq. 4).

The rendered intensity is albedo * shading. A directional light gives shading that is constant
on each flat facet and steps sharply at a fold (the illumination edges of paper Sec. 5.1); a near
point light gives smooth falloff (inverse square and cosine), which the paper's method cannot
remove. No cast shadows are modelled (the scenes keep every facet facing the lights).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _unit(vector: tuple[float, float, float]) -> np.ndarray:
    d = np.asarray(vector, dtype=np.float64)
    return d / np.linalg.norm(d)


@dataclass(frozen=True)
class DirectionalLight:
    """Distant light from ``direction`` (world, towards the light) plus ambient light."""

    direction: tuple[float, float, float] = (0.55, 0.12, 0.83)
    direct: float = 0.72
    ambient: float = 0.26

    def shading(self, X: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Shading (*S,) at points X (*S, 3) with unit normals n (*S, 3)."""
        del X  # a distant light does not depend on the position
        cosine = np.asarray(n, dtype=np.float64) @ _unit(self.direction)
        return self.ambient + self.direct * np.maximum(cosine, 0.0)


@dataclass(frozen=True)
class PointLight:
    """Near point light at ``position`` (world mm) plus ambient light.

    The direct term is ``direct`` * (reference_distance / d)^2 * cos(incidence), so ``direct`` is
    its value at normal incidence from ``reference_distance``.
    """

    position: tuple[float, float, float] = (-170.0, 110.0, 330.0)
    direct: float = 0.5
    ambient: float = 0.2
    reference_distance: float = 400.0

    def shading(self, X: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Shading (*S,) at points X (*S, 3) with unit normals n (*S, 3)."""
        to_light = np.asarray(self.position, dtype=np.float64) - np.asarray(X, dtype=np.float64)
        d2 = np.einsum("...i,...i->...", to_light, to_light)
        cosine = np.einsum("...i,...i->...", np.asarray(n, dtype=np.float64), to_light)
        cosine /= np.sqrt(d2)
        falloff = self.reference_distance**2 / d2
        return self.ambient + self.direct * falloff * np.maximum(cosine, 0.0)


Lighting = DirectionalLight | PointLight
