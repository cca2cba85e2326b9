"""Least-squares conformal map: ours (processing.conformal.lscm) against libigl's igl.lscm on
the same curled and folded sheet meshes of about 2k, 57k and 300k vertices, same pins (the
mesh diameter, paper Sec. 4.4), same energy formula (processing.conformal.conformal_energy).

Run: ``python -m bench lscm`` or ``python -m bench.lscm_vs_igl``.
"""

from __future__ import annotations

import time

import numpy as np

from bench.table import markdown_table
from processing.conformal import conformal_energy, diameter_pins, lscm

TITLE = "Flattening: LSCM vs igl.lscm (same meshes, same pins)"
DESCRIPTION = """\
The least-squares conformal map of the station (`processing/conformal.py`) against libigl's
`igl.lscm`, on the same grid meshes of a curled and folded 280x200 mm sheet with about 2k, 57k
and 300k vertices, with the same pins (the endpoints of the mesh's diameter, paper Sec. 4.4):
seconds of each (best of 5 below 10k vertices, after one warm-up call each), and the conformal
energy of each map computed by the same formula. The station solves the sparse normal
equations exactly, by a nested-dissection multifrontal Cholesky factorisation in complex form
(`processing/sparse_solve.py`), so its energy equals libigl's to about 1e-12.

Other solvers of the same systems were tried and are not in the table, because none that
installs as a wheel is fast enough: scipy's SuperLU took more than 2 s at 57k vertices and
minutes at 300k, CHOLMOD (scikit-sparse) ships as source needing SuiteSparse, pyamg's smoothed
aggregation did not converge on the two-pin system (its near-null space is large along the free
boundary), and cholespy took 29 s at 300k vertices."""
GRID_SIZES = (46, 240, 550)
PAGE_MM = (280.0, 200.0)


def grid_faces(nx: int, ny: int) -> np.ndarray:
    """Two triangles per cell of an nx-by-ny vertex grid (row-major vertex numbering),
    counter-clockwise in (column, row) coordinates."""
    col, row = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    v00 = (row * nx + col).ravel()
    v10, v01 = v00 + 1, v00 + nx
    v11 = v01 + 1
    return np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])


def sheet_mesh(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-by-n grid over a 280 x 200 mm sheet whose right part curls up and which has a soft
    oblique fold: (vertices (n*n, 3) mm, faces). The two deformations overlap, so the
    surface is not developable and the conformal energy of its best map is not zero."""
    width, height = PAGE_MM
    x, y = np.meshgrid(np.linspace(0.0, width, n), np.linspace(0.0, height, n))
    curl = 25.0 * np.clip((x - 180.0) / 100.0, 0.0, None) ** 2
    across = (x - 0.5 * width) * np.cos(0.6) + (y - 0.5 * height) * np.sin(0.6)
    fold = 12.0 * np.log1p(np.exp(-np.abs(across) / 8.0))
    vertices = np.stack([x.ravel(), y.ravel(), (curl + fold).ravel()], axis=1)
    return vertices, grid_faces(n, n)


def _best_time(solve, args: tuple, repeats: int) -> tuple[float, object]:
    """Shortest wall time of ``repeats`` calls ``solve(*args)`` and the last result."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        result = solve(*args)
        best = min(best, time.perf_counter() - start)
    return best, result


def run() -> list[dict[str, object]]:
    """Time both solvers on each mesh (best of 5 below 10k vertices, after one warm-up
    call each); energies with the same formula."""
    import igl

    rows = []
    for n in GRID_SIZES:
        vertices, faces = sheet_mesh(n)
        pinned_idx, pinned_uv = diameter_pins(vertices, faces)
        repeats = 5 if len(vertices) < 10_000 else 1
        args = (vertices, faces, pinned_idx, pinned_uv)
        if n == GRID_SIZES[0]:
            lscm(*args)
            igl.lscm(*args)
        ours_s, ours = _best_time(lscm, args, repeats)
        igl_s, (theirs, _) = _best_time(igl.lscm, args, repeats)
        ours_e = conformal_energy(vertices, faces, ours)
        igl_e = conformal_energy(vertices, faces, theirs)
        rows.append(
            {
                "vertices": len(vertices),
                "triangles": len(faces),
                "ours_s": ours_s,
                "igl_s": igl_s,
                "time_ratio_ours/igl": ours_s / igl_s,
                "energy_ours": ours_e,
                "energy_igl": igl_e,
                "energy_ratio_ours/igl": ours_e / igl_e,
                "energy_rel_diff": f"{ours_e / igl_e - 1:+.1e}",
            }
        )
    return rows


def main() -> None:
    """Print the benchmark table."""
    print(f"### {TITLE}\n\n{markdown_table(run())}")


if __name__ == "__main__":
    main()
