"""3D-guided shading correction (paper Sec. 5) with a smooth lighting model beyond the paper."""

from processing.shading.correct import ShadingOptions, ShadingResult, correct_shading

__all__ = ["ShadingOptions", "ShadingResult", "correct_shading"]
