"""`station reconstruct SWEEP -o cloud.ply` (interfaces.md, "Commands"; paper Sec. 3).

Every laser frame of a sweep recording is background-subtracted with its laser-off frame, its
stripe found per row in both video cameras, matched along epipolar lines and triangulated. The
cloud is written to a hidden temporary file beside the output and renamed into place, so no
partial cloud is left behind on error.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from processing.errors import InputError
from processing.ply_writer import write_ply_points
from processing.stripe_peaks import DEFAULT_PEAKS, PEAK_METHODS, PeakOptions
from processing.stripe_stereo import DEFAULT_STEREO, StereoOptions, stripe_frame_points
from station.sweep_recording import SweepRecording, load_sweep


def add_reconstruct_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``reconstruct`` sub-command."""
    parser = subparsers.add_parser("reconstruct", help="point cloud from a sweep recording")
    parser.add_argument("sweep", type=Path, help="sweep recording directory")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output cloud.ply")
    parser.add_argument("--peak", choices=PEAK_METHODS, default=PeakOptions.method,
                        help=f"subpixel stripe peak estimator (default {PeakOptions.method})")
    parser.add_argument("--max-reprojection", type=float,
                        default=StereoOptions.max_reprojection_px,
                        help="largest reprojection error kept, pixels "
                             f"(default {StereoOptions.max_reprojection_px:g})")
    return parser


def reconstruct_sweep(sweep: SweepRecording, peaks: PeakOptions = DEFAULT_PEAKS,
                      stereo: StereoOptions = DEFAULT_STEREO) -> np.ndarray:
    """World points (n, 3) of all laser frames of ``sweep``."""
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
    return np.concatenate(clouds) if clouds else np.zeros((0, 3))


def run_reconstruct(args: argparse.Namespace) -> dict[str, object]:
    """Run ``station reconstruct``; returns the summary the CLI prints as JSON. InputError
    propagates for the CLI to report."""
    sweep = load_sweep(args.sweep)
    if not args.max_reprojection > 0:
        raise InputError("--max-reprojection", "must be a positive number of pixels")
    stereo = StereoOptions(max_reprojection_px=args.max_reprojection)
    points = reconstruct_sweep(sweep, PeakOptions(method=args.peak), stereo)
    if len(points) == 0:
        raise InputError(args.sweep, "no stripe point was seen by both cameras (empty cloud)")
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".partial",
                                     dir=output.parent)
    os.close(fd)
    try:
        write_ply_points(Path(temporary), points)
        os.chmod(temporary, 0o644)
        os.replace(temporary, output)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return {"points": len(points), "cloud": str(output)}
