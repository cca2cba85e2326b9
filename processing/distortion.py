"""Per-triangle distortion of a flat map against the 3D surface (the quantities conformal
mapping minimises, Paper Sec. 4: angles; and the scale the paper leaves free: area)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from processing.conformal import triangle_frames
from processing.isometric import signed_areas


def corner_angles(triangles: np.ndarray) -> np.ndarray:
    """(m, 3) interior angles in degrees of triangles given as (m, 3, d) corner points."""
    angles = []
    for k in range(3):
        a = triangles[:, (k + 1) % 3] - triangles[:, k]
        b = triangles[:, (k + 2) % 3] - triangles[:, k]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.stack(angles, axis=1)


@dataclass(frozen=True)
class DistortionReport:
    """``angle_deg`` (m,): largest |3D angle - flat angle| of each triangle, degrees;
    ``area_ratio`` (m,): signed flat area / 3D area (negative = flipped triangle)."""

    angle_deg: np.ndarray
    area_ratio: np.ndarray

    def summary(self) -> dict[str, float]:
        """Mean, 95th percentile and maximum of the angle distortion; mean, 5th and 95th
        percentiles, minimum and maximum of the area ratio; number of flipped triangles."""
        angle, ratio = self.angle_deg, self.area_ratio
        return {
            "angle_mean_deg": float(np.mean(angle)),
            "angle_p95_deg": float(np.percentile(angle, 95)),
            "angle_max_deg": float(np.max(angle)),
            "area_ratio_mean": float(np.mean(ratio)),
            "area_ratio_p5": float(np.percentile(ratio, 5)),
            "area_ratio_p95": float(np.percentile(ratio, 95)),
            "area_ratio_min": float(np.min(ratio)),
            "area_ratio_max": float(np.max(ratio)),
            "flipped_triangles": int(np.count_nonzero(ratio < 0)),
        }


def distortion_report(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> DistortionReport:
    """Angle and area distortion of the map ``uv`` (n, 2) of the mesh (vertices, faces)."""
    local, double_area = triangle_frames(vertices, faces)
    angle = np.max(np.abs(corner_angles(local) - corner_angles(uv[faces])), axis=1)
    return DistortionReport(angle, signed_areas(uv, faces) / (0.5 * double_area))
