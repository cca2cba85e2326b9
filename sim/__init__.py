"""Simulated document scenes with exact ground truth (paper Sec. 6.1 test cases).

A ``Scene`` keeps geometry, content and lighting apart: a parametric ``Sheet`` maps flat-page
mm (u, v) to world points (curl, parallel folds, oblique fold, cone are exact isometries; the
bumpy sheet is not), a ``Content`` gives the printed albedo, a lighting model the shading, and
the still camera only looks. From a scene the package renders the still image and its unshaded
control with per-pixel (u, v) (``render_view`` works for any camera), the flat ground-truth page
with checkerboard corner positions, a noisy point cloud, and a complete scan bundle.

Main entry points: ``make_scene(name, still_size)`` with ``SCENE_NAMES``, ``render_still``,
``render_flat_page``, ``sample_cloud`` and ``write_bundle``.
"""

from sim.bundle import write_bundle
from sim.cloud import Cloud, sample_cloud
from sim.flat_page import FlatPage, render_flat_page
from sim.render import ViewRendering, locate_pixels, render_still, render_view
from sim.scene import Scene
from sim.scenes import (
    FIG8_SCENES,
    FIG9_SCENES,
    SCENE_NAMES,
    SHARP_FOLD_SCENES,
    SMOOTH_SHADING_SCENES,
    make_scene,
)

__all__ = [
    "FIG8_SCENES",
    "FIG9_SCENES",
    "SCENE_NAMES",
    "SHARP_FOLD_SCENES",
    "SMOOTH_SHADING_SCENES",
    "Cloud",
    "FlatPage",
    "Scene",
    "ViewRendering",
    "locate_pixels",
    "make_scene",
    "render_flat_page",
    "render_still",
    "render_view",
    "sample_cloud",
    "write_bundle",
]
