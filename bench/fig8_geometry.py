"""Paper Fig. 8: checkerboard-corner accuracy of geometric correction, plus scale and orientation.

Each of the five checkerboard scenes is rendered at 3072x2048, restored with `--no-shading`, and
the 96 inner corners found in restored.tif are aligned to the true flat corners by a homography
(the paper's measure). Scale error comes from the TIFF resolution tag, orientation error from the
similarity between restored and true corners. A second block sweeps the mesh spacing.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.scene_bundles import BenchBundle, make_bundle, restored_checker_accuracy
from processing.pipeline import DEFAULT_MESH_SPACING_PX, RestoreOptions
from sim.evaluation import MM_PER_INCH
from sim.scenes import FIG8_SCENES
from station.restoration.restore_bundle import restore_bundle

TITLE = "Geometric correction (paper Fig. 8): corner error after projective alignment"
DESCRIPTION = """\
Each of the five checkerboard scenes (curl, parallel folds, oblique fold, cone, bumpy sheet) is
rendered at 3072x2048 and restored with `station process --no-shading`. The 96 inner corners
found in `restored.tif` are aligned to the true flat corners by a homography, the paper's
measure, and their mean distance is given in output pixels, in mm and in native still-camera
pixels (the size of one still-image pixel on the page). The scale error comes from the TIFF's
resolution tag, the orientation error from the similarity between restored and true corners.
The second block repeats two scenes at other mesh spacings (`--mesh-spacing`, px).

Targets: mean corner error 0.25 native px, scale error 0.5 %, orientation error 0.5 degree.
The peer is a plain implementation of the paper (libigl's LSCM on a 100x100 mesh of a linearly
interpolated depth image), which leaves 1.1-1.6 native px on the developable scenes. The bumpy
sheet is not developable: no flattening can be both conformal and isometric there, and its
"truth" is the sheet's own parametrisation, so its error measures the sheet's intrinsic
stretch, not an error of the method, and it is not expected to meet the target. The default
mesh spacing, 24 px (a mesh of about 128x86 vertices), comes from the spacing block: accuracy
is flat from 8 to 32 px, and 24 px flattens about twice as fast as 16 px."""
SPACING_SWEEP = (8.0, 16.0, 24.0, 32.0)
SWEEP_SCENES = ("checker-folds", "checker-curl")
TARGET_NATIVE_PX = 0.25


def measure(bundle: BenchBundle, outdir: Path, spacing_px: float) -> dict[str, object]:
    """Restore one bundle and measure its corners."""
    options = RestoreOptions(shading=False, mesh_spacing_px=spacing_px)
    start = time.perf_counter()
    result = restore_bundle(bundle.path, outdir, options)
    seconds = time.perf_counter() - start
    checker = restored_checker_accuracy(bundle, result.restored)
    row: dict[str, object] = {"scene": bundle.truth["scene"], "mesh px": spacing_px}
    acc = checker.accuracy
    if acc is None:
        return {**row, "corners found": 0}
    dpi = checker.dpi
    return {
        **row,
        "corners found": checker.corners_found,
        "mean px": acc.mean_px,
        "std px": acc.std_px,
        "mean mm": acc.mean_px * MM_PER_INCH / dpi,
        "mean native px": checker.mean_native_px,
        "target met": checker.mean_native_px <= TARGET_NATIVE_PX,
        "scale err %": 100 * acc.scale_error,
        "orient err deg": acc.orientation_error_deg,
        "process s": seconds,
    }


def run() -> list[dict[str, object]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bundles = {name: make_bundle(name, folder) for name in FIG8_SCENES}
        for name, bundle in bundles.items():
            rows.append(measure(bundle, folder / f"out-{name}", DEFAULT_MESH_SPACING_PX))
        for name in SWEEP_SCENES:
            for spacing in SPACING_SWEEP:
                if spacing != DEFAULT_MESH_SPACING_PX:
                    rows.append(measure(bundles[name], folder / f"out-{name}-{spacing}", spacing))
    return rows
