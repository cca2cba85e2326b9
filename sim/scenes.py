"""The named scene catalogue used by the tests and benchmarks (paper Sec. 6.1, Figs. 8 and 9).

FIG8_SCENES: five checkerboard scenes (curl, parallel folds, oblique fold, cone, bumpy) under
directional + ambient light, for the geometric evaluation (96 inner corners).
FIG9_SCENES: five shaded scenes with map or photo content under directional + ambient light
(sharp fold shading dominates in the three SHARP_FOLD_SCENES) plus the two
SMOOTH_SHADING_SCENES lit by a near point light, and the two COVER_SCENES (a book cover: yellow
paper over a large black-and-white photograph, whose dark regions a lighting model can take
for shadow), for the photometric evaluation.
"""

from __future__ import annotations

from collections.abc import Callable

from sim.content import (
    Checkerboard,
    ColourChartArt,
    Content,
    CoverArt,
    LedgerArt,
    MapArt,
    PhotoArt,
    PosterArt,
)
from sim.lighting import DirectionalLight, Lighting, PointLight
from sim.scene import Scene
from sim.sheets import BumpySheet, ConeSheet, CurlSheet, FoldedSheet, Sheet
from sim.still_camera import NOMINAL_STILL_SIZE, still_camera

KEY_LIGHT = DirectionalLight(direction=(0.55, 0.12, 0.83), direct=0.72, ambient=0.26)
LAMP = PointLight(position=(-170.0, 110.0, 330.0), direct=0.5, ambient=0.2,
                  reference_distance=400.0)

CURL = CurlSheet(radius=130.0, start=170.0)
FOLDED_MAP = FoldedSheet(folds=(70.0, 140.0, 210.0), inclinations_deg=(18.0, -14.0, 20.0, -12.0))
OBLIQUE_FOLD = FoldedSheet(folds=(262.0,), inclinations_deg=(0.0, 32.0), direction_deg=35.0)
CONE = ConeSheet(apex=(165.0, -420.0), generator_deg=88.0, half_angle_deg=13.0)
BUMPY = BumpySheet()

_CATALOGUE: dict[str, tuple[str, Callable[[], tuple[Sheet, Content, Lighting]]]] = {
    "checker-curl": (
        "checkerboard, right edge curled onto a 130 mm cylinder",
        lambda: (CURL, Checkerboard(), KEY_LIGHT)),
    "checker-folds": (
        "checkerboard, folded map: 3 parallel zig-zag folds (32-34 deg)",
        lambda: (FOLDED_MAP, Checkerboard(), KEY_LIGHT)),
    "checker-oblique-fold": (
        "checkerboard, bottom-right corner folded up 32 deg along an oblique line",
        lambda: (OBLIQUE_FOLD, Checkerboard(), KEY_LIGHT)),
    "checker-cone": (
        "checkerboard, right part rolled onto a cone (fan-shaped curl)",
        lambda: (CONE, Checkerboard(), KEY_LIGHT)),
    "checker-spine-curl": (
        "checkerboard, a book page whose spine side rises steeply: curled onto a 60 mm "
        "cylinder, 55 deg at the edge",
        lambda: (CurlSheet(radius=60.0, start=222.0), Checkerboard(), KEY_LIGHT)),
    "checker-bumpy": (
        "checkerboard, non-developable sheet with gaussian bumps",
        lambda: (BUMPY, Checkerboard(), KEY_LIGHT)),
    "map-folds": (
        "map art, 3 parallel zig-zag folds (32-38 deg), directional light",
        lambda: (FoldedSheet(folds=(70.0, 140.0, 210.0),
                             inclinations_deg=(16.0, -20.0, 18.0, -14.0)),
                 MapArt(seed=1), KEY_LIGHT)),
    "photo-folds": (
        "photo, 2 parallel folds (34-36 deg), directional light",
        lambda: (FoldedSheet(folds=(93.0, 187.0), inclinations_deg=(-14.0, 20.0, -16.0)),
                 PhotoArt(seed=2), KEY_LIGHT)),
    "map-oblique-fold": (
        "map art, top-right corner folded up 38 deg along an oblique line, directional light",
        lambda: (FoldedSheet(folds=(162.0,), inclinations_deg=(0.0, 38.0),
                             direction_deg=-30.0),
                 MapArt(seed=5), KEY_LIGHT)),
    "photo-cone": (
        "photo, right part rolled onto a cone, directional light",
        lambda: (CONE, PhotoArt(seed=6), KEY_LIGHT)),
    "map-curl": (
        "map art, right edge curled onto a 130 mm cylinder, directional light",
        lambda: (CURL, MapArt(seed=7), KEY_LIGHT)),
    "photo-curl-pointlight": (
        "photo, right edge curled onto a 150 mm cylinder, near point light (smooth shading)",
        lambda: (CurlSheet(radius=150.0, start=180.0), PhotoArt(seed=3), LAMP)),
    "map-gentle-cone-pointlight": (
        "map art, gently rolled onto a wide cone, near point light (smooth shading)",
        lambda: (ConeSheet(apex=(120.0, -380.0), generator_deg=86.0, half_angle_deg=30.0),
                 MapArt(seed=4), LAMP)),
    "cover-oblique-fold": (
        "book cover: yellow paper over a large black-and-white photograph, an oblique fold "
        "across both, directional light",
        lambda: (FoldedSheet(folds=(162.0,), inclinations_deg=(0.0, 32.0), direction_deg=-30.0),
                 CoverArt(), KEY_LIGHT)),
    "cover-curl-pointlight": (
        "book cover: yellow paper over a large black-and-white photograph, right edge curled, "
        "near point light",
        lambda: (CurlSheet(radius=150.0, start=180.0), CoverArt(seed=12), LAMP)),
    "ledger-oblique-fold": (
        "handwritten ledger: dense small text, handwriting and line art on stained, tinted "
        "paper, an oblique fold across it, directional light",
        lambda: (OBLIQUE_FOLD, LedgerArt(), KEY_LIGHT)),
    "ledger-oblique-fold-pointlight": (
        "handwritten ledger, an oblique fold across it, near point light",
        lambda: (OBLIQUE_FOLD, LedgerArt(seed=22), LAMP)),
    "poster-oblique-fold": (
        "poster, mostly dark navy, a high-contrast halftone photograph, an oblique fold "
        "crossing the photograph's edge, directional light",
        lambda: (FoldedSheet(folds=(230.0,), inclinations_deg=(0.0, 28.0), direction_deg=30.0),
                 PosterArt(), KEY_LIGHT)),
    "colour-chart": (
        "a 24-patch colour chart card lying flat, directional light",
        lambda: (FoldedSheet(folds=(), inclinations_deg=(0.0,)), ColourChartArt(), KEY_LIGHT)),
    "poster-oblique-fold-pointlight": (
        "poster, mostly dark navy, a halftone photograph, an oblique fold, near point light",
        lambda: (FoldedSheet(folds=(230.0,), inclinations_deg=(0.0, 28.0), direction_deg=30.0),
                 PosterArt(seed=32), LAMP)),
}

FIG8_SCENES = ("checker-curl", "checker-folds", "checker-oblique-fold", "checker-cone",
               "checker-spine-curl", "checker-bumpy")
SHARP_FOLD_SCENES = ("map-folds", "photo-folds", "map-oblique-fold")
SMOOTH_SHADING_SCENES = ("photo-curl-pointlight", "map-gentle-cone-pointlight")
COVER_SCENES = ("cover-oblique-fold", "cover-curl-pointlight")  # content taken for shadow
HARD_CONTENT_SCENES = ("ledger-oblique-fold", "ledger-oblique-fold-pointlight",
                       "poster-oblique-fold", "poster-oblique-fold-pointlight")
FIG9_SCENES = (*SHARP_FOLD_SCENES, "photo-cone", "map-curl", *SMOOTH_SHADING_SCENES,
               *COVER_SCENES, *HARD_CONTENT_SCENES)
COLOUR_SCENES = ("colour-chart",)  # targets for the colour calibration
SCENE_NAMES = tuple(_CATALOGUE)


def make_scene(name: str, still_size: tuple[int, int] = NOMINAL_STILL_SIZE) -> Scene:
    """The catalogue scene ``name`` seen by the still camera at ``still_size`` pixels (w, h)."""
    if name not in _CATALOGUE:
        raise KeyError(f"unknown scene {name!r}; known: {', '.join(SCENE_NAMES)}")
    description, build = _CATALOGUE[name]
    sheet, content, lighting = build()
    return Scene(name, sheet, content, lighting, still_camera(still_size),
                 description=description)
