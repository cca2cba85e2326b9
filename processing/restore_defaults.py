"""Default sampling of a restoration, kept apart so command lines can show them cheaply."""

DEFAULT_MESH_SPACING_PX = 24.0  # mesh vertex spacing in still-image pixels (Fig. 8 sweep)
DEFAULT_DPI = None  # output resolution, pixels per inch: None is the still's native sampling
