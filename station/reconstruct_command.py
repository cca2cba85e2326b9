"""`station reconstruct SWEEP -o cloud.ply` (interfaces.md, "Commands"; paper Sec. 3).

Every laser frame of a sweep recording is background-subtracted with its laser-off frames, its
stripe found on every scan line in both video cameras, matched along epipolar lines and
triangulated. The cloud is then smoothed where the stripe was weak (processing.cloud_smoothing)
and, given ``--still``, coloured from the still image through calibration.json's still camera.
The cloud is written to a hidden temporary file beside the output and renamed into place, so
no partial cloud is left behind on error.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np

from processing.cloud_smoothing import DEFAULT_SMOOTHING, smooth_cloud
from processing.errors import InputError
from processing.ply_writer import write_ply_points
from processing.point_colours import point_colours
from processing.stripe_peaks import DEFAULT_PEAKS, PeakOptions
from processing.stripe_stereo import (
    DEFAULT_STEREO,
    StereoOptions,
    StripeCloud,
    concatenate_clouds,
    stripe_frame_points,
)
from station.scan_bundle import read_rgb_image
from station.sweep_recording import SweepRecording, load_sweep


def reconstruct_sweep(sweep: SweepRecording, peaks: PeakOptions = DEFAULT_PEAKS,
                      stereo: StereoOptions = DEFAULT_STEREO) -> StripeCloud:
    """Triangulated stripe points of all laser frames of ``sweep``, with their weights."""
    cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
    clouds = []
    for index, background in sweep.laser_pairs():
        if background not in cache:
            cache.clear()
            cache[background] = (sweep.read_background("left", background),
                                 sweep.read_background("right", background))
        left_bg, right_bg = cache[background]
        clouds.append(stripe_frame_points(sweep.left, sweep.right,
                                          sweep.read_frame("left", index), left_bg,
                                          sweep.read_frame("right", index), right_bg,
                                          peaks, stereo))
    return concatenate_clouds(clouds)


def _still_image(sweep: SweepRecording, path: Path) -> np.ndarray:
    if sweep.still is None:
        raise InputError(sweep.root / "calibration.json",
                         "cameras.still is required to colour the cloud with --still")
    image = read_rgb_image(path)
    if (image.shape[1], image.shape[0]) != tuple(sweep.still.size):
        raise InputError(path, f"image is {image.shape[1]}x{image.shape[0]} but calibration.json"
                               f" cameras.still.size is {sweep.still.size[0]}x"
                               f"{sweep.still.size[1]}")
    return image


def run_reconstruct(args: argparse.Namespace) -> dict[str, object]:
    """Run ``station reconstruct``; returns the summary the CLI prints as JSON. InputError
    propagates for the CLI to report."""
    sweep = load_sweep(args.sweep)
    if not args.max_reprojection > 0:
        raise InputError("--max-reprojection", "must be a positive number of pixels")
    if not args.smoothing_radius > 0:
        raise InputError("--smoothing-radius", "must be a positive number of millimetres")
    still = _still_image(sweep, args.still) if args.still is not None else None
    stereo = StereoOptions(max_reprojection_px=args.max_reprojection)
    cloud = reconstruct_sweep(sweep, PeakOptions(method=args.peak), stereo)
    if len(cloud) == 0:
        raise InputError(args.sweep, "no stripe point was seen by both cameras (empty cloud)")
    points = cloud.points
    if not args.no_smoothing:
        smoothing = dataclasses.replace(DEFAULT_SMOOTHING, radius_mm=args.smoothing_radius)
        points = smooth_cloud(points, cloud.weights, smoothing)
    summary: dict[str, object] = {"points": len(points), "smoothed": not args.no_smoothing}
    colours = None
    if still is not None:
        colours, seen = point_colours(sweep.still, still, points)
        summary["coloured"] = int(seen.sum())
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".partial",
                                     dir=output.parent)
    os.close(fd)
    try:
        write_ply_points(Path(temporary), points, colours)
        os.chmod(temporary, 0o644)
        os.replace(temporary, output)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    summary["cloud"] = str(output)
    return summary
