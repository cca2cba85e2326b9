"""PLY output of point clouds (the scan bundle's ``cloud.ply``, interfaces.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_ply_points(path: Path, points: np.ndarray) -> None:
    """Binary little-endian PLY with one vertex element of float32 x, y, z (mm)."""
    data = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3))
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(data)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(data.tobytes())
