"""Simulated document scenes with exact ground truth (paper Sec. 6.1 test cases).

A ``Scene`` keeps geometry, content and lighting apart: a parametric ``Sheet`` maps flat-page
mm (u, v) to world points (curl, parallel folds, oblique fold, cone are exact isometries; the
bumpy sheet is not), a ``Content`` gives the printed albedo, a lighting model the shading, and
the still camera only looks. From a scene the package renders the still image and its unshaded
control with per-pixel (u, v) (``render_view`` works for any camera), the flat ground-truth page
with checkerboard corner positions, a noisy point cloud, and a complete scan bundle.

Main entry points: ``sim.scenes.make_scene(name, still_size)`` with ``SCENE_NAMES``,
``sim.render.render_still``, ``sim.flat_page.render_flat_page``, ``sim.cloud.sample_cloud`` and
``sim.bundle.write_bundle``. The package imports nothing itself, so a simulated device loads
only what it draws with.
"""
