"""`station simulate`: write a simulated scan bundle (with ground truth) for a catalogue scene."""

from __future__ import annotations

from pathlib import Path

from processing.errors import InputError
from sim.bundle import write_bundle
from sim.scenes import SCENE_NAMES


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' to (W, H); InputError naming the option otherwise."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise InputError("--size", f"expected WIDTHxHEIGHT, e.g. 3072x2048, not {text!r}") from None
    if width < 64 or height < 64:
        raise InputError("--size", f"{text} is too small (at least 64x64)")
    return width, height


def run_simulate(scene: str, size: str, seed: int, outdir: Path) -> Path:
    """Render the scene and write its bundle; refuses to overwrite an existing directory."""
    if scene not in SCENE_NAMES:
        names = ", ".join(SCENE_NAMES)
        raise InputError("--scene", f"unknown scene {scene!r}; choose from {names}")
    if outdir.exists():
        raise InputError(outdir, "already exists; choose a new bundle directory")
    return write_bundle(scene, outdir, still_size=parse_size(size), seed=seed)
